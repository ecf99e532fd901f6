"""The PyMeshLab filter on a real scan: the Stanford bunny, whose underside has real scanner
holes, completed in a MeshSet and closed by screened Poisson; every layer is saved.

    python samples/bunny_meshlab.py                     # the default 50 steps
    python samples/bunny_meshlab.py --epochs 30 --out out/bunny_meshlab
    python samples/bunny_meshlab.py --below 0.0         # only the holes on the underside

Reads ../shared/data/scans/stanford_bunny.ply (relative to the project root; it is not
copied into the repository; ``--scans DIR`` names another folder, ``--scan FILE`` another
mesh) and skips with a message when it is absent. Writes
``<out>/stanford_bunny_cpun_completed.ply`` (the completed layer: the confidence as vertex
quality and as the property ``confidence``, beside ``completed``),
``<out>/stanford_bunny_cpun_surface.ply`` and ``<out>/report.json``.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

import numpy as np

import meshlab_filter
import o3d_cpun
from o3d_cpun.atomic import atomic_path, write_text

#: The shared scans folder beside the project root (not copied into the repository).
SCANS = Path(__file__).resolve().parents[2] / "shared" / "data" / "scans"


def save_layer(ms, mesh_id: int, path: Path) -> Path:
    """Save one layer as binary PLY with normals and every custom vertex attribute (pymeshlab
    writes those only when asked, one ``__ca_vs__<name>=True`` flag each)."""
    ms.set_current_mesh(mesh_id)
    flags = {k: True for k in ms.filter_parameter_values("ply") if k.startswith("__ca_vs__")}
    with atomic_path(path) as tmp:                  # a cut-off run leaves no half-written PLY
        ms.save_current_mesh(tmp, binary=True, save_vertex_normal=True, **flags)
    return path


def main() -> int:
    cfg = o3d_cpun.CompletionConfig()
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scans", type=Path, default=SCANS, metavar="DIR",
                    help="folder holding stanford_bunny.ply (default: %(default)s)")
    ap.add_argument("--scan", type=Path, default=None, metavar="FILE",
                    help="the mesh to complete (default: DIR/stanford_bunny.ply)")
    ap.add_argument("--out", type=Path, default=Path("out") / "bunny_meshlab")
    ap.add_argument("--epochs", type=int, default=cfg.epochs)
    ap.add_argument("--seed", type=int, default=cfg.seed)
    ap.add_argument("--poisson-depth", type=int, default=8)
    ap.add_argument("--poisson-threads", type=int, default=1,
                    help="threads of the Poisson surface (no more than the free cores)")
    ap.add_argument("--no-surface", action="store_true", help="skip the Poisson surface")
    ap.add_argument("--below", type=float, default=None,
                    help="complete only the holes meeting vertices with y below this")
    args = ap.parse_args()
    if args.scan is None:
        args.scan = args.scans / "stanford_bunny.ply"
    if not args.scan.exists():
        print(f"skipped: {args.scan} is absent (this sample reads the shared scans folder "
              "../shared/data/scans beside the project; nothing to do)")
        return 0

    ml = meshlab_filter.import_pymeshlab()
    ms = ml.MeshSet()
    ms.load_new_mesh(str(args.scan))
    src = ms.current_mesh()
    print(f"{src.label()}: {src.vertex_number()} vertices, {src.face_number()} faces")

    if args.below is not None:       # MeshLab's own selection, handed over by selected=True
        ms.compute_selection_by_condition_per_vertex(condselect=f"y < {args.below!r}")
        print(f"{ms.current_mesh().selected_vertex_number()} vertices selected (y < {args.below})")
    out = meshlab_filter.generate_cpun_shape_completion(
        ms, epochs=args.epochs, seed=args.seed, selected=args.below is not None,
        reconstruct_surface=not args.no_surface, poisson_depth=args.poisson_depth,
        poisson_threads=args.poisson_threads)
    print(f"{out['points_added']} points added in {out['missing_regions']} missing region(s) "
          f"in {out['seconds']:.1f} s (completion {out['completion_seconds']:.1f} s); "
          f"final loss {out['final_loss']}, train MSE {out['train_mse']}")
    for r in out["regions"]:
        print(f"  region {r['label']}: {r['cells']} cells, "
              f"{100 * r['solid_angle_fraction']:.1f} % of directions, towards "
              f"{[round(v, 2) for v in r['direction']]}")

    layer = ms.mesh(out["completed_mesh_id"])
    q = layer.vertex_scalar_array()[out["points_in"]:]    # the confidence is vertex quality
    if q.size:
        print(f"confidence of the completed points: median {float(np.median(q)):.3f}, "
              f"{int((q < 0.5).sum())} below 0.5 (select them: "
              "ms.compute_selection_by_condition_per_vertex(condselect='q < 0.5'))")

    args.out.mkdir(parents=True, exist_ok=True)
    stem = re.sub(r"\W+", "_", Path(src.label()).stem)
    written = [save_layer(ms, out["completed_mesh_id"],
                          args.out / f"{stem}_cpun_completed.ply")]
    if out["surface_mesh_id"] is not None:
        s = ms.mesh(out["surface_mesh_id"])
        print(f"surface ({out['normals_from']} normals, {out['poisson_threads']} thread(s), "
              f"{out['surface_seconds']:.1f} s): {s.vertex_number()} vertices, "
              f"{s.face_number()} faces")
        written.append(save_layer(ms, out["surface_mesh_id"],
                                  args.out / f"{stem}_cpun_surface.ply"))
    ms.set_current_mesh(out["completed_mesh_id"])
    report = args.out / "report.json"
    write_text(report, json.dumps(out, indent=2, default=str))
    written.append(report)
    print("layers:", ", ".join(f"{ms.mesh(i).label()!r}" for i in range(ms.mesh_number())))
    print("wrote", ", ".join(str(p) for p in written))
    return 0


if __name__ == "__main__":
    sys.exit(main())
