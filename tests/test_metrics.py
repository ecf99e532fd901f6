"""Completion metrics against a known removed surface (core/evaluation/metrics.py)."""

import numpy as np
import pytest

from o3d_cpun.core.evaluation.metrics import completion_metrics


def _grid(n=30):
    t = np.linspace(0.0, 1.0, n)
    x, y = np.meshgrid(t, t)
    return np.c_[x.ravel(), y.ravel(), np.zeros(n * n)]


def test_a_perfect_completion_scores_zero_distance_and_f_one():
    truth = _grid()
    m = completion_metrics(truth.copy(), truth, diag=2.0)
    assert m["accuracy"] == m["completeness"] == 0.0
    assert m["fscore"] == 1.0 and m["coverage_2pct"] == 1.0 and m["n_predicted"] == 900


def test_a_shifted_completion_is_off_by_the_shift():
    truth = _grid()
    m = completion_metrics(truth + [0.0, 0.0, 0.05], truth, diag=2.0, tau=0.01)
    assert m["accuracy"] == pytest.approx(0.05) and m["completeness"] == pytest.approx(0.05)
    assert m["accuracy_rel"] == pytest.approx(0.025)
    assert m["fscore"] == 0.0                      # 0.05 is beyond 1 % of the diagonal
    assert m["coverage_2pct"] == 0.0               # and beyond 2 % (0.04)


def test_half_the_truth_covered_halves_the_recall():
    truth = _grid()
    half = truth[truth[:, 0] <= 0.5]
    m = completion_metrics(half, truth, diag=1.0, tau=0.01)
    rec = np.mean(np.abs(truth[:, 0] - 0.0) <= 0.5 + 1e-12)   # points within reach
    assert m["accuracy"] == 0.0 and m["fscore"] == pytest.approx(2 * rec / (1 + rec), rel=0.02)


def test_no_predicted_points_score_the_worst():
    m = completion_metrics(np.zeros((0, 3)), _grid(), diag=1.0)
    assert m["n_predicted"] == 0 and m["accuracy"] == float("inf") and m["fscore"] == 0.0
