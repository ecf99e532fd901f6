"""The readers' rules, file format by file format: what a reader returns is what the file
holds, or the file is refused with CloudFileError; never a cloud Open3D would have filled
with memory after a token it could not parse."""

from __future__ import annotations

import os
import struct
import warnings

import numpy as np
import pytest

from o3d_cpun.errors import CloudFileError, InputError, InvalidPointsError
from o3d_cpun.io import (CloudFileWarning, check_file, read_arrays, read_cloud, read_mesh,
                         read_mesh_arrays, storable_attribute, write_cloud)

ROWS = np.array([[0.5, -1.25, 2.0], [3.0, 4.5, -0.125], [1e-3, 2e3, 7.0], [6.0, 5.0, 4.0]])


def _ply_ascii(path, rows, types=("float", "float", "float"), names=("x", "y", "z"),
               extra=""):
    head = ["ply", "format ascii 1.0", f"element vertex {len(rows)}"]
    head += [f"property {t} {n}" for t, n in zip(types, names)]
    path.write_text("\n".join(head) + "\n" + extra + "end_header\n"
                    + "".join(" ".join(str(v) for v in r) + "\n" for r in rows))
    return path


def _ply_binary(path, arr, endian="<", extra=b""):
    names = {"i1": "char", "u1": "uchar", "i2": "short", "u2": "ushort", "i4": "int",
             "u4": "uint", "f4": "float", "f8": "double"}
    fmt = "binary_little_endian" if endian == "<" else "binary_big_endian"
    head = ["ply", f"format {fmt} 1.0", f"element vertex {arr.shape[0]}"]
    head += [f"property {names[arr.dtype[n].str[1:]]} {n}" for n in arr.dtype.names]
    path.write_bytes(("\n".join(head) + "\nend_header\n").encode() + arr.tobytes() + extra)
    return path


def _refused(path, match, **kw):
    with pytest.raises(CloudFileError) as info:
        read_cloud(path, **kw)
    msg = str(info.value)
    assert msg.startswith(str(path)) and "\n" not in msg, msg
    assert match in msg, msg
    return msg


# --- numbers ----------------------------------------------------------------------------

@pytest.mark.parametrize("token, value", [("nan", np.nan), ("inf", np.inf),
                                          ("-Infinity", -np.inf), ("+NaN", np.nan)])
def test_nan_and_inf_words_are_read_as_such_and_the_rest_of_the_file_too(tmp_path, token,
                                                                         value):
    # Open3D stops reading at such a row and leaves the later rows uninitialised
    rows = [list(map(str, r)) for r in ROWS]
    rows[1][2] = token
    p = _ply_ascii(tmp_path / "w.ply", rows)
    got = read_arrays(p).positions
    want = ROWS.astype(np.float32)
    want[1, 2] = value
    assert got.dtype == np.float32
    np.testing.assert_array_equal(got, want)       # NaN where the file says nan
    assert np.isfinite(np.delete(got, 1, axis=0)).all()


@pytest.mark.parametrize("fmt", ["ply ascii", "ply binary", "pcd ascii", "pcd binary", "xyz",
                                 "pts"])
def test_a_nan_in_any_format_is_refused_by_the_completion_by_default(tmp_path, fmt):
    import o3d_cpun
    pytest.importorskip("open3d")
    pts = np.tile(ROWS, (20, 1)) + np.arange(80)[:, None]
    pts[7, 0] = np.nan
    text = "".join(" ".join(repr(float(v)) for v in r) + "\n" for r in pts)
    if fmt == "ply ascii":
        p = _ply_ascii(tmp_path / "n.ply", [[repr(float(v)) for v in r] for r in pts],
                       ("double",) * 3)
    elif fmt == "ply binary":
        arr = np.zeros(len(pts), [(n, "<f8") for n in "xyz"])
        for j, n in enumerate("xyz"):
            arr[n] = pts[:, j]
        p = _ply_binary(tmp_path / "n.ply", arr)
    elif fmt.startswith("pcd"):
        p = _pcd(tmp_path / "n.pcd", [("x", "f8"), ("y", "f8"), ("z", "f8")], pts.tolist(),
                 fmt.split()[1])
    else:
        p = tmp_path / f"n.{fmt}"
        p.write_text(text)
    cloud = read_cloud(p)
    assert np.isnan(cloud.point.positions.numpy()[7, 0])        # what the file says
    with pytest.raises(InvalidPointsError, match="row 7"):
        o3d_cpun.complete(cloud, min_points=4)


