"""One depth camera's view of the YCB mustard bottle, completed on the side it could not see.

Renders one depth view of ../shared/data/scans/ycb_mustard_bottle.ply with Open3D's
raycasting (a pinhole camera as benchmarks/single_view.py places it), completes the
visible points with ``o3d_cpun.complete(visible, viewpoint=extrinsic)`` (the camera's
4 x 4 world -> camera extrinsic) and writes into the output folder:

- ``single_view_bottle.png``: the visible points (blue-grey), the completed ones (coloured
  by confidence) and the hidden true surface (grey), facing the completed side and in
  profile;
- ``single_view_bottle_completed.ply``: the completed cloud (the visible points, then the
  completed ones, with the fields ``completed`` and ``confidence``);
- ``single_view_bottle_report.json``: the completion's report (``view`` holds the camera,
  the centre estimate and the low-confidence flag).

Skips with a message when ../shared is absent. Files are written atomically; the input
mesh is only read.

    python samples/single_view.py [OUT] [--view 0] [--preset fast]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

import o3d_cpun  # noqa: E402
from o3d_cpun.atomic import write_text  # noqa: E402
from o3d_cpun.core.metrics import completion_metrics  # noqa: E402
from o3d_cpun.presets import preset_names  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", nargs="?", type=Path, default=Path("out"),
                    help="output folder (default ./out)")
    ap.add_argument("--view", type=int, default=0, choices=(0, 1, 2),
                    help="camera direction: azimuth 0, 120 or 240 degrees")
    ap.add_argument("--preset", default="default", choices=preset_names())
    ap.add_argument("--points", type=int, default=25000, help="visible points kept")
    args = ap.parse_args(argv)
    from benchmarks.common import FILES, SCANS
    from benchmarks.single_view import AZIMUTHS, camera, object_mesh, render
    source = SCANS / FILES["bottle"]
    if not source.exists():
        print(f"skipped: {source} is absent (this sample needs ../shared/data/scans)")
        return 0
    out = args.out.resolve()
    if out == source.parent.resolve():
        ap.error(f"{args.out} is the scans folder: write the outputs elsewhere")
    mesh = object_mesh("bottle")
    cam = camera(mesh, AZIMUTHS[args.view])
    case = render(mesh, cam, args.points, 200000)
    vis, hidden = case["visible"], case["hidden"]
    print(f"camera at {np.round(cam['eye'], 3).tolist()}: {vis.shape[0]} visible points; "
          f"{100 * hidden.shape[0] / case['truth_all'].shape[0]:.0f} % of the surface hidden")
    res = o3d_cpun.complete(vis, preset=args.preset, viewpoint=cam["extrinsic"])
    view = res.report["view"]
    m = completion_metrics(res.completed_points, hidden, case["diag"])
    print(f"{res.n_completed} points added; centre estimated "
          f"{1000 * view['centre_shift']:.1f} mm behind the visible side's mean "
          f"({view['centre_method']}); {100 * view['unseen_share']:.0f} % of the directions "
          f"unseen; against the hidden truth: accuracy {100 * m['accuracy_rel']:.2f} %, "
          f"completeness {100 * m['completeness_rel']:.2f} % of the diagonal, F "
          f"{m['fscore']:.3f}; low confidence: {view['low_confidence']}")
    out.mkdir(parents=True, exist_ok=True)
    o3d_cpun.write_completed(out / "single_view_bottle_completed.ply", res)
    # azimuth 0 of the preview faces the completed points, 90 shows the depth in profile
    o3d_cpun.save_preview(res, out / "single_view_bottle.png", truth=hidden,
                          title="mustard bottle, one depth view: visible (blue-grey), "
                                "completed (by confidence), hidden truth (grey)",
                          views=((15, 0), (15, 90)))
    write_text(out / "single_view_bottle_report.json",
               json.dumps(res.report.to_dict(), indent=1))
    print(f"wrote {out}/single_view_bottle.png, single_view_bottle_completed.ply, "
          "single_view_bottle_report.json")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
