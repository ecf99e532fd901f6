"""The PyMeshLab filter: the current layer in, the shared core, a completed layer out.

Only data conversion, colouring and layer bookkeeping happen here; the completion itself
is :func:`o3d_cpun.complete_points`, the same call :func:`o3d_cpun.complete` makes for an
array, so both paths give the same completed points for the same cloud and seed. The
confidence goes into the new layer's vertex quality as well as a custom attribute, so
MeshLab's quality filters (colour by quality, select by quality) work on it.

Everything that can fail (parameters, the MeshSet, the completion, the surface) runs
before the MeshSet is touched; the new layers are added at the end, and removed again if
adding them fails, so an error leaves the MeshSet exactly as it was.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from pathlib import PurePath
from typing import TYPE_CHECKING, Any

import numpy as np

from o3d_cpun import CompletionResult, complete_points
from o3d_cpun.adapter.colors import result_colors  # the adapter's colouring, shared on purpose
from o3d_cpun.optional import require

from .errors import MeshSetError
from .parameters import FilterOptions, resolve_parameters

if TYPE_CHECKING:  # pragma: no cover
    import pymeshlab

__all__ = ["FILTER_NAME", "generate_cpun_shape_completion", "import_pymeshlab",
           "completed_layer_label", "surface_layer_label", "poisson_threads"]

FILTER_NAME = "generate_cpun_shape_completion"
COMPLETED_SUFFIX = " (CPUN completed)"
SURFACE_SUFFIX = " (CPUN surface)"
#: Neighbours of pymeshlab's normal estimation when the cloud has no normals (its default).
NORMAL_NEIGHBOURS = 10
#: File extensions stripped from a layer label (pymeshlab labels a loaded mesh by file name).
_MESH_SUFFIXES = {".ply", ".obj", ".stl", ".off", ".xyz", ".pts", ".ptx", ".asc", ".3ds",
                  ".wrl", ".dae", ".gltf", ".glb", ".e57", ".x3d", ".vmi", ".ctm", ".fbx"}


def import_pymeshlab():
    """``import pymeshlab`` with an error that names the extra to install."""
    return require("pymeshlab", "meshlab", "PyMeshLab")


@dataclass(frozen=True)
class _Source:
    """What the filter reads from the current layer (copies, never views)."""

    mesh_id: int
    label: str
    points: np.ndarray             # (n, 3) float64
    colors: np.ndarray | None      # (n, 4) float64 RGBA in [0, 1], 8-bit values
    normals: np.ndarray | None     # (n, 3) float64
    selection: np.ndarray          # (n,) bool, the layer's vertex selection


def _read_source(ms: Any) -> _Source:
    ml = import_pymeshlab()
    if not isinstance(ms, ml.MeshSet):
        raise MeshSetError(f"{FILTER_NAME}: expected a pymeshlab.MeshSet, got "
                           f"{type(ms).__module__}.{type(ms).__name__}")
    if ms.mesh_number() == 0:
        raise MeshSetError(f"{FILTER_NAME}: the MeshSet has no mesh; load one first "
                           "(ms.load_new_mesh(path)) or add one "
                           "(ms.add_mesh(pymeshlab.Mesh(vertex_matrix=points)))")
    m = ms.current_mesh()
    if m.vertex_number() == 0:
        raise MeshSetError(f"{FILTER_NAME}: the current mesh {m.label()!r} (id {m.id()}) has "
                           "no vertices; a completion needs at least min_points of them")
    if not m.is_compact():
        raise MeshSetError(f"{FILTER_NAME}: the current mesh {m.label()!r} (id {m.id()}) is "
                           "not compact (it holds deleted vertices); compact it first with "
                           "ms.current_mesh().compact()")
    # pymeshlab hands out Fortran-ordered copies; the core's mean over axis 0 rounds
    # differently on those, so C order keeps the result identical to o3d_cpun.complete's
    pts = np.array(m.vertex_matrix(), dtype=np.float64, order="C", copy=True)
    colors = (np.array(m.vertex_color_matrix(), dtype=np.float64, order="C", copy=True)
              if m.has_vertex_color() else None)
    # vcg meshes always hold per-vertex normals: zeros mean "none" (a cloud built from
    # arrays), so the normals count only when every vertex has a finite, non-zero one
    nrm = np.array(m.vertex_normal_matrix(), dtype=np.float64, order="C", copy=True)
    usable = bool(np.isfinite(nrm).all() and (np.einsum("ij,ij->i", nrm, nrm) > 0).all())
    sel = np.array(m.vertex_selection_array(), dtype=bool, copy=True)
    return _Source(m.id(), m.label(), pts, colors, nrm if usable else None, sel)


def _region(src: _Source, opts: FilterOptions) -> np.ndarray | None:
    """The core's ``region`` mask for ``selected=True`` (None: every hole)."""
    if not opts.selected:
        return None
    if not src.selection.any():
        raise MeshSetError(f"{FILTER_NAME}: selected=True but the current mesh {src.label!r} "
                           f"(id {src.mesh_id}) has no selected vertices; select some (after "
                           "a face selection: ms.compute_selection_transfer_face_to_vertex()) "
                           "or pass selected=False")
    return src.selection