@pytest.mark.parametrize("token", ["1e999", "-1e400", "1_5", "0x1p3", "1e", "--1", "1.2.3",
                                   "nanx", "+-inf", "1,5", "\u00b9", "1d5", "."])
def test_tokens_python_float_accepts_or_garbage_are_refused_in_every_text_format(tmp_path,
                                                                                 token):
    rows = [list(map(str, r)) for r in ROWS]
    rows[2][1] = token
    body = "".join(" ".join(r) + "\n" for r in rows)
    files = {"ply": _ply_ascii(tmp_path / "t.ply", rows, types=("double",) * 3),
             "xyz": tmp_path / "t.xyz", "pts": tmp_path / "t.pts",
             "pcd": tmp_path / "t.pcd"}
    files["xyz"].write_text(body, encoding="utf-8")
    files["pts"].write_text(f"{len(rows)}\n" + body, encoding="utf-8")
    files["pcd"].write_text("VERSION 0.7\nFIELDS x y z\nSIZE 8 8 8\nTYPE F F F\nCOUNT 1 1 1\n"
                            f"WIDTH {len(rows)}\nHEIGHT 1\nPOINTS {len(rows)}\nDATA ascii\n"
                            + body, encoding="utf-8")
    for p in files.values():
        with pytest.raises(CloudFileError):
            read_arrays(p)


def test_a_number_too_large_for_a_float_property_is_refused(tmp_path):
    rows = [list(map(str, r)) for r in ROWS]
    rows[3][0] = "1e39"                         # a double, but not a float
    _refused(_ply_ascii(tmp_path / "f.ply", rows), "too large for a 32-bit float")
    np.testing.assert_array_equal(
        read_arrays(_ply_ascii(tmp_path / "d.ply", rows, types=("double",) * 3)).positions[3],
        [1e39, 5.0, 4.0])


def test_integer_properties_take_integral_values_inside_their_range(tmp_path):
    rows = [r.tolist() + [c] for r, c in zip(ROWS, ["0", "255", "17", "3"])]
    types = ("double",) * 3 + ("uchar",)
    names = ("x", "y", "z", "label")
    got = read_arrays(_ply_ascii(tmp_path / "ok.ply", rows, types, names))
    assert got.attributes["label"].dtype == np.uint8
    np.testing.assert_array_equal(got.attributes["label"][:, 0], [0, 255, 17, 3])
    for bad in ("256", "-1", "1.5", "nan"):
        rows[1][3] = bad
        _refused(_ply_ascii(tmp_path / "bad.ply", rows, types, names), "not an integer")


# --- PLY --------------------------------------------------------------------------------

@pytest.mark.parametrize("code", ["i1", "u1", "i2", "u2", "i4", "u4"])
@pytest.mark.parametrize("endian", ["<", ">"])
def test_integer_coordinates_are_read_as_float64(tmp_path, code, endian):
    # an int16 PLY used to be "the file holds no points"
    info = np.iinfo(code)
    vals = np.array([[info.min, 0, info.max], [1, 2, 3]], dtype=np.int64)
    arr = np.zeros(2, [(n, endian + code) for n in "xyz"])
    for j, n in enumerate("xyz"):
        arr[n] = vals[:, j]
    got = read_arrays(_ply_binary(tmp_path / "i.ply", arr, endian)).positions
    assert got.dtype == np.float64
    np.testing.assert_array_equal(got, vals.astype(np.float64))
    rows = vals.tolist()
    name = {"i1": "char", "u1": "uchar", "i2": "short", "u2": "ushort", "i4": "int",
            "u4": "uint"}[code]
    got = read_arrays(_ply_ascii(tmp_path / "a.ply", rows, (name,) * 3)).positions
    np.testing.assert_array_equal(got, vals.astype(np.float64))


