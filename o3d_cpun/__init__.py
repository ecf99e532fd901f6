"""o3d-cpun: complete incomplete 3D point clouds with complex-valued product-unit networks.

>>> import o3d_cpun
>>> result = o3d_cpun.complete(pcd)            # an open3d PointCloud, tensor cloud or array
>>> o3d_cpun.write_completed("out.ply", result)

The package by layer, each importing only from the layers below it:

* base: :mod:`.config` (the one configuration), :mod:`.presets`, :mod:`.errors`,
  :mod:`.optional` (optional imports), :mod:`.atomic` (atomic writes);
* :mod:`.core`: the completion on arrays (frame, detect, fit, generate, confidence,
  merge), its models and geometry; never Open3D or PyMeshLab;
* :mod:`.io`: point-cloud and mesh files, read and written with NumPy;
* :mod:`.adapter`: Open3D clouds in and out, and their colours;
* :mod:`.mesh` (surfaces) and :mod:`.review` (pages, thumbnails, previews);
* :mod:`.batch`: many scans, on disk or in memory;
* :mod:`.cli`: the ``o3d-cpun`` command line.
"""

from __future__ import annotations

from ._version import version as _version
from .config import CompletionConfig
from .errors import (AttributeRenamedWarning, CloudFileError, CompletionError,
                     CompletionWarning, ConfigError, DegenerateCloudError, DisplayError,
                     InputError, InvalidPointsError, NotFittedError, NotStarShapedError,
                     NotStarShapedWarning, SeparatePiecesError, TooFewPointsError,
                     TrainingDivergedError, WorkerDiedError)
from .optional import import_open3d
from .optional import lazy_attributes as _lazy_attributes

__version__ = _version()

#: The public names of the layers above the base, imported on first use (PEP 562), so that
#: ``import o3d_cpun`` and ``o3d-cpun --help`` do not load the models and their engines.
_LAZY = {
    "complete_points": ".core.complete", "RadialRegressor": ".core.models",
    "CompletionReport": ".core.result", "CompletionResult": ".core.result",
    "complete": ".adapter.clouds", "show": ".adapter.clouds",
    "to_tensor_cloud": ".adapter.clouds", "write_completed": ".adapter.clouds",
    "MeshResult": ".mesh", "reconstruct_mesh": ".mesh", "to_open3d_mesh": ".mesh",
    "write_mesh": ".mesh", "Failure": ".batch.many", "complete_many": ".batch.many",
}
_SUBPACKAGES = ("core", "io", "adapter", "mesh", "review", "batch", "cli", "presets",
                "atomic")


__getattr__ = _lazy_attributes(__name__, _LAZY, _SUBPACKAGES)


def __dir__() -> list[str]:
    return sorted({n for n in globals() if not n.startswith("_")} | set(_LAZY)
                  | set(_SUBPACKAGES) | {"__version__"})


def save_preview(*args, **kwargs):
    """See :func:`o3d_cpun.review.save_preview` (imports matplotlib on first use)."""
    from .review.preview import save_preview as _save
    return _save(*args, **kwargs)


def review_html(*args, **kwargs):
    """See :func:`o3d_cpun.review.review_html` (imports plotly on first use)."""
    from .review.page import review_html as _review
    return _review(*args, **kwargs)


def write_review_index(*args, **kwargs):
    """See :func:`o3d_cpun.review.write_review_index`."""
    from .review.page import write_review_index as _index
    return _index(*args, **kwargs)


__all__ = [
    "CompletionConfig", "CompletionResult", "CompletionReport", "RadialRegressor", "complete",
    "complete_points", "write_completed", "to_tensor_cloud", "show", "save_preview",
    "review_html", "write_review_index", "MeshResult", "reconstruct_mesh", "to_open3d_mesh",
    "write_mesh", "complete_many", "Failure", "WorkerDiedError", "import_open3d",
    "CompletionError", "ConfigError", "InputError", "TooFewPointsError", "InvalidPointsError",
    "DegenerateCloudError", "NotStarShapedError", "NotStarShapedWarning",
    "CompletionWarning", "SeparatePiecesError", "DisplayError", "AttributeRenamedWarning",
    "NotFittedError", "TrainingDivergedError", "CloudFileError", "__version__",
]