def _base_label(label: str, mesh_id: int) -> str:
    if not label:
        return f"mesh {mesh_id}"
    p = PurePath(label)
    return p.stem if p.suffix.lower() in _MESH_SUFFIXES else label


def completed_layer_label(source_label: str, mesh_id: int = 0) -> str:
    """``"bunny.ply"`` -> ``"bunny (CPUN completed)"`` (a known file extension is dropped)."""
    return _base_label(source_label, mesh_id) + COMPLETED_SUFFIX


def surface_layer_label(source_label: str, mesh_id: int = 0) -> str:
    """``"bunny.ply"`` -> ``"bunny (CPUN surface)"``."""
    return _base_label(source_label, mesh_id) + SURFACE_SUFFIX


def poisson_threads(requested: int = 0) -> int:
    """Threads for the screened Poisson: ``requested``, or for 0 min(2, cores - 1), >= 1.

    pymeshlab's default of 2 took minutes when another process held one of two cores, so
    the automatic choice leaves a core free.
    """
    if requested > 0:
        return int(requested)
    try:
        cores = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        cores = os.cpu_count() or 1
    return max(1, min(2, cores - 1))


def _vertex_colors(res: CompletionResult, src: _Source, opts: FilterOptions) -> np.ndarray:
    """(n + m, 4) RGBA in [0, 1]: the originals' own colours and alpha (``observed_color``
    where the layer has none), then ``completed_color`` (alpha 1)."""
    n = res.source_index.shape[0]
    orig = src.colors[res.source_index] if src.colors is not None else None
    rgb = result_colors(res, n, orig[:, :3] if orig is not None else None,
                        completed_color=opts.completed_color,
                        observed_color=opts.observed_color)
    alpha = np.ones((rgb.shape[0], 1))
    if orig is not None:
        alpha[:n, 0] = orig[:, 3]
    return np.hstack([rgb, alpha])


def _completed_mesh(ml: Any, res: CompletionResult, src: _Source, opts: FilterOptions
                    ) -> tuple[Any, dict[str, np.ndarray]]:
    """A pymeshlab.Mesh of the result (originals then completed points), its confidence as
    vertex quality, and its per-vertex scalar attributes ``completed``, ``confidence`` and
    ``estimated_error`` (the mesh's units)."""
    confidence = np.ascontiguousarray(res.confidence, dtype=np.float64)
    kw: dict[str, Any] = {"vertex_matrix": np.ascontiguousarray(res.points, dtype=np.float64),
                          "v_color_matrix": _vertex_colors(res, src, opts),
                          "v_scalar_array": confidence}
    if res.normals is not None:
        kw["v_normals_matrix"] = np.ascontiguousarray(res.normals, dtype=np.float64)
    attrs = {"completed": res.completed_mask.astype(np.float64), "confidence": confidence,
             "estimated_error": np.ascontiguousarray(res.estimated_error, dtype=np.float64)}
    return ml.Mesh(**kw), attrs


