"""The size of a fresh install: the wheel with its dependencies, in a new venv.

Builds the wheel from this checkout (``python -m build --wheel --no-isolation``), creates
a clean venv in a temporary folder, installs the wheel there with pip from the package
index (the dependencies the wheel names, nothing from this environment) and reports the
bytes of the venv's site-packages, the packages installed and the seconds, then checks
that the install completes a cloud at the defaults and that torch is not among them.
``--extras`` installs ``o3d-cpun[EXTRAS]`` instead (never ``torch`` from the index: an
unpinned torch is a multi-gigabyte CUDA build). Needs the package index.

    python -m benchmarks.install_size [--extras review] [--json out/install.json]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
import venv
from pathlib import Path

from o3d_cpun.atomic import write_text

from benchmarks.common import machine

ROOT = Path(__file__).resolve().parents[1]

SMOKE = """
import sys, numpy as np, o3d_cpun
from o3d_cpun.core.evaluation import shapes
p, _ = shapes.ellipsoid(2000, seed=4)
r = o3d_cpun.complete_points(p[~shapes.cut_box(p, [0.15, -1, -1], [1, 1, 1])])
print(r.n_completed, "torch" in sys.modules)
"""


def folder_bytes(path: Path) -> int:
    """Bytes of the regular files under ``path`` (links not followed)."""
    total = 0
    for dirpath, _, files in os.walk(path):
        for f in files:
            p = os.path.join(dirpath, f)
            if not os.path.islink(p):
                total += os.path.getsize(p)
    return total


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.install_size",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--extras", default="", help="extras to install with it (not torch)")
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    if "torch" in args.extras.split(","):
        ap.error("not torch: from the index it is a multi-gigabyte CUDA build")
    print(f"machine: {machine()}", flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        t = time.perf_counter()
        subprocess.run([sys.executable, "-m", "build", "--wheel", "--no-isolation",
                        "--outdir", tmp, str(ROOT)], check=True, capture_output=True)
        (wheel,) = Path(tmp).glob("*.whl")
        env = Path(tmp) / "venv"
        venv.create(env, with_pip=True)
        py = env / "bin" / "python"
        site = Path(subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig."
                                    "get_paths()['purelib'])"], check=True,
                                   capture_output=True, text=True).stdout.strip())
        before = folder_bytes(site)
        spec = f"{wheel}[{args.extras}]" if args.extras else str(wheel)
        t_install = time.perf_counter()
        subprocess.run([str(py), "-m", "pip", "install", "-q", "--disable-pip-version-check",
                        spec], check=True)
        seconds = time.perf_counter() - t_install
        size = folder_bytes(site) - before
        listed = json.loads(subprocess.run(
            [str(py), "-m", "pip", "list", "--format", "json", "--disable-pip-version-check"],
            check=True, capture_output=True, text=True).stdout)
        smoke = subprocess.run([str(py), "-c", SMOKE], capture_output=True, text=True,
                               cwd=tmp)
        completed, torch_loaded = (smoke.stdout.split() + ["?", "?"])[:2]
        total = time.perf_counter() - t
    names = sorted(p["name"] for p in listed)
    print(f"installed {spec.rsplit('/', 1)[-1]}: {size / 1e6:.1f} MB in site-packages, "
          f"{len(names)} packages ({', '.join(names)}), pip {seconds:.0f} s "
          f"({total:.0f} s with the build)")
    print(f"default completion in the new venv: {completed} points added, torch loaded: "
          f"{torch_loaded}; torch installed: {any(n.lower() == 'torch' for n in names)}")
    out = {"machine": machine(), "extras": args.extras, "bytes": size, "packages": names,
           "pip_seconds": seconds, "completed": completed, "smoke_ok": smoke.returncode == 0}
    if args.json:
        write_text(args.json, json.dumps(out, indent=1))
    return out


if __name__ == "__main__":
    main()