def test_big_endian_little_endian_and_ascii_ply_read_the_same(tmp_path):
    dt = [("x", "f8"), ("y", "f8"), ("z", "f8"), ("nx", "f4"), ("ny", "f4"), ("nz", "f4"),
          ("red", "u1"), ("green", "u1"), ("blue", "u1"), ("intensity", "u2")]
    rng = np.random.default_rng(0)
    arr = np.zeros(50, dt)
    for n, t in dt:
        arr[n] = rng.integers(0, 200, 50) if t[0] == "u" else rng.normal(size=50)
    out = []
    for endian in "<>":
        a = arr.astype([(n, endian + t) for n, t in dt])
        out.append(read_arrays(_ply_binary(tmp_path / f"{endian == '<'}.ply", a, endian)))
    for a in out:
        np.testing.assert_array_equal(a.positions, np.stack([arr[c] for c in "xyz"], 1))
        np.testing.assert_array_equal(a.normals, np.stack([arr[c] for c in ("nx", "ny", "nz")],
                                                          1))
        np.testing.assert_array_equal(a.colors, np.stack([arr[c] for c in ("red", "green",
                                                                          "blue")], 1))
        np.testing.assert_array_equal(a.attributes["intensity"][:, 0], arr["intensity"])
        assert a.positions.dtype == np.float64 and a.colors.dtype == np.uint8


@pytest.mark.parametrize("which", ["x", "y", "z"])
def test_a_coordinate_that_is_a_list_property_is_refused(tmp_path, which):
    props = "".join(f"property list uchar float {n}\n" if n == which else f"property float {n}\n"
                    for n in "xyz")
    p = tmp_path / "l.ply"
    p.write_text(f"ply\nformat ascii 1.0\nelement vertex 1\n{props}end_header\n"
                 + " ".join("1 2" if n == which else "3" for n in "xyz") + "\n")
    _refused(p, f"vertex property {which!r} is a list")


def test_another_vertex_list_property_is_skipped_with_a_warning(tmp_path):
    p = tmp_path / "vl.ply"
    p.write_text("ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\n"
                 "property float z\nproperty list uchar int tags\nend_header\n"
                 "1 2 3 2 7 8\n4 5 6 0\n")
    with pytest.warns(CloudFileWarning, match="'tags' is not read"):
        got = read_arrays(p)
    np.testing.assert_array_equal(got.positions, [[1, 2, 3], [4, 5, 6]])
    assert got.attributes == {}


def test_duplicate_property_or_element_names_are_refused(tmp_path):
    p = _ply_ascii(tmp_path / "d.ply", ROWS.tolist(), ("float",) * 4, ("x", "y", "z", "x"))
    _refused(p, "declares the property 'x' twice")
    q = tmp_path / "e.ply"
    q.write_text("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
                 "property float z\nelement vertex 1\nproperty float x\nend_header\n1 2 3\n4\n")
    _refused(q, "declares the element 'vertex' twice")
    r = tmp_path / "d.pcd"
    r.write_text("VERSION 0.7\nFIELDS x y z x\nSIZE 4 4 4 4\nTYPE F F F F\nCOUNT 1 1 1 1\n"
                 "WIDTH 1\nHEIGHT 1\nPOINTS 1\nDATA ascii\n1 2 3 4\n")
    _refused(r, "declares the field 'x' twice")


