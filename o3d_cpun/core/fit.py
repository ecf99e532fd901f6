"""The fit stage: the radial model r(theta, phi) of the observed samples (paper 2.4).

One network (:class:`.regressor.RadialRegressor`, its restarts each in a fixed frame) or,
with ``network="auto"``, the candidate that best predicts a pseudo-hole
(:mod:`.select`). The thin-plate spline is supported by the observed points around the
detected holes.
"""

from __future__ import annotations

import math
from typing import Any, Callable

from ..config import CompletionConfig
from .geometry.grid import Detection
from .geometry.pose import missing_cell_samples
from .models.regressor import RadialRegressor
from .models.select import select_network

__all__ = ["fit_model", "fit_report"]


def fit_model(sph, det: Detection, cfg: CompletionConfig,
              progress: Callable[[int, int, float], None] | None = None
              ) -> tuple[RadialRegressor, dict[str, Any] | None]:
    """Fit the radial model of ``cfg.network`` to the observed samples ``sph`` (their
    missing regions ``det``); returns the fitted model and, with ``network="auto"``, what
    the choice was made on (else None)."""
    if cfg.network == "auto":
        return select_network(sph.theta, sph.phi, sph.r, det, cfg, progress)
    support = missing_cell_samples(det) if cfg.network == "spline" else None
    model = RadialRegressor(cfg).fit(sph.theta, sph.phi, sph.r, progress=progress,
                                     support=support)
    return model, None


def fit_report(model: RadialRegressor, cfg: CompletionConfig, selection: dict | None,
               new=None, estimate: dict | None = None) -> dict[str, Any]:
    """``report["fit"]``: what was fitted, how it trained, and (given the generated points
    ``new`` and the confidence's ``estimate`` summary) how the predictions fared."""
    out: dict[str, Any] = {
        "network": model.config.network, "engine": cfg.engine,
        "solver": ("varpro" if model.separable else "adam")
        if model.config.network not in ("sh", "spline") else None,
        "layers": list(cfg.hidden_layers),
        "epochs_run": model.epochs_run_, "fit_points": model.n_fit_,
        "train_mse": model.train_mse_,
        "final_loss": float(model.loss_curve_[-1]),
        "loss_units": "CMSE (eq. 6) or MSE (eq. 7) of r / median(r), the network's units",
        "restart_scores": [float(v) if math.isfinite(v) else None
                           for v in model.restart_scores_],
        "best_restart": model.best_restart_, "retries": model.retries_,
        "validation": model.validation_kind_,
        "capped_predictions": new.capped if new is not None else 0,
        "implausible_predictions": new.implausible if new is not None else 0,
        "beyond_plausible_radius": new.beyond_plausible if new is not None else 0,
        "training_seconds": model.training_seconds_,
    }
    if model.config.network == "sh":
        out["sh_degree"] = model.sh_.degree
    if model.config.network == "spline":
        out["spline_support"] = model.spline_.n_support
        out["spline_band_deg"] = model.spline_.band_deg
    if selection is not None:
        out["selection"] = selection
    if new is not None and new.rim_report is not None:
        out["rim_correction"] = new.rim_report
    if estimate is not None:
        out["error_estimate"] = estimate
    return out
