"""The real-scan task of the paper (section 3.2) on the YCB mustard bottle.

Samples 50,000 points from ../shared/data/scans/ycb_mustard_bottle.ply, removes a box-shaped
part (as the paper's red boxes), detects it, completes it with the CPUN and writes a figure
in the style of Fig. 5 (observed blue, completed orange, the removed truth grey), the
completed PLY and the report. Skips with a message when ../shared is absent.

    python samples/bottle_box.py [--box 0] [--epochs 2500] [--out out/bottle]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import o3d_cpun  # noqa: E402
from o3d_cpun.atomic import write_text  # noqa: E402
from o3d_cpun.core.metrics import completion_metrics, detection_metrics  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--box", type=int, default=0)
    ap.add_argument("--epochs", type=int, default=o3d_cpun.CompletionConfig().epochs)
    ap.add_argument("--network", default="cpun", choices=list(o3d_cpun.config.NETWORKS))
    ap.add_argument("--out", type=Path, default=Path("out/bottle"))
    args = ap.parse_args()
    from benchmarks.common import incomplete_scan
    try:
        case = incomplete_scan("bottle", box=args.box)
    except FileNotFoundError as e:
        print(f"skipped: {e}")
        return 0
    obs = case["observed"]
    print(f"{obs.shape[0]} observed points; the box removed {100 * case['fraction']:.1f} % "
          "of the surface")
    res = o3d_cpun.complete(obs, epochs=args.epochs, network=args.network)
    m = {**detection_metrics(res, obs, case["removed"]),
         **completion_metrics(res.completed_points, case["truth"], case["diag"])}
    print(f"{res.n_completed} points added in {len(res.missing_regions)} region(s); "
          f"removed area found {100 * m['found']:.1f} %, observed area flagged "
          f"{100 * m['false_flag']:.1f} %; mean distance to the truth "
          f"{100 * m['accuracy_rel']:.2f} % of the diagonal")
    args.out.mkdir(parents=True, exist_ok=True)
    o3d_cpun.write_completed(args.out / "bottle_completed.ply", res)
    o3d_cpun.save_preview(res, args.out / "bottle_fig5.png", truth=case["truth"],
                          title=f"mustard bottle, {args.network.upper()}: observed (blue-grey), "
                          "completed (by confidence), removed truth (grey)",
                          views=((15, -90), (15, 0)))
    write_text(args.out / "report.json", json.dumps(res.report.to_dict(), indent=1))
    print(f"wrote {args.out}/bottle_completed.ply, bottle_fig5.png, report.json")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
