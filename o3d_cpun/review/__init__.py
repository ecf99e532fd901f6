"""Review: what a person looks at to judge a completion.

:mod:`.page` writes one offline HTML page per completion (:func:`review_html`),
:mod:`.index` the index page of a batch's pages, :mod:`.thumbnail` the small PNG each page
and index row carries, :mod:`.preview` headless matplotlib figures (:func:`save_preview`),
and :mod:`.common` what they share (checked arrays, HTML escaping, the confidence scale).
plotly and matplotlib are imported on first use. It may import :mod:`o3d_cpun.core`,
:mod:`o3d_cpun.adapter` (the colours) and the base modules; nothing above it.
"""

from .index import ROW_KEYS, batch_rows, page_row, write_review_index
from .page import PLOT_DIV_ID, review_html, review_row
from .preview import save_preview
from .thumbnail import THUMBNAIL_SIZE, thumbnail_png

__all__ = ["review_html", "write_review_index", "review_row", "page_row", "batch_rows",
           "thumbnail_png", "save_preview", "ROW_KEYS", "PLOT_DIV_ID", "THUMBNAIL_SIZE"]
