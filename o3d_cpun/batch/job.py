"""What a job is: one input file and where its results go (:class:`Job`), the options every
job of a run shares (:class:`JobOptions`) and what a job returns (:class:`Outcome`)."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

from ..config import CompletionConfig

__all__ = ["Job", "JobOptions", "Outcome", "Color"]

Color = tuple[float, float, float]


@dataclass(frozen=True)
class Job:
    """One input file and where its results go.

    ``input`` is the path as the user gave it (for messages and the summary), ``path`` the
    absolute one that is read (a Dask worker's working folder is not the client's), ``rel``
    the posix path relative to the input root (the name in the mirrored tree); ``output``
    is the completed cloud, ``report`` the JSON report, ``preview`` the PNG figure,
    ``html`` the review page (:func:`o3d_cpun.review.page.review_html`) and ``mesh`` the
    surface (:func:`o3d_cpun.mesh.surface.write_mesh`); each None when not wanted.
    """

    input: str
    rel: str
    output: str
    report: str | None = None
    preview: str | None = None
    path: str = ""
    html: str | None = None
    mesh: str | None = None

    @property
    def source(self) -> str:
        return self.path or self.input

    def extras(self) -> list[tuple[str, str]]:
        """(what, path) of the files written beside the cloud: mesh, preview, page."""
        return [(what, p) for what, p in (("mesh", self.mesh), ("preview", self.preview),
                                          ("html", self.html)) if p]

    def outputs(self) -> list[tuple[str, str]]:
        """(what, path) of every file this job writes (``output`` "" : no cloud, only the
        report, page, preview or surface)."""
        out = [("output", self.output)] if self.output else []
        if self.report:
            out.append(("report", self.report))
        return out + self.extras()


@dataclass(frozen=True)
class JobOptions:
    """What every job of a run shares (picklable: it travels to the workers).

    ``threads`` is the thread count for the whole job (0 = leave the setting as it is);
    the colours are the writer's (None = :data:`o3d_cpun.adapter.colors.COMPLETED_COLOR` and
    ``OBSERVED_COLOR``); ``viewpoint`` the camera centre of a one-view cloud
    (``complete(..., viewpoint=...)``); ``region`` a box (min, max) whose holes alone are
    completed (``complete(..., region=...)``); ``plotly_js`` the script the review pages
    share (None: each page inlines it)."""

    config: CompletionConfig
    sample: int | None = None
    threads: int = 0
    completed_color: Color | None = None
    observed_color: Color | None = None
    viewpoint: tuple[float, float, float] | None = None
    region: tuple[tuple[float, float, float], tuple[float, float, float]] | None = None
    plotly_js: str | None = None


@dataclass
class Outcome:
    """The result of one job: ``status`` is "done", "skipped", "failed" or "interrupted"
    (and "pending" in the summary a running batch rewrites). ``note`` says why nothing was
    added when nothing was; ``surfaces`` what filled the holes (:func:`.jobs.hole_surfaces`);
    ``estimated_error`` the completed points' median estimated error in % of the
    bounding-box diagonal (:func:`.jobs.median_error`)."""

    input: str
    output: str
    status: str
    points_in: int | None = None
    points_added: int | None = None
    seconds: float | None = None
    error: str = ""
    warnings: str = ""
    note: str = ""
    surfaces: str = ""
    estimated_error: float | None = None

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)