def test_each_field_is_written_once_and_read_back_under_its_plain_name(tmp_path):
    conf = np.array([1.0, 0.25, 0.5], dtype=np.float32)
    p = write_cloud(tmp_path / "c.ply", ROWS[:3], attributes={
        "completed": np.array([0, 1, 1], np.uint8), "confidence": conf},
        cloudcompare=("completed", "confidence"), quality="confidence")
    head = p.read_bytes().split(b"end_header")[0].decode()
    names = [line.split()[-1] for line in head.splitlines() if line.startswith("property")]
    assert names == ["x", "y", "z", "scalar_completed", "scalar_confidence", "quality"]
    got = read_arrays(p)
    assert sorted(got.attributes) == ["completed", "confidence"]
    assert np.array_equal(got.attributes["confidence"][:, 0], conf)
    # a PCD has no CloudCompare names: the fields under their own
    q = write_cloud(tmp_path / "c.pcd", ROWS[:3], attributes={
        "completed": np.array([0, 1, 1], np.uint8), "confidence": conf},
        cloudcompare=("completed", "confidence"), quality="confidence")
    assert sorted(read_arrays(q).attributes) == ["completed", "confidence"]
    # older files held both names: read once
    arr = np.zeros(2, [("x", "f4"), ("y", "f4"), ("z", "f4"), ("confidence", "f4"),
                       ("scalar_confidence", "f4"), ("quality", "f4")])
    arr["confidence"] = arr["scalar_confidence"] = arr["quality"] = 0.5
    assert sorted(read_arrays(_ply_binary(tmp_path / "old.ply", arr)).attributes) == \
        ["confidence"]
    # a scalar_ property that differs from its namesake, or is not one of this library's
    # fields, is the file's own: kept under its name
    arr = np.zeros(2, [("x", "f4"), ("y", "f4"), ("z", "f4"), ("a", "f4"), ("scalar_a", "f4"),
                       ("scalar_b", "f4")])
    arr["scalar_a"] = 1
    assert sorted(read_arrays(_ply_binary(tmp_path / "s.ply", arr)).attributes) == \
        ["a", "scalar_a", "scalar_b"]
    with pytest.raises(InputError, match="not an attribute"):
        write_cloud(tmp_path / "x.ply", ROWS[:3], cloudcompare=("completed",))


def test_a_ply_mesh_with_polygons_is_split_into_triangles(tmp_path):
    p = tmp_path / "m.ply"
    p.write_text("ply\nformat ascii 1.0\nelement vertex 5\nproperty float x\nproperty float y\n"
                 "property float z\nelement face 2\nproperty list uchar int vertex_indices\n"
                 "end_header\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n0 0 1\n4 0 1 2 3\n3 0 1 4\n")
    m = read_mesh_arrays(p)
    np.testing.assert_array_equal(m.triangles, [[0, 1, 2], [0, 2, 3], [0, 1, 4]])
    bad = tmp_path / "b.ply"
    bad.write_text(p.read_text().replace("3 0 1 4", "3 0 1 5"))
    _refused(bad, "face 1 has a vertex index outside the 5 vertices")
    tri = tmp_path / "t.ply"                   # all triangles: read as one table
    tri.write_text(p.read_text().replace("4 0 1 2 3\n", "3 0 1 2\n3 0 2 3\n")
                   .replace("element face 2", "element face 3"))
    np.testing.assert_array_equal(read_mesh_arrays(tri).triangles,
                                  [[0, 1, 2], [0, 2, 3], [0, 1, 4]])


# --- PCD --------------------------------------------------------------------------------

def _pcd(path, fields, rows, kind="ascii"):
    names = [f[0] for f in fields]
    head = ("VERSION 0.7\nFIELDS " + " ".join(names)
            + "\nSIZE " + " ".join(str(np.dtype(f[1]).itemsize) for f in fields)
            + "\nTYPE " + " ".join({"f": "F", "i": "I", "u": "U"}[np.dtype(f[1]).kind]
                                   for f in fields)
            + "\nCOUNT " + " ".join("1" for _ in fields)
            + f"\nWIDTH {len(rows)}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {len(rows)}\n"
            f"DATA {kind}\n")
    if kind == "ascii":
        body = "".join(" ".join(str(v) for v in r) + "\n" for r in rows).encode()
    else:
        arr = np.zeros(len(rows), [(n, "<" + np.dtype(t).str[1:]) for n, t in fields])
        for j, n in enumerate(names):
            arr[n] = [r[j] for r in rows]
        body = arr.tobytes()
    path.write_bytes(head.encode() + body)
    return path


