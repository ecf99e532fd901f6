"""The surface a reconstruction returns (:func:`o3d_cpun.mesh.surface.reconstruct_mesh`): NumPy
arrays of vertices, triangles, normals and per-vertex completion flags, and a report."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["MeshResult"]


@dataclass(frozen=True, eq=False)
class MeshResult:
    """A reconstructed surface of a completed cloud (:func:`o3d_cpun.mesh.surface.reconstruct_mesh`).

    Attributes
    ----------
    vertices : (k, 3) float64, in the cloud's units.
    triangles : (t, 3) int64, indices into ``vertices``, wound so that the face normals
        point out of the object.
    vertex_normals : (k, 3) float64, unit, outward (area-weighted face normals).
    completed : (k,) bool, True where the vertex's nearest cloud point is a completed one.
    confidence : (k,) float64 in [0, 1], the confidence of the vertex's nearest cloud point
        (1 near observed points).
    triangle_completed : (t,) bool, True where at least two of the triangle's three
        vertices are completed (the majority), so the completed triangles cover the filled
        hole up to the seam instead of stopping one triangle short of it.
    report : dict; ``depth``, ``trim``, ``margin``, ``threads``, ``normals`` (how many
        normals came from the result, how many were estimated and, where some were, how
        they were ``oriented``), ``poisson_vertices``
        (before trimming), ``removed_low_density``, ``removed_outside_box``,
        ``removed_small_pieces`` (vertices), ``vertices``, ``triangles``,
        ``boundary_edges`` (edges of one triangle: 0 for a closed surface) and ``seconds``.
    """

    vertices: np.ndarray
    triangles: np.ndarray
    vertex_normals: np.ndarray
    completed: np.ndarray
    confidence: np.ndarray
    triangle_completed: np.ndarray
    report: dict = field(default_factory=dict)

    @property
    def n_vertices(self) -> int:
        return int(self.vertices.shape[0])

    @property
    def n_triangles(self) -> int:
        return int(self.triangles.shape[0])


@dataclass(frozen=True)
class _Cloud:
    """A completion result checked for meshing (:func:`o3d_cpun.mesh.surface.reconstruct_mesh`)."""

    points: np.ndarray          # (n, 3) float64
    completed: np.ndarray       # (n,) bool
    confidence: np.ndarray      # (n,) float64
    normals: np.ndarray | None  # (n, 3) float64
    centre: np.ndarray          # (3,) float64
