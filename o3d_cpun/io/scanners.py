"""Readers of the files laser-scanning pipelines hand over: LAS / LAZ and E57.

Optional: ``pip install 'o3d-cpun[las]'`` (laspy with its lazrs backend, for .las and
.laz) and ``pip install 'o3d-cpun[e57]'`` (pye57, for .e57). The packages are imported
inside the readers; a missing one raises an ImportError naming the extra.

The rules of :mod:`o3d_cpun.io` hold here too: a file is returned exactly as written, or
refused with :class:`~o3d_cpun.errors.CloudFileError` naming the file and the cause.
The LAS / LAZ rules are in :mod:`o3d_cpun.io.las`, the E57 ones in :mod:`o3d_cpun.io.e57`.
"""

from __future__ import annotations

import os
from pathlib import Path

from .common import CloudArrays
from .e57 import read_e57
from .las import read_las

__all__ = ["read_scan", "read_las", "read_e57"]


def read_scan(path: str | os.PathLike) -> CloudArrays:
    """A .las, .laz or .e57 file as :class:`~o3d_cpun.io.CloudArrays` (see the module's
    rules); :func:`o3d_cpun.io.read_arrays` and :func:`~o3d_cpun.io.read_cloud` call it."""
    path = Path(path)
    if path.suffix.lower() == ".e57":
        return read_e57(path)
    return read_las(path)