@pytest.mark.parametrize("kind", ["ascii", "binary"])
def test_a_pcd_label_field_is_read_and_written_in_a_type_open3d_reads(tmp_path, kind):
    # PCL's uint32 'label' used to complete and then fail in Open3D's PLY writer
    rows = [list(r) + [lab] for r, lab in zip(ROWS, [0, 7, 4_000_000_000, 2])]
    p = _pcd(tmp_path / f"l.{kind}.pcd", [("x", "f4"), ("y", "f4"), ("z", "f4"),
                                          ("label", "u4")], rows, kind)
    got = read_arrays(p)
    assert got.attributes["label"].dtype == np.uint32
    np.testing.assert_array_equal(got.attributes["label"][:, 0], [0, 7, 4_000_000_000, 2])
    out = write_cloud(tmp_path / "l.ply", got.positions, attributes=got.attributes)
    back = read_arrays(out).attributes["label"][:, 0]
    np.testing.assert_array_equal(back, [0, 7, 4_000_000_000, 2])   # exact, as a double
    o3d = pytest.importorskip("open3d")
    t = o3d.t.io.read_point_cloud(str(out))
    np.testing.assert_array_equal(t.point["label"].numpy()[:, 0], [0, 7, 4_000_000_000, 2])


def test_pcd_rgb_as_float_or_uint32_is_unpacked(tmp_path):
    packed = np.array([0x102030, 0xFF0080, 0, 0xFFFFFF], dtype=np.uint32)
    as_float = packed.view(np.float32)
    base = [("x", "f4"), ("y", "f4"), ("z", "f4")]
    want = np.stack([(packed >> 16) & 255, (packed >> 8) & 255, packed & 255], 1)
    for fields, vals, kind in (
            (base + [("rgb", "u4")], packed, "ascii"), (base + [("rgb", "u4")], packed, "binary"),
            (base + [("rgb", "f4")], as_float, "binary")):
        rows = [list(r) + [v] for r, v in zip(ROWS, vals.tolist())]
        got = read_arrays(_pcd(tmp_path / f"c{kind}.pcd", fields, rows, kind))
        np.testing.assert_array_equal(got.colors, want)
        assert got.colors.dtype == np.uint8


def _lzf_literals(data: bytes) -> bytes:
    """LZF that never compresses: runs of at most 32 literal bytes."""
    out = bytearray()
    for i in range(0, len(data), 32):
        chunk = data[i:i + 32]
        out += bytes([len(chunk) - 1]) + chunk
    return bytes(out)


def test_compressed_pcd_is_unpacked_and_a_corrupt_one_refused(tmp_path):
    n = len(ROWS)
    soa = b"".join(ROWS[:, j].astype("<f4").tobytes() for j in range(3))
    comp = _lzf_literals(soa)
    head = ("VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n"
            f"WIDTH {n}\nHEIGHT 1\nPOINTS {n}\nDATA binary_compressed\n").encode()
    good = tmp_path / "c.pcd"
    good.write_bytes(head + struct.pack("<II", len(comp), len(soa)) + comp)
    np.testing.assert_array_equal(read_arrays(good).positions, ROWS.astype(np.float32))
    # a back reference before the start of the output
    bad = tmp_path / "b.pcd"
    bad.write_bytes(head + struct.pack("<II", 3, len(soa)) + b"\xe0\xff\xff")
    _refused(bad, "compressed PCD data is corrupt")
    short = tmp_path / "s.pcd"
    short.write_bytes(head + struct.pack("<II", len(comp), len(soa) - 4) + comp)
    _refused(short, "unpacks to")
    huge = tmp_path / "h.pcd"                   # a header that claims an impossible ratio
    big = head.replace(f"WIDTH {n}".encode(), b"WIDTH 100000000").replace(
        f"POINTS {n}".encode(), b"POINTS 100000000")
    huge.write_bytes(big + struct.pack("<II", 6, 1_200_000_000) + b"\x00" * 6)
    _refused(huge, "cannot unpack")


