"""Mesh files (STL ascii and binary, OBJ, OFF), polygons split into triangle fans (also
for PLY faces), and points sampled uniformly by area from a mesh's surface."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from ..errors import InputError
from .common import MeshArrays, _err
from .text import _nonblank_lines, _table


def _fans(path: Path, polys: list | np.ndarray, nv: int, what: str) -> np.ndarray:
    if isinstance(polys, np.ndarray):
        groups = {polys.shape[1]: (np.arange(polys.shape[0]), polys.astype(np.int64))}
    else:
        groups = {}
        by_len: dict[int, list[int]] = {}
        for i, p in enumerate(polys):
            by_len.setdefault(len(p), []).append(i)
        for k, idx in by_len.items():
            groups[k] = (np.array(idx), np.array([polys[i] for i in idx], np.int64)
                         .reshape(len(idx), k))
    tris = []
    for k, (idx, p) in groups.items():
        if k == 0:
            continue
        if p.min() < 0 or p.max() >= nv:
            bad = idx[int(np.argmax(((p < 0) | (p >= nv)).any(axis=1)))]
            raise _err(path, f"{what} {bad} has a vertex index outside the {nv} vertices")
        if k < 3:
            continue                     # an edge or a point: no surface
        j = np.arange(1, k - 1)
        t = np.stack([np.repeat(p[:, :1], k - 2, axis=1), p[:, j], p[:, j + 1]], axis=2)
        tris.append((np.repeat(idx, k - 2), t.reshape(-1, 3)))
    if not tris:
        return np.empty((0, 3), np.int64)
    order = np.argsort(np.concatenate([o for o, _ in tris]), kind="stable")
    return np.concatenate([t for _, t in tris])[order]


# --- meshes ---------------------------------------------------------------------------

def _read_stl(path: Path, data: bytes) -> MeshArrays:
    if len(data) >= 84:
        n = int(np.frombuffer(data, "<u4", 1, 80)[0])
        if len(data) == 84 + 50 * n:
            dt = np.dtype([("normal", "<f4", (3,)), ("v", "<f4", (3, 3)), ("attr", "<u2")])
            arr = np.frombuffer(data, dt, n, 84)
            v = arr["v"].reshape(-1, 3).astype(np.float64)
            return MeshArrays(v, np.arange(3 * n, dtype=np.int64).reshape(n, 3))
    if not data.lstrip().lower().startswith(b"solid"):
        n_txt = (f"{int(np.frombuffer(data, '<u4', 1, 80)[0])} triangle(s) = "
                 f"{84 + 50 * int(np.frombuffer(data, '<u4', 1, 80)[0])} bytes"
                 if len(data) >= 84 else "no header")
        raise _err(path, f"a corrupt or cut binary STL: its header declares {n_txt}, the file "
                         f"has {len(data)} bytes")
    lines = [ln.split() for ln in _nonblank_lines(data.replace(b"\r", b" "))]
    facets = sum(1 for t in lines if t[0].lower() == b"facet")
    verts = [t for t in lines if t[0].lower() == b"vertex"]
    if not any(t[0].lower() == b"endsolid" for t in lines):
        raise _err(path, "an ASCII STL without 'endsolid': a cut file")
    if len(verts) != 3 * facets:
        raise _err(path, f"an ASCII STL with {facets} facet(s) but {len(verts)} vertices")
    for k, t in enumerate(verts):
        if len(t) != 4:
            raise _err(path, f"STL vertex {k} has {len(t) - 1} coordinate(s), not 3")
    v = _table(path, b"\n".join(b" ".join(t[1:]) for t in verts), len(verts), 3,
               "STL vertex") if verts else np.empty((0, 3))
    return MeshArrays(v, np.arange(len(verts), dtype=np.int64).reshape(-1, 3))


def _read_obj(path: Path, data: bytes) -> MeshArrays:
    v_lines, vn_lines, faces = [], [], []
    body = data.replace(b"\r", b" ") if b"\r" in data else data
    for k, line in enumerate(body.split(b"\n"), start=1):
        line = line.split(b"#", 1)[0]
        tok = line.split()
        if not tok:
            continue
        if tok[0] == b"v":
            if len(tok) not in (4, 5, 7):
                raise _err(path, f"line {k}: a vertex with {len(tok) - 1} value(s) (3, 4 or 6 "
                                 "expected): a cut or corrupt file")
            v_lines.append((k, tok[1:]))
        elif tok[0] == b"vn":
            if len(tok) != 4:
                raise _err(path, f"line {k}: a normal with {len(tok) - 1} value(s), not 3")
            vn_lines.append(b" ".join(tok[1:]))
        elif tok[0] == b"f":
            faces.append((k, len(v_lines), len(vn_lines), tok[1:]))
    widths = {len(t) for _, t in v_lines}
    if len(widths) > 1:
        k, t = next((k, t) for k, t in v_lines if len(t) != len(v_lines[0][1]))
        raise _err(path, f"line {k}: a vertex with {len(t)} value(s), the first has "
                         f"{len(v_lines[0][1])}")
    width = widths.pop() if widths else 3
    vals = _table(path, b"\n".join(b" ".join(t) for _, t in v_lines), len(v_lines), width,
                  "OBJ vertex") if v_lines else np.empty((0, 3))
    nv = vals.shape[0]
    vn = _table(path, b"\n".join(vn_lines), len(vn_lines), 3, "OBJ normal") if vn_lines \
        else np.empty((0, 3))
    polys, corner_normals = [], []
    for k, at_v, at_n, toks in faces:
        idx, nidx = [], []
        for t in toks:
            parts = t.split(b"/")
            i = _obj_index(path, parts[0], at_v, nv, k, "vertex")
            idx.append(i)
            if len(parts) == 3 and parts[2]:
                nidx.append((i, _obj_index(path, parts[2], at_n, vn.shape[0], k, "normal")))
        polys.append(idx)
        corner_normals.extend(nidx)
    tris = _fans(path, polys, nv, "OBJ face")
    normals = None
    if corner_normals:
        normals = np.full((nv, 3), np.nan)
        ci = np.array(corner_normals, np.int64)
        normals[ci[:, 0]] = vn[ci[:, 1]]
        if np.isnan(normals).any():
            normals = None                  # some vertices have no normal: use the facets'
    colors = vals[:, 3:6].copy() if width == 6 else None
    return MeshArrays(vals[:, :3].copy(), tris, normals, colors)


def _obj_index(path: Path, tok: bytes, defined: int, total: int, line: int, what: str) -> int:
    if not re.fullmatch(rb"[+-]?[0-9]+", tok):
        raise _err(path, f"line {line}: {tok[:20]!r} is not a {what} index")
    i = int(tok)
    i = i - 1 if i > 0 else defined + i
    if i < 0 or i >= total or int(tok) == 0:
        raise _err(path, f"line {line}: the {what} index {int(tok)} is outside the {total} "
                         f"{what}(s)")
    return i


def _read_off(path: Path, data: bytes) -> MeshArrays:
    body = data.replace(b"\r", b" ") if b"\r" in data else data
    lines = [ln for ln in (ln.split(b"#", 1)[0] for ln in body.split(b"\n")) if ln.strip()]
    first = lines[0].split() if lines else []
    kw = first[0].upper() if first else b""
    if kw not in (b"OFF", b"COFF", b"NOFF", b"CNOFF", b"NCOFF"):
        raise _err(path, "not an OFF file (the first line is not 'OFF', 'COFF', 'NOFF' or "
                         "'CNOFF')")
    counts = first[1:] if len(first) > 1 else (lines[1].split() if len(lines) > 1 else [])
    body_lines = lines[1:] if len(first) > 1 else lines[2:]
    if len(counts) not in (2, 3) or not all(c.isdigit() for c in counts):
        raise _err(path, "the OFF counts line (vertices faces edges) is missing or garbled")
    nv, nf = int(counts[0]), int(counts[1])
    if len(body_lines) < nv + nf:
        raise _err(path, f"truncated: the header declares {nv} vertices and {nf} faces but the "
                         f"file has {len(body_lines)} data line(s)")
    if len(body_lines) > nv + nf:
        raise _err(path, f"more data than the header declares ({nv} vertices and {nf} faces, "
                         f"{len(body_lines)} data lines)")
    nn = 3 if b"N" in kw else 0
    vals = _table(path, b"\n".join(body_lines[:nv]), nv, None, "OFF vertex") if nv \
        else np.empty((0, 3))
    width = vals.shape[1]
    if width < 3 + nn or (b"C" in kw and width not in (3 + nn + 3, 3 + nn + 4)) or \
            (b"C" not in kw and width != 3 + nn):
        raise _err(path, f"an {kw.decode()} vertex has {width} value(s)")
    polys = []
    for k, line in enumerate(body_lines[nv:]):
        tok = line.split()
        if not tok[0].isdigit() or len(tok) < 1 + int(tok[0]) or not all(
                t.isdigit() for t in tok[1:1 + int(tok[0])]):
            raise _err(path, f"OFF face {k} is cut or garbled: {line.strip()[:60]!r}")
        polys.append([int(t) for t in tok[1:1 + int(tok[0])]])
    tris = _fans(path, polys, nv, "OFF face")
    normals = vals[:, 3:6].copy() if nn else None
    colors = None
    if b"C" in kw:
        c = vals[:, 3 + nn:6 + nn]
        colors = c / 255.0 if (c > 1).any() else c.copy()
    return MeshArrays(vals[:, :3].copy(), tris, normals, colors)


def sample_surface(vertices: np.ndarray, triangles: np.ndarray, n: int, *, seed: int = 0,
                   vertex_normals: np.ndarray | None = None,
                   vertex_colors: np.ndarray | None = None
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Points uniform by area on a triangle mesh.

    Parameters
    ----------
    vertices : (v, 3) float64
    triangles : (t, 3) int64, indices into ``vertices``
    n : number of points, >= 1
    vertex_normals, vertex_colors : (v, 3) float, optional; interpolated when given

    Returns
    -------
    points : (n, 3) float64
    normals : (n, 3) float64, the interpolated vertex normals or else the triangle normals
    colors : (n, 3) float64 or None

    Raises
    ------
    InputError : ``n`` < 1, or a mesh without surface area.
    """
    if n < 1:
        raise InputError(f"sample must be a positive number of points, got {n}")
    rng = np.random.default_rng(seed)
    a, b, c = (vertices[triangles[:, k]] for k in range(3))
    cross = np.cross(b - a, c - a)
    area = np.linalg.norm(cross, axis=1)
    if not np.isfinite(area).all() or area.sum() <= 0:
        raise InputError("the mesh has no surface area to sample")
    t = rng.choice(triangles.shape[0], size=n, p=area / area.sum())
    # uniform barycentric coordinates (fold the unit square onto the triangle)
    u, w = rng.random(n), rng.random(n)
    flip = u + w > 1
    u[flip], w[flip] = 1 - u[flip], 1 - w[flip]
    bary = np.stack([1 - u - w, u, w], axis=1)

    def interp(attr: np.ndarray) -> np.ndarray:
        corners = np.stack([attr[triangles[t, k]] for k in range(3)], axis=1)
        return np.einsum("nk,nkd->nd", bary, corners)

    pts = interp(vertices)
    if vertex_normals is not None:
        nrm = interp(np.asarray(vertex_normals, dtype=np.float64))
    else:
        nrm = cross[t]
    nrm = nrm / np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-300)
    col = interp(np.asarray(vertex_colors, dtype=np.float64)) if vertex_colors is not None \
        else None
    return pts, nrm, col
