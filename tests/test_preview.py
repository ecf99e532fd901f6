"""The static PNG preview: the object faces the viewer by its own axes, completed points
are coloured by confidence with a colour bar, the file is written atomically."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

pytest.importorskip("matplotlib", reason="the preview needs matplotlib (the viz extra)")

from o3d_cpun import CompletionConfig, complete_points  # noqa: E402
from o3d_cpun.core.evaluation import shapes  # noqa: E402
from o3d_cpun.errors import ConfigError, InputError  # noqa: E402
from o3d_cpun.review.preview import (UPRIGHT_TOLERANCE_DEG, preview_figure, save_preview,
                                     view_axes)

SMALL = CompletionConfig(epochs=30, restarts=1, max_fit_points=300)
AXES = (0.8, 0.45, 0.25)            # semi-axes: clearly a largest, a middle, a smallest


def _rotation(seed: int) -> np.ndarray:
    q, r = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


def _elongated(n: int = 3000, seed: int = 0) -> np.ndarray:
    return shapes.ellipsoid(n, seed, axes=AXES)[0]


@pytest.fixture(scope="module")
def result():
    """A completed ellipsoid whose long axis is x and short axis z, a cap cut away."""
    p = _elongated(2500)
    cut = shapes.cut_cap(p, [0.3, 0.5, 0.8], np.radians(35))
    r = complete_points(p[~cut], config=SMALL)
    assert r.n_completed > 0
    return r


@pytest.fixture(scope="module")
def nothing(result):
    """The same completion with every point marked observed (nothing completed)."""
    return dataclasses.replace(result, completed_mask=np.zeros_like(result.completed_mask),
                               confidence=np.ones_like(result.confidence))


def _upright(rot: np.ndarray) -> bool:
    """Whether z lies near the rotated cloud's largest or middle axis (the z-up case)."""
    return np.abs(rot[2, :2]).max() >= np.cos(np.radians(UPRIGHT_TOLERANCE_DEG))


#: Seeds of rotations that are not the z-up exception (z far from the two larger axes).
TILTED = [s for s in range(40) if not _upright(_rotation(s))][:6]


