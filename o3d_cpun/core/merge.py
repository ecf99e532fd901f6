"""The merge stage: the completed points back in the input's frame, appended to the
originals (bit-identical, in order), and the invariants every result satisfies."""

from __future__ import annotations

import numpy as np

from ..errors import CompletionError
from .frame import Frame

__all__ = ["merge", "check_result"]


def merge(originals: np.ndarray, new_q: np.ndarray, conf_new: np.ndarray,
          frame: Frame, mean: np.ndarray, normals: np.ndarray | None = None,
          new_normals: np.ndarray | None = None
          ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
    """The augmented cloud: ``originals`` (n, 3) as they are, then the new points
    ``new_q`` (m, 3) taken from the working frame (relative to the cloud's ``mean``, in
    units of ``frame.scale``, turned by ``frame.rotation``) into the input's frame and
    dtype. Returns ``(points, completed_mask, confidence, normals)``; the normals are the
    input's then ``new_normals`` (turned back), or None without input normals."""
    rot, scale = frame.rotation, frame.scale
    n, m = originals.shape[0], new_q.shape[0]
    out_dtype = originals.dtype if np.issubdtype(originals.dtype, np.floating) else np.float64
    # back from the pose frame (rot is orthonormal: its inverse is its transpose)
    new_pts = ((new_q @ rot) * scale + mean).astype(out_dtype)
    points = np.concatenate([originals.astype(out_dtype, copy=False), new_pts], axis=0)
    mask = np.zeros(n + m, dtype=bool)
    mask[n:] = True
    conf = np.concatenate([np.ones(n), conf_new])
    out_normals = None
    if normals is not None:
        nn = new_normals @ rot if new_normals is not None else np.zeros((m, 3))
        out_normals = np.concatenate([normals.astype(np.float64), nn], axis=0)
    return points, mask, conf, out_normals


def check_result(res, originals: np.ndarray) -> None:
    """Strict mode: the invariants every CompletionResult must satisfy (raises
    CompletionError naming each that fails)."""
    n = originals.shape[0]
    problems = []
    if res.completed_mask.shape[0] != res.points.shape[0]:
        problems.append("mask length differs from the point count")
    if res.confidence.shape[0] != res.points.shape[0]:
        problems.append("confidence length differs from the point count")
    if problems:        # the checks below index the points with the mask
        raise CompletionError("strict check failed: " + "; ".join(problems))
    if not np.isfinite(res.points).all():
        problems.append("non-finite coordinates")
    if not (np.isfinite(res.confidence).all() and (res.confidence >= 0).all()
            and (res.confidence <= 1).all()):
        problems.append("confidence outside [0, 1]")
    if res.normals is not None and not np.isfinite(res.normals).all():
        problems.append("non-finite normals")
    if res.completed_mask[:n].any() or not res.completed_mask[n:].all():
        problems.append("the mask does not mark exactly the appended points")
    if res.points[:n].tobytes() != np.ascontiguousarray(originals).tobytes():
        problems.append("original points are not bit-identical")
    det = res.detection
    if det is not None and res.n_completed:
        s = res.frame.angles(res.completed_points)
        i, j = det.grid.cell_of(s.theta, s.phi)
        # float round trip can move a point across a cell edge: allow the 1-cell border
        from scipy import ndimage
        grown = ndimage.binary_dilation(np.pad(det.missing, ((0, 0), (1, 1)), mode="wrap"),
                                        structure=np.ones((3, 3)))[:, 1:-1]
        if not grown[i, j].all() or s.at_centre.size:
            problems.append("completed points outside the detected regions")
    if problems:
        raise CompletionError("strict check failed: " + "; ".join(problems))
