"""The package builds as a wheel and an sdist that install and work in a clean venv."""

from __future__ import annotations

import subprocess
import sys
import sysconfig
import venv
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

pytestmark = pytest.mark.slow

SMOKE = """
import sys, numpy as np, o3d_cpun
assert o3d_cpun.__file__.startswith(sys.prefix), o3d_cpun.__file__
from o3d_cpun.core.evaluation import shapes
p, _ = shapes.sample_shape("ellipsoid", 1500, 0)
r = o3d_cpun.complete_points(p[p[:, 2] < np.quantile(p[:, 2], 0.7)], o3d_cpun.CompletionConfig(
    epochs=5, restarts=1, max_fit_points=200))
assert r.n_completed > 0 and np.isfinite(r.points).all()
import meshlab_filter  # the filter ships in the same distribution
print("ok", o3d_cpun.__version__)
"""


@pytest.fixture(scope="module")
def dist(tmp_path_factory) -> Path:
    pytest.importorskip("build", reason="the 'build' package (test extra) is not installed")
    out = tmp_path_factory.mktemp("dist")
    subprocess.run([sys.executable, "-m", "build", "--no-isolation", "--outdir", str(out),
                    str(ROOT)], check=True, capture_output=True, timeout=600)
    return out


def _clean_venv(where: Path, without: tuple[str, ...] = ()) -> Path:
    """A new venv whose only view of this environment is its installed dependencies (a
    .pth line; the editable install's own finder is not processed from there). ``without``:
    distributions left out of that view (their top-level names, as prefixes): a folder of
    links to every other entry stands in for site-packages."""
    venv.create(where, with_pip=True)
    py = where / "bin" / "python"
    site = subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()"
                           "['purelib'])"], check=True, capture_output=True,
                          text=True).stdout.strip()
    deps = Path(sysconfig.get_paths()["purelib"])
    if without:
        view = where / "deps"
        view.mkdir()
        for entry in deps.iterdir():
            if not entry.name.lower().startswith(without):
                (view / entry.name).symlink_to(entry)
        deps = view
    (Path(site) / "deps.pth").write_text(f"{deps}\n")
    return py


def test_sdist_holds_every_module_and_the_readme(dist):
    import tarfile
    (sdist,) = dist.glob("*.tar.gz")
    with tarfile.open(sdist) as tar:
        names = {n.split("/", 1)[1] for n in tar.getnames() if "/" in n}
    wanted = {str(p.relative_to(ROOT)) for pkg in ("o3d_cpun", "meshlab_filter")
              for p in (ROOT / pkg).rglob("*.py")}
    assert wanted <= names, sorted(wanted - names)
    assert {"README.md", "pyproject.toml"} <= names


def test_wheel_built_from_the_sdist_installs_and_completes_in_a_clean_venv(dist, tmp_path):
    # python -m build makes the wheel from the sdist, so this checks both
    (artefact,) = dist.glob("*.whl")
    py = _clean_venv(tmp_path / "venv")
    subprocess.run([str(py), "-m", "pip", "install", "-q", "--no-deps", "--no-index",
                    "--no-build-isolation", str(artefact)], check=True, capture_output=True,
                   timeout=600)
    run = subprocess.run([str(py), "-c", SMOKE], capture_output=True, text=True, timeout=600,
                         cwd=tmp_path)
    assert run.returncode == 0, run.stderr[-2000:]
    assert run.stdout.startswith("ok ")
    cli = subprocess.run([str(tmp_path / "venv" / "bin" / "o3d-cpun"), "--version"],
                         capture_output=True, text=True, timeout=120)
    assert cli.returncode == 0 and "o3d-cpun" in cli.stdout + cli.stderr


NO_TORCH = """
import sys, numpy as np, o3d_cpun
try:
    import torch
    raise SystemExit("torch is importable")
except ImportError:
    pass
from o3d_cpun.core.evaluation import shapes
p, _ = shapes.ellipsoid(2000, seed=4)
obs = p[~shapes.cut_box(p, [0.15, -1, -1], [1, 1, 1])]
r = o3d_cpun.complete_points(obs, max_fit_points=400)            # the default solver
assert r.n_completed > 0 and np.isfinite(r.points).all()
assert r.report["versions"]["torch"] is None
for kw in ({"preset": "paper", "epochs": 2}, {"network": "auto", "epochs": 2}):
    try:
        o3d_cpun.complete_points(obs, **kw)
        raise SystemExit(f"{kw} ran without torch")
    except ImportError as e:
        assert "o3d-cpun[torch]" in str(e), e
print("ok")
"""


def test_the_wheel_completes_at_the_defaults_in_a_clean_venv_without_torch(dist, tmp_path):
    (artefact,) = dist.glob("*.whl")
    py = _clean_venv(tmp_path / "venv", without=("torch", "functorch", "nvidia", "triton"))
    subprocess.run([str(py), "-m", "pip", "install", "-q", "--no-deps", "--no-index",
                    "--no-build-isolation", str(artefact)], check=True, capture_output=True,
                   timeout=600)
    run = subprocess.run([str(py), "-c", NO_TORCH], capture_output=True, text=True,
                         timeout=600, cwd=tmp_path)
    assert run.returncode == 0, run.stdout[-1000:] + run.stderr[-2000:]
    assert run.stdout.strip().endswith("ok")


def test_all_extra_leaves_open3d_choice_to_the_user():
    import tomllib
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    extras = meta["optional-dependencies"]
    assert not any("open3d" in dep for dep in extras["all"])
    # the default path needs no torch: it is an extra, unpinned, and not part of "all"
    assert not any(d.startswith("torch") for d in meta["dependencies"])
    assert any(d.startswith("torch") and "==" not in d for d in extras["torch"])
    assert not any("torch" in dep for dep in extras["all"])
