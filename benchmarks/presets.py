"""The presets of o3d_cpun.presets on the real scans, timed against Open3D Poisson.

For each real-scan box of benchmarks/common.py (the 7 development boxes, or the 4
held-out ones with ``--held-out``) and each seed, the incomplete 50,000-point cloud is
completed with every preset (``o3d_cpun.complete(cloud, config=apply_preset(name,
seed=seed))``), and Open3D's Poisson reconstruction at depth 9 of the same cloud is timed
in the same process (normals estimated, oriented by a consistent tangent plane,
reconstruction, 1 % density trim: benchmarks/common.py's ``open3d_poisson``, the
``o3d-poisson-9`` of benchmarks/real_scans.py). Per case and preset: complete()'s wall
time, Poisson's, their ratio, the epochs the fit ran, the completed points' accuracy
(mean distance to the true removed surface), completeness and F-score at 1 % of the
diagonal (``core.metrics.completion_metrics``, as real_scans.py scores them), and the
Spearman rho between their confidence and their true error (benchmarks/confidence.py's
measure; -0.5 or below is its target).

Prints the machine line (CPU model, cores, load average), one line per case and preset,
then two markdown tables: every case, and per preset the median time ratio, the mean
accuracy, completeness, F and rho, and the mean over boxes of the accuracy relative to the
first preset's on the same box. Prints "skipped" without ../shared/data/scans.

    python -m benchmarks.presets [--presets default fast] [--held-out]
        [--boxes bottle:0 bunny:h1] [--seeds 0] [--points 50000] [--poisson-depth 9]
        [--set FIELD=VALUE ...] [--json out/presets.json] [--figure out/presets.png]
    python -m benchmarks.presets --figure docs/presets.png --replot dev.json held.json
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time

import o3d_cpun
from scipy.stats import spearmanr

from o3d_cpun.atomic import write_text
from o3d_cpun.core.evaluation.metrics import completion_metrics
from o3d_cpun.errors import ConfigError
from o3d_cpun.presets import PRESETS, apply_preset

from benchmarks import common
from benchmarks.common import cpu_model, incomplete_scan, machine, open3d_poisson, parse_set
from benchmarks.confidence import true_error


def parse_box(text: str) -> tuple[str, int | str]:
    """``"bottle:0"`` -> ("bottle", 0), ``"bunny:h1"`` -> ("bunny", "h1"): a box of
    :data:`benchmarks.common.BOXES` or, with an ``h``, of ``HELD_OUT_BOXES``; anything
    else raises ConfigError listing the boxes."""
    known = {f"{o}:{b}": (o, b) for held in (False, True) for o, b in common.box_names(held)}
    if text not in known:
        ranges = ", ".join(f"{o}:0-{len(common.BOXES[o]) - 1}, {o}:h0-h"
                           f"{len(common.HELD_OUT_BOXES[o]) - 1}" for o in common.BOXES)
        raise ConfigError(f"no box {text!r}; boxes are OBJECT:INDEX ({ranges})")
    return known[text]


def run_case(name: str, box: int | str, seed: int, presets: list[str], points: int,
             depth: int, overrides: dict) -> dict:
    """Poisson at ``depth`` and every preset on one incomplete cloud; the row."""
    case = incomplete_scan(name, box=box, n=points, seed=seed)
    obs, truth, diag = case["observed"], case["truth"], case["diag"]
    t = time.perf_counter()
    open3d_poisson(obs, depth)
    poisson_s = time.perf_counter() - t
    row = {"object": name, "box": box, "seed": seed, "removed_fraction": case["fraction"],
           "points_in": int(obs.shape[0]), "poisson_seconds": poisson_s, "presets": {}}
    for preset in presets:
        cfg = apply_preset(preset, **{"seed": seed, **overrides})
        t, c = time.perf_counter(), time.process_time()
        res = o3d_cpun.complete(obs, config=cfg)
        secs, cpu = time.perf_counter() - t, time.process_time() - c
        m = completion_metrics(res.completed_points, truth, diag, tau=0.01)
        fit = res.report["fit"] or {}
        row["presets"][preset] = {
            "seconds": secs, "cpu_seconds": cpu, "over_poisson": secs / max(poisson_s, 1e-12),
            "stages": dict(res.report["seconds"]), "epochs_run": fit.get("epochs_run"),
            "points_added": res.report["points_added"], "load": _load(),
            "confidence_rho": confidence_rho(res, case), **m}
        print(f"{name} box {box} seed {seed} ({100 * case['fraction']:.1f} %) {preset:8s} "
              f"{secs:6.1f} s = {row['presets'][preset]['over_poisson']:.2f} x Poisson "
              f"{depth} ({poisson_s:.1f} s)  acc {100 * m['accuracy_rel']:.2f} %  "
              f"comp {100 * m['completeness_rel']:.2f} %  F {m['fscore']:.3f}  "
              f"rho {_fmt(row['presets'][preset]['confidence_rho'])}", flush=True)
    return row


def confidence_rho(res, case: dict) -> float | None:
    """Spearman rho between the completed points' confidence and their distance to the
    removed truth; None with fewer than 3 points or a constant confidence."""
    new = res.completed_points
    if new.shape[0] < 3:
        return None
    rho = float(spearmanr(res.confidence[res.completed_mask], true_error(case, new)).statistic)
    return rho if rho == rho else None          # NaN: a constant confidence


def _load() -> float | None:
    return os.getloadavg()[0] if hasattr(os, "getloadavg") else None


def summary(rows: list[dict], presets: list[str]) -> dict:
    """Per preset: the median ratio to Poisson, the median seconds, the means of
    accuracy, completeness and F, and the mean per-box accuracy over the first preset's
    (``accuracy_vs_first``; 1.0 for the first itself)."""
    out = {}
    first = presets[0]
    for p in presets:
        ms = [r["presets"][p] for r in rows]
        rel = [m["accuracy_rel"] / r["presets"][first]["accuracy_rel"]
               for m, r in zip(ms, rows) if r["presets"][first]["accuracy_rel"] > 0]
        out[p] = {"median_over_poisson": statistics.median(m["over_poisson"] for m in ms),
                  "median_seconds": statistics.median(m["seconds"] for m in ms),
                  "mean_accuracy_rel": statistics.fmean(m["accuracy_rel"] for m in ms),
                  "mean_completeness_rel": statistics.fmean(m["completeness_rel"] for m in ms),
                  "mean_fscore": statistics.fmean(m["fscore"] for m in ms),
                  "accuracy_vs_first": statistics.fmean(rel) if rel else None,
                  "mean_confidence_rho": _mean([m.get("confidence_rho") for m in ms]),
                  "cases": len(ms)}
    return out


def _fmt(v: float | None) -> str:
    return "-" if v is None else f"{v:.2f}"


def _mean(values: list) -> float | None:
    kept = [v for v in values if v is not None]
    return statistics.fmean(kept) if kept else None


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.presets",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--presets", nargs="+", default=list(PRESETS), choices=list(PRESETS),
                    help="presets to run; the first is the accuracy reference")
    ap.add_argument("--held-out", action="store_true", help="the 4 held-out boxes")
    ap.add_argument("--boxes", nargs="+", default=None, metavar="OBJECT:BOX",
                    help="boxes to run (bottle:0, bunny:h1); default: every box of the set")
    ap.add_argument("--seeds", nargs="+", type=int, default=[0], help="cloud and completion seeds")
    ap.add_argument("--points", type=int, default=50000, help="points sampled per scan")
    ap.add_argument("--poisson-depth", type=int, default=9, help="Open3D Poisson octree depth")
    ap.add_argument("--set", nargs="*", default=[], metavar="FIELD=VALUE",
                    help="CompletionConfig overrides on top of every preset")
    ap.add_argument("--json", default=None, help="write the rows and the summary here")
    ap.add_argument("--figure", default=None, metavar="PNG",
                    help="draw mean F against the median time ratio to Poisson per preset")
    ap.add_argument("--replot", nargs="+", default=None, metavar="JSON",
                    help="with --figure: draw from these --json outputs instead of running")
    args = ap.parse_args(argv)
    if args.replot:
        if not args.figure:
            ap.error("--replot needs --figure")
        runs = [json.loads(open(f, encoding="utf-8").read()) for f in args.replot]
        draw_figure(runs, args.figure)
        return {"figure": args.figure}
    try:
        boxes = ([parse_box(b) for b in args.boxes] if args.boxes
                 else common.box_names(held_out=args.held_out))
        overrides = parse_set(args.set)
        for p in args.presets:
            apply_preset(p, **overrides)        # an invalid override fails before any work
    except ConfigError as exc:
        ap.error(str(exc))
    if not common.SCANS.exists():
        print(f"skipped: {common.SCANS} is absent (the shared scans beside the project)")
        return {"skipped": str(common.SCANS)}
    print(f"machine: {machine()}", flush=True)
    rows = [run_case(name, box, seed, args.presets, args.points, args.poisson_depth,
                     overrides) for seed in args.seeds for name, box in boxes]
    summ = summary(rows, args.presets)
    d = args.poisson_depth
    print(f"\nCPU: {cpu_model()}; {args.points} points sampled per scan; overrides "
          f"{overrides or 'none'}\n")
    print(f"| preset | object | box | seed | removed | complete() [s] | Poisson {d} [s] | "
          f"ratio | epochs run | accuracy [% diag] | completeness [% diag] | F (tau 1 %) | "
          "confidence rho |\n| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- "
          "| --- | --- |")
    for p in args.presets:
        for r in rows:
            m = r["presets"][p]
            print(f"| {p} | {r['object']} | {r['box']} | {r['seed']} | "
                  f"{100 * r['removed_fraction']:.1f} % | {m['seconds']:.1f} | "
                  f"{r['poisson_seconds']:.1f} | {m['over_poisson']:.2f} | {m['epochs_run']} | "
                  f"{100 * m['accuracy_rel']:.2f} | {100 * m['completeness_rel']:.2f} | "
                  f"{m['fscore']:.3f} | {_fmt(m['confidence_rho'])} |")
    print(f"\n| preset | cases | median complete() / Poisson {d} | median complete() [s] | "
          f"mean accuracy [% diag] | accuracy / {args.presets[0]}'s (mean per box) | "
          "mean completeness [% diag] | mean F | mean confidence rho |\n"
          "| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for p, s in summ.items():
        print(f"| {p} | {s['cases']} | {s['median_over_poisson']:.2f} | "
              f"{s['median_seconds']:.1f} | {100 * s['mean_accuracy_rel']:.2f} | "
              f"{_fmt(s['accuracy_vs_first'])} | {100 * s['mean_completeness_rel']:.2f} | "
              f"{s['mean_fscore']:.3f} | {_fmt(s['mean_confidence_rho'])} |")
    out = {"machine": machine(), "cpu": cpu_model(), "points": args.points,
           "poisson_depth": d, "presets": {p: dict(PRESETS[p]) for p in args.presets},
           "overrides": overrides, "rows": rows, "summary": summ}
    if args.json:
        write_text(args.json, json.dumps(out, indent=1))
    if args.figure:
        draw_figure([out], args.figure)
    return out


def _label(run: dict) -> str:
    boxes = {str(r["box"]).startswith("h") for r in run["rows"]}
    seeds = sorted({r["seed"] for r in run["rows"]})
    kind = "held-out" if boxes == {True} else "development" if boxes == {False} else "boxes"
    return f"{kind} boxes, seed{'s' if len(seeds) > 1 else ''} " + ", ".join(map(str, seeds))


def draw_figure(runs: list[dict], path: str) -> None:
    """Mean F (y) against the median complete() / Poisson time ratio (x, log scale) of
    every preset of every run (a marker per run, the presets named), written to ``path``
    (PNG) atomically."""
    from o3d_cpun.atomic import atomic_path
    from o3d_cpun.optional import require
    mpl = require("matplotlib", "viz", "matplotlib")
    mpl.use("Agg")
    plt = require("matplotlib.pyplot", "viz", "matplotlib")
    ticker = require("matplotlib.ticker", "viz", "matplotlib")
    fig, ax = plt.subplots(figsize=(6.4, 4.2), dpi=100)
    for run, marker in zip(runs, "os^Dv<>"):
        summ = run["summary"]
        xs = [summ[p]["median_over_poisson"] for p in summ]
        ys = [summ[p]["mean_fscore"] for p in summ]
        order = sorted(range(len(xs)), key=xs.__getitem__)
        ax.plot([xs[i] for i in order], [ys[i] for i in order], marker, linestyle="-",
                linewidth=0.8, label=_label(run), markersize=7)
        for p, x, y in zip(summ, xs, ys):
            ax.annotate(p, (x, y), textcoords="offset points", xytext=(6, 4), fontsize=9)
    ax.axvline(1.0, color="0.6", linewidth=0.8, linestyle="--")
    ax.set_xscale("log")
    ticks = [0.1, 0.2, 0.3, 0.5, 1, 2, 3, 5, 10]
    lo, hi = ax.get_xlim()
    ax.set_xticks([t for t in ticks if lo <= t <= hi])
    ax.xaxis.set_major_formatter(ticker.FuncFormatter(lambda v, _: f"{v:g}x"))
    ax.xaxis.set_minor_locator(ticker.NullLocator())
    ax.set_xlabel(f"median complete() time / Open3D Poisson depth "
                  f"{runs[0]['poisson_depth']} time")
    ax.set_ylabel("mean F-score (tau 1 % of the diagonal)")
    ax.set_title(f"Presets on the real-scan boxes ({runs[0]['points']} points, "
                 f"{runs[0]['cpu']})", fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, loc="center")
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)


if __name__ == "__main__":
    main()