def _orient_outward(points: np.ndarray, normals: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """``normals``, negated as a whole when most of them point towards ``centre``.

    A consistently oriented set (a mesh's from its winding, pymeshlab's propagated
    estimate) is either all outward or all inward; one global sign keeps it consistent
    where a per-point flip would break it on folds that are not star-shaped (ears)."""
    outward = np.einsum("ij,ij->i", normals, points - centre) > 0
    return normals if outward.mean() >= 0.5 else -normals


def _reconstruct(ml: Any, res: CompletionResult, opts: FilterOptions):
    """Screened Poisson on the completed cloud, in a private MeshSet (so the caller's
    MeshSet and its filter script are not touched). Returns (MeshSet, threads, normals from)."""
    work = ml.MeshSet()
    pts = np.ascontiguousarray(res.points, dtype=np.float64)
    centre = np.asarray(res.report["centre"])
    n = res.source_index.shape[0]
    if res.normals is not None:
        # the input's may be wound inward; the fitted surface's are outward already
        normals = np.vstack([_orient_outward(pts[:n], res.normals[:n], centre),
                             res.normals[n:]])
        source = "input"
    else:
        work.add_mesh(ml.Mesh(vertex_matrix=pts), "cloud")
        work.compute_normal_for_point_clouds(k=NORMAL_NEIGHBOURS)
        # pymeshlab's estimate is consistent but of either sign (inward on a sphere)
        normals = _orient_outward(pts, work.current_mesh().vertex_normal_matrix(), centre)
        source = "pymeshlab compute_normal_for_point_clouds"
    # the completed layer keeps its normals as they were; only Poisson's copy is oriented
    work.add_mesh(ml.Mesh(vertex_matrix=pts, v_normals_matrix=normals), "cloud with normals")
    threads = poisson_threads(opts.poisson_threads)
    work.generate_surface_reconstruction_screened_poisson(depth=opts.poisson_depth,
                                                          threads=threads)
    return work, threads, source


def _add_layers(ms: Any, layers: list[tuple[Any, str, dict[str, np.ndarray]]]) -> list[int]:
    """Add (mesh, label, scalar attributes) as new layers; the first becomes current.
    All or nothing."""
    before = ms.current_mesh_id()
    added: list[int] = []
    try:
        for mesh, label, attrs in layers:
            ms.add_mesh(mesh, label, set_as_current=True)
            added.append(ms.current_mesh_id())
            # attributes go on the layer: set on the Mesh before add_mesh, pymeshlab 2025.7
            # copies them so that save_current_mesh(__ca_vs__<name>=True) segfaults
            layer = ms.current_mesh()
            for name, values in attrs.items():
                layer.add_vertex_custom_scalar_attribute(values, name)
        ms.set_current_mesh(added[0])
    except BaseException:
        for mid in reversed(added):
            ms.set_current_mesh(mid)
            ms.delete_current_mesh()
        ms.set_current_mesh(before)
        raise
    return added


def generate_cpun_shape_completion(ms: "pymeshlab.MeshSet", **params: Any) -> dict[str, Any]:
    """CPUN shape completion of the current mesh's vertices, as a new layer.

    The current mesh's vertices (with their colours and normals where present) are the
    cloud; its faces are not used and stay, with the whole source layer, as they were. A
    new layer ``"<source> (CPUN completed)"``, a point cloud, holds every original vertex,
    unchanged and in order, then the completed vertices in ``completed_color``. Its vertex
    quality is the confidence (in [0, 1], 1 for originals), also stored with the completion
    flag and the estimated error as the custom scalar attributes ``confidence``,
    ``completed`` (0 or 1) and ``estimated_error`` (the mesh's units, 0 for originals); it
    becomes the current mesh. With ``selected=True`` only the holes that meet the current
    vertex selection are completed. With ``reconstruct_surface=True`` a screened Poisson
    surface of the new layer is added after it as ``"<source> (CPUN surface)"``.

    Parameters
    ----------
    ms : pymeshlab.MeshSet
    **params
        Every :class:`o3d_cpun.CompletionConfig` field under its own name and default
        (percentages also as ``pymeshlab.PercentageValue``, numbers as
        ``pymeshlab.PureValue``), plus the filter's own ``selected``, ``completed_color``,
        ``observed_color`` (RGB in [0, 1] or ``pymeshlab.Color``), ``reconstruct_surface``,
        ``poisson_depth`` and ``poisson_threads``. See
        ``meshlab_filter.print_filter_parameter_list(FILTER_NAME, expert=True)``.

    Returns
    -------
    dict
        ``points_in``, ``points_added``, ``points_out``, ``missing_regions`` (count),
        ``regions`` (list of dicts), ``final_loss`` and ``train_mse`` (None when nothing
        was missing), ``seconds`` (the whole filter), ``completion_seconds``,
        ``completed_mesh_id``, ``completed_mesh_label``, ``surface_mesh_id``,
        ``surface_vertices``, ``surface_faces``, ``surface_seconds``, ``poisson_threads``
        and ``normals_from`` (None without a surface), and ``report``, the core's full
        report as a dict.

    Raises
    ------
    FilterParameterError : an unknown parameter or a bad value (lists the valid ones).
    MeshSetError : not a MeshSet, no mesh, a current mesh with no vertices or not compact,
        or ``selected=True`` with no vertex selected.
    o3d_cpun.CompletionError : whatever the core raises (too few points, a degenerate
        cloud...). In every case the MeshSet is left as it was.
    """
    t0 = time.perf_counter()
    cfg, opts = resolve_parameters(params, FILTER_NAME)
    ml = import_pymeshlab()
    src = _read_source(ms)
    region = _region(src, opts)
    if region is None:
        res = complete_points(src.points, cfg, normals=src.normals)
    else:
        res = complete_points(src.points, cfg, normals=src.normals, region=region)
    mesh, attrs = _completed_mesh(ml, res, src, opts)
    layers = [(mesh, completed_layer_label(src.label, src.mesh_id), attrs)]
    work = None
    surface: dict[str, Any] = {"surface_mesh_id": None, "surface_vertices": None,
                               "surface_faces": None, "surface_seconds": None,
                               "poisson_threads": None, "normals_from": None}
    if opts.reconstruct_surface:
        t = time.perf_counter()
        work, threads, normals_from = _reconstruct(ml, res, opts)
        s = work.current_mesh()
        layers.append((s, surface_layer_label(src.label, src.mesh_id), {}))
        surface.update(surface_vertices=int(s.vertex_number()),
                       surface_faces=int(s.face_number()), poisson_threads=threads,
                       surface_seconds=time.perf_counter() - t, normals_from=normals_from)
    ids = _add_layers(ms, layers)
    if work is not None:
        surface["surface_mesh_id"] = ids[1]
    report = dict(res.report)
    fit = report["fit"] or {}         # None when nothing was missing
    return {
        "points_in": int(src.points.shape[0]),
        "points_added": int(res.n_completed),
        "points_out": int(res.points.shape[0]),
        "missing_regions": len(report["regions"]),
        "regions": list(report["regions"]),
        "final_loss": fit.get("final_loss"),
        "train_mse": fit.get("train_mse"),
        "seconds": time.perf_counter() - t0,
        "completion_seconds": report["seconds"]["total"],
        "completed_mesh_id": ids[0],
        "completed_mesh_label": layers[0][1],
        **surface,
        "report": report,
    }
