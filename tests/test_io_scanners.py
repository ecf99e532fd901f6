"""The LAS / LAZ and E57 readers on files the tests write with laspy and libE57: what the
file holds comes back exactly (E57 poses applied), cut or corrupt files are refused with
CloudFileError, a missing package names its extra."""

from __future__ import annotations

import subprocess
import sys
import warnings

import numpy as np
import pytest

from o3d_cpun.core.evaluation import shapes
from o3d_cpun.errors import CloudFileError
from o3d_cpun.io import INPUT_SUFFIXES, CloudFileWarning, check_file, read_arrays


def _laspy():
    return pytest.importorskip("laspy", reason="laspy is not installed (the 'las' extra)")


def _lazrs():
    laspy = _laspy()
    if not laspy.LazBackend.detect_available():
        pytest.skip("no LAZ backend for laspy (lazrs, in the 'las' extra)")
    return laspy


def _libe57():
    pytest.importorskip("pye57", reason="pye57 is not installed (the 'e57' extra)")
    from pye57 import libe57
    return libe57


def _quiet_read(path):
    with warnings.catch_warnings():
        warnings.simplefilter("error")             # a file written cleanly reads cleanly
        return read_arrays(path)


# --- LAS / LAZ ------------------------------------------------------------------------

def write_las(path, n=500, seed=0, point_format=3, version="1.2", extra=(), offsets=None,
              colors16=True):
    """A LAS (or, for a .laz path, LAZ) file of n seeded points; returns the LasData."""
    laspy = _laspy()
    rng = np.random.default_rng(seed)
    h = laspy.LasHeader(point_format=point_format, version=version)
    h.scales = np.array([0.001, 0.0005, 0.01])
    h.offsets = np.array([431000.0, 5_300_000.0, 12.5] if offsets is None else offsets)
    if extra:
        h.add_extra_dims(list(extra))
    las = laspy.LasData(h)
    for axis in "XYZ":
        setattr(las, axis, rng.integers(-2_000_000, 2_000_000, n, dtype=np.int32))
    las.intensity = rng.integers(0, 65536, n, dtype=np.uint16)
    las.classification = rng.integers(0, 32, n, dtype=np.uint8)
    if "red" in las.point_format.dimension_names:
        top = 65536 if colors16 else 256
        for c in ("red", "green", "blue"):
            setattr(las, c, rng.integers(0, top, n, dtype=np.uint16))
    las.write(str(path))
    return las


def test_las_points_colours_intensity_and_classes_read_back_exactly(tmp_path):
    las = write_las(tmp_path / "s.las")
    got = _quiet_read(tmp_path / "s.las")
    scale, off = las.header.scales, las.header.offsets
    raw = np.stack([las.X, las.Y, las.Z], axis=1).astype(np.float64)
    assert got.positions.dtype == np.float64
    assert got.positions.tobytes() == (raw * scale + off).tobytes()
    np.testing.assert_array_equal(got.positions, np.stack([las.x, las.y, las.z], axis=1))
    rgb = np.stack([las.red, las.green, las.blue], axis=1)
    assert got.colors.dtype == np.float64 and got.colors.max() <= 1.0
    assert got.colors.tobytes() == (rgb / 65535.0).tobytes()
    assert got.attributes["intensity"].dtype == np.uint16
    np.testing.assert_array_equal(got.attributes["intensity"][:, 0], las.intensity)
    np.testing.assert_array_equal(got.attributes["classification"][:, 0], las.classification)
    assert got.normals is None and set(got.attributes) == {"intensity", "classification"}
    assert check_file(tmp_path / "s.las") == 500


def test_laz_reads_as_the_same_las(tmp_path):
    _lazrs()
    n = 60_000                                   # two chunks of the LAZ default (50,000)
    write_las(tmp_path / "s.las", n=n, point_format=7, version="1.4")
    write_las(tmp_path / "s.laz", n=n, point_format=7, version="1.4")
    a, b = _quiet_read(tmp_path / "s.las"), _quiet_read(tmp_path / "s.laz")
    assert (tmp_path / "s.laz").stat().st_size < (tmp_path / "s.las").stat().st_size
    assert a.positions.tobytes() == b.positions.tobytes()
    assert a.colors.tobytes() == b.colors.tobytes()
    assert a.attributes.keys() == b.attributes.keys()
    for k in a.attributes:
        assert a.attributes[k].tobytes() == b.attributes[k].tobytes()


