"""The fit stage (core/fit.py): the model of cfg.network and what the report says of it."""

import numpy as np
import pytest

from o3d_cpun import CompletionConfig
from o3d_cpun.core.detect import detect_holes
from o3d_cpun.core.fit import fit_model, fit_report
from o3d_cpun.core.frame import unit_frame
from o3d_cpun.core.geometry.spherical import to_spherical

from .conftest import QUICK, capped


@pytest.fixture(scope="module")
def stages():
    obs, _, _ = capped("sphere", 3000, seed=2)
    _, _, q = unit_frame(obs)
    sph = to_spherical(q, centre=np.zeros(3))
    cfg = CompletionConfig(**{**QUICK, "epochs": 10, "restarts": 1})
    det = detect_holes(sph, cfg)
    assert det.regions
    return sph, det, cfg


def test_the_network_of_the_config_is_fitted_on_every_observed_sample(stages):
    sph, det, cfg = stages
    model, selection = fit_model(sph, det, cfg)
    assert selection is None and model.config.network == "cpun"
    assert model.n_fit_ == cfg.max_fit_points and model.r_max_ == sph.r.max()
    rep = fit_report(model, cfg, None)
    assert rep["network"] == "cpun" and rep["layers"] == [10, 120]
    assert rep["epochs_run"] == model.epochs_run_ and rep["fit_points"] == model.n_fit_
    assert rep["final_loss"] == model.loss_curve_[-1] and rep["capped_predictions"] == 0
    assert len(rep["restart_scores"]) == 1 and "selection" not in rep


def test_the_spline_is_supported_around_the_detected_holes(stages):
    sph, det, cfg = stages
    model, _ = fit_model(sph, det, cfg.replace(network="spline"))
    assert model.spline_.band_deg == cfg.spline_band
    assert model.n_fit_ < len(sph) // 2                   # the band, not every point
    rep = fit_report(model, cfg, None)
    assert rep["spline_support"] == model.n_fit_ and rep["spline_band_deg"] == cfg.spline_band


def test_harmonics_report_their_degree(stages):
    sph, det, cfg = stages
    model, _ = fit_model(sph, det, cfg.replace(network="sh"))
    assert fit_report(model, cfg, None)["sh_degree"] == model.sh_.degree >= 1
