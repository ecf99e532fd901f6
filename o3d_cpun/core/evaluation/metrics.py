"""Completion metrics against a known removed surface."""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from ..result import CompletionResult

__all__ = ["completion_metrics", "detection_metrics"]


def completion_metrics(predicted: np.ndarray, truth: np.ndarray, diag: float,
                       tau: float = 0.01) -> dict:
    """Accuracy, completeness and F-score of ``predicted`` against ``truth`` points.

    accuracy: mean distance predicted -> truth; completeness: mean distance truth ->
    predicted; both also relative to ``diag``; ``coverage_2pct``: share of truth with a
    predicted point within 2 % of ``diag``; F-score at ``tau * diag``.
    """
    predicted = np.asarray(predicted, dtype=np.float64)
    truth = np.asarray(truth, dtype=np.float64)
    if predicted.shape[0] == 0:
        return {"n_predicted": 0, "accuracy": float("inf"), "completeness": float("inf"),
                "accuracy_rel": float("inf"), "completeness_rel": float("inf"),
                "coverage_2pct": 0.0, "fscore": 0.0}
    d_pt = cKDTree(truth).query(predicted)[0]
    d_tp = cKDTree(predicted).query(truth)[0]
    t = tau * diag
    prec, rec = float(np.mean(d_pt < t)), float(np.mean(d_tp < t))
    f = 2 * prec * rec / (prec + rec) if prec + rec > 0 else 0.0
    return {"n_predicted": int(predicted.shape[0]), "accuracy": float(d_pt.mean()),
            "completeness": float(d_tp.mean()), "accuracy_rel": float(d_pt.mean() / diag),
            "completeness_rel": float(d_tp.mean() / diag),
            "coverage_2pct": float(np.mean(d_tp < 0.02 * diag)), "fscore": f}


def detection_metrics(result: CompletionResult, observed: np.ndarray,
                      removed: np.ndarray) -> dict:
    """Share of the removed points whose direction lies in a detected cell (``found``) and
    share of the observed points that lie in one (``false_flag``), both by area since the
    points are uniform by area."""
    det = result.detection

    def in_missing(p: np.ndarray) -> np.ndarray:
        if p.shape[0] == 0 or det is None:
            return np.zeros(p.shape[0], dtype=bool)
        s = result.frame.angles(p)
        i, j = det.grid.cell_of(s.theta, s.phi)
        return det.missing[i, j]

    return {"found": float(in_missing(removed).mean()) if len(removed) else 1.0,
            "false_flag": float(in_missing(observed).mean())}