def test_a_pcd_whose_points_disagree_with_width_and_height_is_refused(tmp_path):
    p = _pcd(tmp_path / "w.pcd", [("x", "f4"), ("y", "f4"), ("z", "f4")], ROWS.tolist())
    p.write_bytes(p.read_bytes().replace(b"WIDTH 4", b"WIDTH 5"))
    _refused(p, "POINTS 4 but WIDTH x HEIGHT = 5 x 1")


# --- text and mesh formats ----------------------------------------------------------------

def test_pts_colours_are_integers_0_to_255(tmp_path):
    p = tmp_path / "c.pts"
    p.write_text("2\n1 2 3 10 255 0 7\n4 5 6 20 1 2 3\n")
    got = read_arrays(p)
    np.testing.assert_array_equal(got.colors, [[255, 0, 7], [1, 2, 3]])
    np.testing.assert_array_equal(got.attributes["intensity"][:, 0], [10, 20])
    p.write_text("2\n1 2 3 10 256 0 7\n4 5 6 20 1 2 3\n")
    _refused(p, "not an integer of type uint8")


def test_obj_faces_with_slashes_negative_indices_and_polygons(tmp_path):
    p = tmp_path / "m.obj"
    p.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvn 0 0 1\n"
                 "f 1//1 2//1 3//1 4//1\nf -4/1/1 -3 -2\n")
    m = read_mesh_arrays(p)
    np.testing.assert_array_equal(m.triangles, [[0, 1, 2], [0, 2, 3], [0, 1, 2]])
    np.testing.assert_array_equal(m.vertex_normals, np.tile([0, 0, 1.0], (4, 1)))
    p.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nf 1 2 4\n")
    _refused(p, "the vertex index 4 is outside the 3 vertex(s)")
    p.write_text("v 0 0 inf\nv 1 0 0\nv 1 1 0\nf 1 2 3\n")
    assert np.isinf(read_arrays(p).positions[0, 2])          # the vertices: as they are
    with pytest.raises(InvalidPointsError, match="cannot be sampled"):
        read_cloud(p, sample=10)                              # the surface: none to sample


