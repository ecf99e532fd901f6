"""Typed errors: one base class, subclasses that are also the built-in they resemble."""

from __future__ import annotations

__all__ = [
    "CompletionError",
    "ConfigError",
    "InputError",
    "TooFewPointsError",
    "InvalidPointsError",
    "DegenerateCloudError",
    "NotStarShapedError",
    "NotFittedError",
    "TrainingDivergedError",
    "CloudFileError",
    "NotStarShapedWarning",
    "CompletionWarning",
    "SeparatePiecesError",
    "DisplayError",
    "AttributeRenamedWarning",
    "WorkerDiedError",
]


class CompletionError(Exception):
    """Base class of every error this library raises on purpose."""


class ConfigError(CompletionError, ValueError):
    """A configuration value is outside its allowed range or set of choices."""


class InputError(CompletionError, ValueError):
    """The input arrays or geometry have the wrong shape, type or content."""


class TooFewPointsError(InputError):
    """Fewer usable points than ``config.min_points``."""


class InvalidPointsError(InputError):
    """NaN or infinite coordinates with ``on_invalid="raise"``."""


class DegenerateCloudError(InputError):
    """All points identical, collinear or coplanar: no surface r(theta, phi)."""


class NotStarShapedError(InputError):
    """Too many directions from the centre cross the surface more than once."""


class SeparatePiecesError(InputError):
    """The cloud is made of separate pieces, which no single radial function describes."""


class NotFittedError(CompletionError, RuntimeError):
    """A model was used before ``fit``."""


class TrainingDivergedError(CompletionError, RuntimeError):
    """Training produced NaN or inf on every allowed retry."""


class CloudFileError(CompletionError, OSError):
    """A point-cloud file is missing, unreadable, corrupt or of an unsupported type."""


class CompletionWarning(UserWarning):
    """Base class of the warnings a completion gives (also listed in its report)."""


class NotStarShapedWarning(CompletionWarning):
    """The cloud is not star-shaped about its centre beyond ``star_tolerance``."""


class DisplayError(CompletionError, RuntimeError):
    """:func:`o3d_cpun.show` was called where no window can open (no display)."""


class AttributeRenamedWarning(CompletionWarning):
    """An input attribute had the name of one the completion adds, and was renamed (the
    message is also in the report's ``warnings``)."""


class WorkerDiedError(CompletionError, RuntimeError):
    """A worker process died (killed, out of memory, a native crash) twice while working
    on the same input."""