def test_las_extra_dimensions_give_normals_and_attributes(tmp_path):
    laspy = _laspy()
    extra = [laspy.ExtraBytesParams(n, "f4") for n in ("NormalX", "NormalY", "NormalZ")]
    extra += [laspy.ExtraBytesParams("deviation", "i4", scales=np.array([0.25]),
                                     offsets=np.array([1.0])),
              laspy.ExtraBytesParams("echo width", "u1")]
    las = laspy.LasData(laspy.LasHeader(point_format=6, version="1.4"))
    las.header.add_extra_dims(extra)
    las = laspy.LasData(las.header)
    n = 40
    las.X, las.Y, las.Z = np.arange(n), np.arange(n) * 2, np.arange(n) * 3
    nrm = np.random.default_rng(1).normal(size=(n, 3)).astype(np.float32)
    las.NormalX, las.NormalY, las.NormalZ = nrm.T
    las.deviation = np.arange(n) * 0.25 + 1.0
    las["echo width"] = np.arange(n, dtype=np.uint8)
    las.write(str(tmp_path / "e.las"))
    with pytest.warns(CloudFileWarning, match="'echo width' is read as 'echo_width'"):
        got = read_arrays(tmp_path / "e.las")
    assert got.normals.dtype == np.float32
    np.testing.assert_array_equal(got.normals, nrm)
    assert got.attributes["deviation"].dtype == np.float64
    np.testing.assert_array_equal(got.attributes["deviation"][:, 0], np.arange(n) * 0.25 + 1.0)
    np.testing.assert_array_equal(got.attributes["echo_width"][:, 0], np.arange(n))
    assert got.colors is None and "NormalX" not in got.attributes


def test_las_extra_bytes_without_a_declared_type_are_skipped_with_a_warning(tmp_path):
    laspy = _laspy()
    las = write_las(tmp_path / "x.las", extra=[laspy.ExtraBytesParams("refl", "u2")])
    data = bytearray((tmp_path / "x.las").read_bytes())
    at = data.index(b"LASF_Spec") + 16                 # the extra-bytes record's id (4)
    assert data[at:at + 2] == b"\x04\x00"
    data[at:at + 2] = b"\x63\x00"                      # now a record laspy does not know
    (tmp_path / "x.las").write_bytes(bytes(data))
    with pytest.warns(CloudFileWarning, match="2 extra byte.* without a declared type"):
        got = read_arrays(tmp_path / "x.las")
    assert set(got.attributes) == {"intensity", "classification"}
    assert got.positions.tobytes() == np.stack([las.x, las.y, las.z], 1).tobytes()


def test_las_eight_bit_colours_are_read_as_sixteen_bit_with_a_warning(tmp_path):
    las = write_las(tmp_path / "c.las", colors16=False)
    with pytest.warns(CloudFileWarning, match="8-bit values"):
        got = read_arrays(tmp_path / "c.las")
    assert got.colors.tobytes() == (np.stack([las.red, las.green, las.blue], 1)
                                    / 65535.0).tobytes()


def test_cut_las_refused_even_at_a_point_boundary(tmp_path):
    write_las(tmp_path / "s.las")
    data = (tmp_path / "s.las").read_bytes()
    size = 34 * 500                          # point format 3: 34 bytes a point
    start = len(data) - size
    for cut, where in ((start + 34 * 100, "a point boundary"), (start + 34 * 100 + 7, "mid"),
                       (120, "in the header"), (4, "the signature only")):
        p = tmp_path / f"cut{cut}.las"
        p.write_bytes(data[:cut])
        with pytest.raises(CloudFileError, match="truncated") as info:
            read_arrays(p)
        assert str(info.value).startswith(str(p)), where