def test_binary_stl_vertices_and_a_cut_ascii_stl(tmp_path):
    tri = np.array([[[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[1, 0, 0], [1, 1, 0], [0, 1, 0]]],
                   np.float32)
    rec = np.zeros(2, [("n", "<f4", (3,)), ("v", "<f4", (3, 3)), ("a", "<u2")])
    rec["v"] = tri
    p = tmp_path / "b.stl"
    p.write_bytes(b"\0" * 80 + struct.pack("<I", 2) + rec.tobytes())
    assert check_file(p) == 2
    np.testing.assert_array_equal(read_arrays(p).positions,
                                  [[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]])
    assert read_mesh(p).triangles is not None if _has_open3d() else True
    a = tmp_path / "a.stl"
    a.write_text("solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\n"
                 "vertex 0 1 0\nendloop\nendfacet\n")
    _refused(a, "without 'endsolid'")


def _has_open3d() -> bool:
    try:
        import open3d  # noqa: F401
    except ImportError:
        return False
    return True


# --- writing ----------------------------------------------------------------------------

def test_write_cloud_stores_float16_and_bool_attributes_in_types_readers_know(tmp_path):
    half = np.array([0.5, 1.5, -2.0, 65504.0], np.float16)
    flag = np.array([True, False, True, True])
    for ext in ("ply", "pcd"):
        p = write_cloud(tmp_path / f"h.{ext}", ROWS, attributes={"h": half, "flag": flag})
        got = read_arrays(p).attributes
        assert got["h"].dtype == np.float32 and got["flag"].dtype == np.uint8
        np.testing.assert_array_equal(got["h"][:, 0], half.astype(np.float32))
        np.testing.assert_array_equal(got["flag"][:, 0], flag.astype(np.uint8))


def test_64_bit_integers_a_ply_cannot_hold_exactly_warn(tmp_path):
    ids = np.array([2**62 + 1, 1, 2, 3], np.int64)
    with pytest.warns(CloudFileWarning, match="rounds some of them"):
        write_cloud(tmp_path / "i.ply", ROWS, attributes={"ids": ids})
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        p = write_cloud(tmp_path / "i.pcd", ROWS, attributes={"ids": ids})   # PCD has I 8
    np.testing.assert_array_equal(read_arrays(p).attributes["ids"][:, 0], ids)


def test_write_cloud_refuses_what_it_cannot_store_before_writing(tmp_path):
    with pytest.raises(InputError, match="cannot be written"):
        write_cloud(tmp_path / "a.ply", ROWS, attributes={"two words": np.zeros(4)})
    with pytest.raises(InputError, match="complex"):
        storable_attribute("z", np.zeros(4, complex))
    with pytest.raises(InvalidPointsError, match="NaN or inf"):
        write_cloud(tmp_path / "b.ply", np.vstack([ROWS, [[np.nan, 0, 0]]]))
    with pytest.raises(CloudFileError, match="unsupported output type"):
        write_cloud(tmp_path / "c.xyz", ROWS)
    assert list(tmp_path.iterdir()) == []


def test_multi_column_attributes_are_written_as_numbered_columns(tmp_path):
    feat = np.arange(12, dtype=np.float32).reshape(4, 3)
    for ext in ("ply", "pcd"):
        got = read_arrays(write_cloud(tmp_path / f"m.{ext}", ROWS,
                                      attributes={"feat": feat})).attributes
        assert sorted(got) == ["feat_0", "feat_1", "feat_2"]
        np.testing.assert_array_equal(np.hstack([got[f"feat_{k}"] for k in range(3)]), feat)


def test_pcl_style_ply_normals_are_read_as_normals(tmp_path):
    from o3d_cpun.io import read_arrays
    pts = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], "<f4")
    nrm = np.array([[0, 0, 1], [0, 1, 0], [1, 0, 0]], "<f4")
    hdr = (b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\n"
           b"property float y\nproperty float z\nproperty float normal_x\n"
           b"property float normal_y\nproperty float normal_z\nend_header\n")
    (tmp_path / "pcl.ply").write_bytes(hdr + np.hstack([pts, nrm]).tobytes())
    a = read_arrays(tmp_path / "pcl.ply")
    np.testing.assert_array_equal(a.normals, nrm)
    assert not a.attributes


def test_a_fifo_or_a_device_as_input_is_refused_saying_what_it_is(tmp_path):
    from o3d_cpun.errors import CloudFileError
    from o3d_cpun.io import read_arrays
    os.mkfifo(tmp_path / "pipe.ply")
    with pytest.raises(CloudFileError, match="is a FIFO, not a regular file"):
        read_arrays(tmp_path / "pipe.ply")
    (tmp_path / "null.xyz").symlink_to("/dev/null")
    with pytest.raises(CloudFileError, match="is a character device, not a regular file"):
        read_arrays(tmp_path / "null.xyz")


def test_a_binary_ply_far_larger_than_its_header_says_is_refused_unread(tmp_path):
    import resource
    from o3d_cpun.errors import CloudFileError
    from o3d_cpun.io import read_arrays
    hdr = (b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\n"
           b"property float y\nproperty float z\nend_header\n")
    p = tmp_path / "sparse.ply"
    with open(p, "wb") as f:
        f.write(hdr + bytes(36))
        f.truncate(1 << 31)                   # 2 GB, nearly all of it a hole on disk
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    with pytest.raises(CloudFileError, match="the header does not describe the data"):
        read_arrays(p)
    assert resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before < 200 * 1024  # KB


def test_a_binary_pcd_far_larger_than_its_header_says_is_refused_unread(tmp_path):
    from o3d_cpun.errors import CloudFileError
    from o3d_cpun.io import read_arrays
    hdr = (b"VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 3\n"
           b"HEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 3\nDATA binary\n")
    p = tmp_path / "sparse.pcd"
    with open(p, "wb") as f:
        f.write(hdr + bytes(36))
        f.truncate(1 << 31)
    with pytest.raises(CloudFileError, match="the header does not describe the data"):
        read_arrays(p)
    p.write_bytes(hdr + bytes(20))
    with pytest.raises(CloudFileError, match="truncated"):
        read_arrays(p)