@pytest.mark.parametrize("seed", TILTED)
def test_view_axes_follow_a_rotated_elongated_cloud(seed):
    rot = _rotation(seed)
    p = _elongated() @ rot.T
    right, up, out = view_axes(p)
    assert abs(right @ rot[:, 0]) > 0.99            # the largest extent across
    assert abs(up @ rot[:, 1]) > 0.99
    assert abs(out @ rot[:, 2]) > 0.99              # the smallest toward the viewer
    axes = np.stack([right, up, out])
    np.testing.assert_allclose(axes @ axes.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(axes) == pytest.approx(1.0)   # a rotation: the picture is not mirrored


def test_view_axes_keep_z_up_for_an_upright_cloud():
    # long axis z, short axis x: a standing object keeps standing
    p = shapes.ellipsoid(3000, 1, axes=(0.25, 0.45, 0.8))[0] + [5.0, -3.0, 100.0]
    right, up, out = view_axes(p)
    np.testing.assert_allclose(up, [0.0, 0.0, 1.0])
    assert abs(right[1]) > 0.99 and abs(out[0]) > 0.99


def test_view_axes_do_not_stand_a_flat_cloud_on_its_edge():
    # z is the smallest axis (a plate lying flat): seen from above, not edge-on
    p = shapes.ellipsoid(3000, 2, axes=(0.8, 0.45, 0.1))[0]
    right, up, out = view_axes(p)
    assert abs(out[2]) > 0.99 and abs(right[0]) > 0.99


def test_view_axes_keep_an_explicit_up():
    rot = _rotation(TILTED[1])
    p = _elongated() @ rot.T
    right, up, out = view_axes(p, up="-y")
    np.testing.assert_allclose(up, [0.0, -1.0, 0.0])
    assert abs(right @ up) < 1e-12 and abs(out @ up) < 1e-12
    right, up, out = view_axes(p, up=rot[:, 2] * 7.0)
    np.testing.assert_allclose(up, rot[:, 2], atol=1e-12)
    assert abs(right @ rot[:, 0]) > 0.99            # the largest across the given up


def test_view_axes_turn_the_completed_side_toward_the_viewer():
    rot = _rotation(TILTED[2])
    p = _elongated() @ rot.T
    free = view_axes(p)
    behind = p[(p - p.mean(0)) @ free[2] < -0.1]
    turned = view_axes(p, toward=behind)
    np.testing.assert_allclose(turned[1], free[1])          # half a turn about up
    np.testing.assert_allclose(turned[[0, 2]], -free[[0, 2]])
    assert ((behind - p.mean(0)) @ turned[2]).mean() > 0
    in_front = view_axes(p, toward=p[(p - p.mean(0)) @ free[2] > 0.1])
    np.testing.assert_allclose(in_front, free)


def test_view_axes_ignore_the_cloud_scale():
    p = _elongated() @ _rotation(TILTED[3]).T
    np.testing.assert_allclose(view_axes(p * 1e-200), view_axes(p), atol=1e-9)
    np.testing.assert_allclose(view_axes(p * 1e200 + 1e201), view_axes(p), atol=1e-6)


@pytest.mark.parametrize("up, match", [((0, 0, 0), "not all zero"), ("up", "must be"),
                                       ((1, np.nan, 0), "finite")])
def test_view_axes_refuse_a_meaningless_up(up, match):
    with pytest.raises(ConfigError, match=match):
        view_axes(_elongated(), up=up)


def test_view_axes_refuse_a_cloud_without_finite_points():
    with pytest.raises(InputError, match="no finite point"):
        view_axes(np.full((5, 3), np.nan))
    with pytest.raises(InputError, match=r"\(n, 3\)"):
        view_axes(np.zeros((5, 2)))


def test_preview_draws_the_rotated_cloud_with_its_largest_extent_across(result):
    rot = _rotation(TILTED[0])
    turned = dataclasses.replace(result, points=result.points @ rot.T)
    fig = preview_figure(turned, views=((0, 0),))
    try:
        ax = fig.axes[0]
        # the drawing's x is across the picture, -y out of it, z up; the camera looks
        # along +y (azimuth -90, elevation 0)
        x, y, z = (np.asarray(a) for a in ax.collections[0]._offsets3d)
        assert (ax.elev, ax.azim) == (0.0, -90.0)
        spread = [np.ptp(a) for a in (x, z, y)]
        np.testing.assert_allclose(spread, 2 * np.asarray(AXES), rtol=0.08)
    finally:
        import matplotlib.pyplot as plt
        plt.close(fig)


def test_preview_colours_completed_points_by_confidence_with_a_colour_bar(result):
    fig = preview_figure(result)
    try:
        bars = [ax for ax in fig.axes if ax.get_label() == "<colorbar>"]
        assert len(bars) == 1
        assert "confidence" in bars[0].get_ylabel()
        ax = fig.axes[0]
        done = [c for c in ax.collections if c.get_label().startswith("completed")]
        assert len(done) == 1
        np.testing.assert_array_equal(done[0].get_array(),
                                      result.confidence[result.completed_mask])
        assert done[0].get_clim() == (0.0, 1.0)
    finally:
        import matplotlib.pyplot as plt
        plt.close(fig)


def test_preview_with_one_completed_colour_has_no_colour_bar(result):
    fig = preview_figure(result, completed_color=(1.0, 0.55, 0.0))
    try:
        assert not [ax for ax in fig.axes if ax.get_label() == "<colorbar>"]
        done = [c for c in fig.axes[0].collections if c.get_label().startswith("completed")]
        np.testing.assert_allclose(done[0].get_facecolor()[0][:3], (1.0, 0.55, 0.0))
    finally:
        import matplotlib.pyplot as plt
        plt.close(fig)


def test_preview_of_nothing_completed_has_no_colour_bar(nothing, tmp_path):
    fig = preview_figure(nothing)
    try:
        assert not [ax for ax in fig.axes if ax.get_label() == "<colorbar>"]
    finally:
        import matplotlib.pyplot as plt
        plt.close(fig)
    assert save_preview(nothing, tmp_path / "n.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_save_preview_replaces_the_file_atomically(result, tmp_path):
    out = tmp_path / "p.png"
    out.write_bytes(b"old")
    assert save_preview(result, out, title="scan") == out
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert sorted(f.name for f in tmp_path.iterdir()) == ["p.png"]     # no temporary left


def test_save_preview_leaves_the_old_file_on_a_bad_argument(result, tmp_path):
    out = tmp_path / "p.png"
    out.write_bytes(b"old")
    with pytest.raises(ConfigError, match="observed_color"):
        save_preview(result, out, observed_color=(2, 0, 0))
    with pytest.raises(ConfigError, match="views"):
        save_preview(result, out, views=())
    assert out.read_bytes() == b"old"
    assert sorted(f.name for f in tmp_path.iterdir()) == ["p.png"]