def test_las_with_more_points_than_its_header_declares_refused(tmp_path):
    write_las(tmp_path / "s.las")
    data = (tmp_path / "s.las").read_bytes()
    (tmp_path / "pad.las").write_bytes(data + b"\0" * 64)     # padding is fine
    assert len(read_arrays(tmp_path / "pad.las")) == 500
    (tmp_path / "more.las").write_bytes(data + data[-34 * 200:])
    with pytest.raises(CloudFileError, match="the header does not describe the data"):
        read_arrays(tmp_path / "more.las")


def test_cut_or_corrupt_laz_refused(tmp_path):
    _lazrs()
    write_las(tmp_path / "s.laz", n=3000)
    data = (tmp_path / "s.laz").read_bytes()
    for k, cut in enumerate((len(data) - 20, len(data) // 2)):
        (tmp_path / f"c{k}.laz").write_bytes(data[:cut])
        with pytest.raises(CloudFileError, match="cut or corrupt LAZ data"):
            read_arrays(tmp_path / f"c{k}.laz")


def test_laz_with_a_shifted_chunk_table_is_refused_not_a_crash(tmp_path):
    # bytes inserted into the compressed points move the chunk table away from where the
    # file says it is; lazrs would read garbage as the chunk count, allocate tens of
    # gigabytes and abort the process: run in a child so such a crash fails this test only
    _lazrs()
    write_las(tmp_path / "s.laz", n=3000)
    data = (tmp_path / "s.laz").read_bytes()
    k = len(data) // 2
    (tmp_path / "shift.laz").write_bytes(data[:k] + b"\x5a" * 23 + data[k:])
    code = ("import sys\nfrom o3d_cpun.io import read_arrays\nfrom o3d_cpun.errors import "
            "CloudFileError\ntry:\n    read_arrays(sys.argv[1])\nexcept CloudFileError as e:\n"
            "    print(e)\n")
    run = subprocess.run([sys.executable, "-c", code, str(tmp_path / "shift.laz")],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr[-2000:]
    assert "cut or corrupt LAZ data (its chunk table" in run.stdout, run.stdout


def test_a_file_that_is_not_las_is_refused(tmp_path):
    _laspy()
    (tmp_path / "x.las").write_bytes(b"ply\nformat ascii 1.0\n" * 20)
    with pytest.raises(CloudFileError, match="not a LAS file"):
        read_arrays(tmp_path / "x.las")


def test_a_las_without_points_is_refused(tmp_path):
    write_las(tmp_path / "e.las", n=0)
    with pytest.raises(CloudFileError, match="holds no points"):
        read_arrays(tmp_path / "e.las")
    assert check_file(tmp_path / "e.las") == 0


def test_missing_laspy_names_the_las_extra(tmp_path, monkeypatch):
    (tmp_path / "s.las").write_bytes(b"LASF" + b"\0" * 400)
    monkeypatch.setitem(sys.modules, "laspy", None)
    with pytest.raises(ImportError, match=r"pip install 'o3d-cpun\[las\]'"):
        read_arrays(tmp_path / "s.las")


def test_missing_laz_backend_names_the_las_extra(tmp_path, monkeypatch):
    laspy = _lazrs()
    write_las(tmp_path / "s.laz")
    monkeypatch.setattr(laspy.LazBackend, "detect_available", classmethod(lambda cls: ()))
    with pytest.raises(ImportError, match=r"lazrs: pip install 'o3d-cpun\[las\]'"):
        read_arrays(tmp_path / "s.laz")


# --- E57 ------------------------------------------------------------------------------

def write_e57(path, scans):
    """An E57 file written with libE57 itself. Each scan: a dict of field -> (values,
    node kind) with kinds "f4", "f8", ("int", lo, hi), ("scaled", lo, hi, scale), and
    optional "pose" ((w, x, y, z), (tx, ty, tz)) and "colorLimits" (lo, hi)."""
    lib = _libe57()
    imf = lib.ImageFile(str(path), "w")
    root = imf.root()
    imf.extensionsAdd("", lib.E57_V1_0_URI)
    imf.extensionsAdd("nor", "http://www.libe57.org/E57_NOR_surface_normals.txt")
    root.set("formatName", lib.StringNode(imf, "ASTM E57 3D Imaging Data File"))
    root.set("guid", lib.StringNode(imf, "{test-file}"))
    root.set("versionMajor", lib.IntegerNode(imf, 1))
    root.set("versionMinor", lib.IntegerNode(imf, 0))
    data3d = lib.VectorNode(imf, True)
    root.set("data3D", data3d)
    for i, scan in enumerate(scans):
        node = lib.StructureNode(imf)
        node.set("guid", lib.StringNode(imf, f"{{scan-{i}}}"))
        if "pose" in scan:
            (w, x, y, z), t = scan["pose"]
            pose, rot, tr = (lib.StructureNode(imf) for _ in range(3))
            for k, v in zip("wxyz", (w, x, y, z)):
                rot.set(k, lib.FloatNode(imf, float(v)))
            for k, v in zip("xyz", t):
                tr.set(k, lib.FloatNode(imf, float(v)))
            pose.set("rotation", rot)
            pose.set("translation", tr)
            node.set("pose", pose)
        if "colorLimits" in scan:
            lim = lib.StructureNode(imf)
            lo, hi = scan["colorLimits"]
            for c in ("Red", "Green", "Blue"):
                lim.set(f"color{c}Minimum", lib.IntegerNode(imf, lo))
                lim.set(f"color{c}Maximum", lib.IntegerNode(imf, hi))
            node.set("colorLimits", lim)
        fields = {k: v for k, v in scan.items() if k not in ("pose", "colorLimits")}
        proto = lib.StructureNode(imf)
        arrays = {}
        for name, (values, kind) in fields.items():
            if kind in ("f4", "f8"):
                prec = lib.FloatPrecision.E57_SINGLE if kind == "f4" else \
                    lib.FloatPrecision.E57_DOUBLE
                proto.set(name, lib.FloatNode(imf, 0.0, prec))
                arrays[name] = np.ascontiguousarray(values, np.float32 if kind == "f4"
                                                    else np.float64)
            elif kind[0] == "int":
                proto.set(name, lib.IntegerNode(imf, kind[1], kind[1], kind[2]))
                # doubles, converted by libE57 (the binding takes NumPy's int64 for 32 bits)
                arrays[name] = np.ascontiguousarray(values, np.float64)
            else:
                _, lo, hi, scale = kind
                proto.set(name, lib.ScaledIntegerNode(imf, 0, lo, hi, scale, 0.0))
                arrays[name] = np.ascontiguousarray(values, np.float64)
        points = lib.CompressedVectorNode(imf, proto, lib.VectorNode(imf, True))
        node.set("points", points)
        data3d.append(node)
        n = len(next(iter(arrays.values())))
        bufs = lib.VectorSourceDestBuffer()
        for name, a in arrays.items():
            bufs.append(lib.SourceDestBuffer(imf, name, a, n, True, True))
        writer = points.writer(bufs)
        writer.write(n)
        writer.close()
    imf.close()
    return path


def _xyz(p, kind="f8"):
    return {f"cartesian{a}": (p[:, k], kind) for k, a in enumerate("XYZ")}


def _rgb(c, lo=0, hi=255):
    return {f"color{a}": (c[:, k], ("int", lo, hi)) for k, a in enumerate(("Red", "Green",
                                                                             "Blue"))}


def test_e57_points_colours_intensity_read_back_exactly(tmp_path):
    rng = np.random.default_rng(0)
    p = rng.normal(size=(300, 3)) * 10
    c = rng.integers(0, 256, (300, 3))
    inten = rng.random(300)
    write_e57(tmp_path / "s.e57", [{**_xyz(p), **_rgb(c), "intensity": (inten, "f8"),
                                    "colorLimits": (0, 255)}])
    got = _quiet_read(tmp_path / "s.e57")
    assert got.positions.dtype == np.float64 and got.positions.tobytes() == p.tobytes()
    assert got.colors.tobytes() == (c / 255.0).tobytes()
    assert got.attributes["intensity"].dtype == np.float64
    assert got.attributes["intensity"][:, 0].tobytes() == inten.tobytes()
    assert got.normals is None and check_file(tmp_path / "s.e57") == 300


def test_e57_colours_scaled_by_their_limits(tmp_path):
    rng = np.random.default_rng(1)
    p = rng.normal(size=(50, 3))
    c16 = rng.integers(0, 65536, (50, 3))
    c12 = rng.integers(100, 4196, (50, 3))
    write_e57(tmp_path / "a.e57", [{**_xyz(p), **_rgb(c16, 0, 65535), "colorLimits": (0, 65535)}])
    write_e57(tmp_path / "b.e57", [{**_xyz(p), **_rgb(c12, 100, 4195)}])     # the fields' own
    np.testing.assert_array_equal(_quiet_read(tmp_path / "a.e57").colors, c16 / 65535.0)
    np.testing.assert_array_equal(_quiet_read(tmp_path / "b.e57").colors, (c12 - 100) / 4095.0)
    write_e57(tmp_path / "c.e57", [{**_xyz(p), **_rgb(c16, 0, 65535), "colorLimits": (0, 255)}])
    with pytest.raises(CloudFileError, match="colorRed values from .* outside the scan's limits"):
        read_arrays(tmp_path / "c.e57")


def test_e57_scans_merged_in_the_file_frame_with_their_poses(tmp_path):
    import pye57
    rng = np.random.default_rng(2)
    a, b = rng.normal(size=(200, 3)), rng.normal(size=(150, 3)) + 3
    q = np.array([0.9, 0.1, -0.3, 0.2])
    q /= np.linalg.norm(q)
    inten_a, inten_b = rng.random(200).astype(np.float32), rng.random(150).astype(np.float32)
    write_e57(tmp_path / "m.e57", [
        {**_xyz(a), "intensity": (inten_a, "f4")},
        {**_xyz(b), "intensity": (inten_b, "f4"), "pose": (q, (10.0, -4.0, 2.5))}])
    with pytest.warns(CloudFileWarning, match="2 scans read into one cloud of 350 points"):
        got = read_arrays(tmp_path / "m.e57")
    assert got.positions[:200].tobytes() == a.tobytes()       # no pose: the bits as written
    # pye57's reader (pyquaternion's rotation) as the reference for the second scan
    ref = pye57.E57(str(tmp_path / "m.e57")).read_scan(1, ignore_missing_fields=True)
    ref = np.stack([ref[f"cartesian{k}"] for k in "XYZ"], axis=1)
    np.testing.assert_allclose(got.positions[200:], ref, rtol=0, atol=1e-12)
    assert not np.allclose(got.positions[200:], b, atol=0.1)
    assert got.attributes["intensity"].dtype == np.float32
    np.testing.assert_array_equal(got.attributes["intensity"][:, 0],
                                  np.concatenate([inten_a, inten_b]))


def test_e57_normals_are_turned_by_the_pose(tmp_path):
    rng = np.random.default_rng(3)
    p = rng.normal(size=(60, 3))
    nrm = p / np.linalg.norm(p, axis=1, keepdims=True)
    s = np.sqrt(0.5)
    fields = {**_xyz(p), **{f"nor:normal{k}": (nrm[:, j], "f8") for j, k in enumerate("XYZ")}}
    write_e57(tmp_path / "n.e57", [{**fields, "pose": ((s, 0.0, 0.0, s), (0.0, 0.0, 1.0))}])
    got = _quiet_read(tmp_path / "n.e57")
    turn = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])    # 90 deg about z
    np.testing.assert_allclose(got.normals, nrm @ turn.T, atol=1e-15)
    np.testing.assert_allclose(got.positions, p @ turn.T + [0, 0, 1], atol=1e-15)


def test_e57_spherical_coordinates_become_cartesian(tmp_path):
    rng = np.random.default_rng(4)
    r, az, el = rng.uniform(1, 5, 80), rng.uniform(-np.pi, np.pi, 80), \
        rng.uniform(-1.2, 1.2, 80)
    write_e57(tmp_path / "s.e57", [{"sphericalRange": (r, "f8"), "sphericalAzimuth": (az, "f8"),
                                    "sphericalElevation": (el, "f8")}])
    got = _quiet_read(tmp_path / "s.e57").positions
    want = np.stack([r * np.cos(el) * np.cos(az), r * np.cos(el) * np.sin(az),
                     r * np.sin(el)], axis=1)
    np.testing.assert_array_equal(got, want)


def test_e57_invalid_points_are_left_out_with_a_warning(tmp_path):
    rng = np.random.default_rng(5)
    p = rng.normal(size=(100, 3))
    state = np.zeros(100, int)
    state[[3, 50, 51]] = [2, 1, 2]
    write_e57(tmp_path / "i.e57", [{**_xyz(p), "cartesianInvalidState": (state, ("int", 0, 2))}])
    with pytest.warns(CloudFileWarning, match="3 point.* marked invalid"):
        got = read_arrays(tmp_path / "i.e57")
    assert got.positions.tobytes() == p[state == 0].tobytes()


def test_e57_field_of_only_some_scans_is_not_read(tmp_path):
    rng = np.random.default_rng(6)
    p = rng.normal(size=(40, 3))
    c = rng.integers(0, 256, (40, 3))
    write_e57(tmp_path / "f.e57", [{**_xyz(p), **_rgb(c)}, _xyz(p + 1)])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        got = read_arrays(tmp_path / "f.e57")
    said = [str(w.message) for w in caught if w.category is CloudFileWarning]
    assert any("colors in 1 of the 2 scans only: not read" in m for m in said), said
    assert any("2 scans read into one cloud of 80 points" in m for m in said), said
    assert {w.filename for w in caught} == {__file__}        # the caller's line, not io's
    assert got.colors is None and len(got) == 80


def test_cut_or_corrupt_e57_refused(tmp_path):
    p = np.random.default_rng(7).normal(size=(2000, 3))
    data = write_e57(tmp_path / "s.e57", [_xyz(p)]).read_bytes()
    (tmp_path / "cut.e57").write_bytes(data[:len(data) // 2])
    with pytest.raises(CloudFileError, match="truncated or padded"):
        read_arrays(tmp_path / "cut.e57")
    flipped = bytearray(data)
    flipped[len(data) // 3] ^= 0xFF
    (tmp_path / "flip.e57").write_bytes(bytes(flipped))
    with pytest.raises(CloudFileError, match="checksum"):
        read_arrays(tmp_path / "flip.e57")
    _libe57()
    (tmp_path / "x.e57").write_bytes(b"not an e57 file" * 100)
    with pytest.raises(CloudFileError, match="not an E57 file"):
        read_arrays(tmp_path / "x.e57")


def test_e57_without_points_is_refused(tmp_path):
    write_e57(tmp_path / "e.e57", [])
    with pytest.raises(CloudFileError, match="holds no points"):
        read_arrays(tmp_path / "e.e57")


def test_missing_pye57_names_the_e57_extra(tmp_path, monkeypatch):
    (tmp_path / "s.e57").write_bytes(b"ASTM-E57" + b"\0" * 400)
    monkeypatch.setitem(sys.modules, "pye57", None)
    monkeypatch.setitem(sys.modules, "pye57.libe57", None)
    with pytest.raises(ImportError, match=r"pip install 'o3d-cpun\[e57\]'"):
        read_arrays(tmp_path / "s.e57")


# --- through the command line -----------------------------------------------------------

def test_scanner_files_are_inputs_of_the_command_line_and_batch():
    assert {".las", ".laz", ".e57"} <= set(INPUT_SUFFIXES)


def test_a_laz_scan_completes_through_the_command_line(tmp_path):
    laspy = _lazrs()
    pytest.importorskip("open3d")
    from o3d_cpun.cli.commands import main
    p, _ = shapes.sphere(1200, seed=3)
    p = p[~shapes.cut_cap(p, [0.8, 0.5, 0.3], np.radians(40))] * 2.0
    h = laspy.LasHeader(point_format=1, version="1.2")
    h.scales, h.offsets = np.array([1e-4] * 3), np.array([512_000.0, 4_100_000.0, 300.0])
    las = laspy.LasData(h)
    las.x, las.y, las.z = (p[:, k] + h.offsets[k] for k in range(3))
    las.intensity = np.arange(len(p), dtype=np.uint16) * 7
    las.write(str(tmp_path / "scan.laz"))
    src = _quiet_read(tmp_path / "scan.laz")
    out = tmp_path / "out.ply"
    assert main(["complete", str(tmp_path / "scan.laz"), "-o", str(out), "--epochs", "30",
                 "--restarts", "1", "--max-fit-points", "300", "--threads", "1",
                 "--strict", "-q"]) == 0
    got = read_arrays(out)
    n = len(src)
    assert len(got) > n
    assert got.positions[:n].tobytes() == src.positions.tobytes()   # originals bit-identical
    np.testing.assert_array_equal(got.attributes["intensity"][:n, 0], las.intensity)
    np.testing.assert_array_equal(got.attributes["completed"][:, 0], np.arange(len(got)) >= n)


def _crc32c(data: bytes) -> int:
    """CRC-32C (Castagnoli), the E57 page checksum."""
    table = []
    for i in range(256):
        c = i
        for _ in range(8):
            c = (c >> 1) ^ 0x82F63B78 if c & 1 else c >> 1
        table.append(c)
    c = 0xFFFFFFFF
    for x in data:
        c = table[(c ^ x) & 0xFF] ^ (c >> 8)
    return c ^ 0xFFFFFFFF


def _rewrite_e57(src, dst, old: bytes, new: bytes):
    """``src`` with ``old`` replaced by ``new`` (as long) in its logical bytes and every
    page's checksum recomputed: a file libE57 takes as well formed."""
    import struct
    data = src.read_bytes()
    pages = [data[i:i + 1024] for i in range(0, len(data), 1024)]
    logical = bytearray(b"".join(p[:1020] for p in pages))
    at = logical.find(old)
    assert at >= 0 and len(old) == len(new)
    logical[at:at + len(old)] = new
    out = bytearray()
    for k in range(len(pages)):
        chunk = bytes(logical[k * 1020:(k + 1) * 1020])
        out += chunk + struct.pack(">I", _crc32c(chunk))
    dst.write_bytes(bytes(out))
    return dst


@pytest.mark.parametrize("count, match", [
    (b"1500", "declares 1500 points but its data holds 3000"),
    (b"300x", "declares recordCount='300x': not a count"),
    (b"3e99", "declares recordCount='3e99': not a count"),
])
def test_an_e57_header_that_miscounts_its_points_is_refused(tmp_path, count, match):
    _libe57()
    p = np.random.default_rng(0).normal(size=(3000, 3))
    good = write_e57(tmp_path / "good.e57", [_xyz(p)])
    assert len(read_arrays(good)) == 3000
    same = _rewrite_e57(good, tmp_path / "same.e57", b'recordCount="3000"',
                        b'recordCount="3000"')
    assert len(read_arrays(same)) == 3000            # the rewrite itself breaks nothing
    bad = _rewrite_e57(good, tmp_path / "bad.e57", b'recordCount="3000"',
                       b'recordCount="' + count + b'"')
    with pytest.raises(CloudFileError, match=match):
        read_arrays(bad)


@pytest.mark.parametrize("field, value, match", [
    (131, 0.0, "scales"), (131, float("nan"), "scales"), (155, float("inf"), "offsets")])
def test_a_las_scale_of_zero_or_nan_or_an_infinite_offset_is_a_corrupt_header(
        tmp_path, field, value, match):
    import struct
    _laspy()
    path = tmp_path / "s.las"
    write_las(path)
    data = bytearray(path.read_bytes())
    data[field:field + 8] = struct.pack("<d", value)          # X's scale or offset
    path.write_bytes(bytes(data))
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)        # no raw NumPy warning
        with pytest.raises(CloudFileError, match=f"header's {match}"):
            read_arrays(path)
