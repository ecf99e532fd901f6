"""``RadialRegressor``: the radial model r(theta, phi) with scikit-learn estimator manners."""

from __future__ import annotations

import math
import warnings
from typing import Any, Callable, NamedTuple

import numpy as np

from ...config import CompletionConfig
from ...optional import import_torch
from ...errors import (ConfigError, InputError, NotFittedError, TooFewPointsError,
                       TrainingDivergedError)
from . import harmonics, product_units, spline
from .inputs import (BENDING_STEP_DEG, INPUT_DIMS, bending_stencil, frame_inputs,
                     restart_frames, rim_holdout)
from .schedule import TrainResult, training_threads
from .varpro import train_varpro

__all__ = ["RadialRegressor", "Prediction"]

#: Predictions are capped at this multiple of the largest radius seen in fitting. Product
#: units far outside the data can overflow; a capped value is counted in
#: capped (``Prediction.capped``) and the pipeline gives such points zero confidence.
R_CAP_FACTOR = 4.0
#: Restarts whose held-out loss is within this factor of the best predict together.
COMBINE_FACTOR = 10.0
#: ``network="sh"`` fits on at most this many points (least squares is cheap; the degree
#: limit of 3 points per coefficient then allows the full ``sh_max_degree``).
SH_FIT_POINTS = 20000
#: Seed offset between divergence retries (a prime, so retries never reuse a seed).
RETRY_SEED_STEP = 7919
#: Retries with a new seed and half the learning rate when training diverges.
MAX_RETRIES = 3
#: Points per chunk when predicting (bounds the memory of a prediction).
PREDICTION_CHUNK = 65536
def _check_angles(theta: Any, phi: Any, r: Any | None = None) -> tuple[np.ndarray, ...]:
    arrs = [np.asarray(theta), np.asarray(phi)] + ([np.asarray(r)] if r is not None else [])
    names = ["theta", "phi", "r"]
    for a, nm in zip(arrs, names):
        if a.ndim != 1:
            raise InputError(f"{nm} must be a 1-D array, got shape {a.shape}")
        if not np.issubdtype(a.dtype, np.number) or np.iscomplexobj(a):
            raise InputError(f"{nm} must be real numbers, got dtype {a.dtype}")
    lens = {nm: a.shape[0] for a, nm in zip(arrs, names)}
    if len(set(lens.values())) > 1:
        raise InputError(f"arrays of different lengths: {lens}")
    out = tuple(a.astype(np.float64) for a in arrs)
    for a, nm in zip(out, names):
        bad = int((~np.isfinite(a)).sum())
        if bad:
            raise InputError(f"{nm} has {bad} NaN or infinite value(s) of {a.shape[0]}")
    return out


class Prediction(NamedTuple):
    """What :meth:`RadialRegressor.predict_details` returns, each (k,)."""

    r: np.ndarray            #: float64, the combined radius (finite, >= 0)
    spread: np.ndarray       #: float64, the restarts' spread (inf where capped)
    capped: np.ndarray       #: bool, the prediction was capped at R_CAP_FACTOR * r_max_
    implausible: np.ndarray  #: bool, a restart above plausible_radius was left out


class RadialRegressor:
    """The surface of a star-shaped cloud as a function r(theta, phi).

    Parameters
    ----------
    config : CompletionConfig, optional
        ``network`` ("cpun", "nn", "nn-l", "sh", "spline"), ``layers``, ``engine``,
        ``epochs``, ``lr``, ``seed``, ``restarts`` and the other training fields. Keyword
        overrides are applied with :meth:`CompletionConfig.replace`.

    Notes
    -----
    Scaling, inverted exactly: the network sees ``(theta / pi, phi / pi)`` and predicts
    ``r / s`` with ``s`` the median of the fitted radii; :meth:`predict` multiplies back.
    The architecture and the losses are the paper's. Losses in ``loss_curve_`` are in
    those scaled units; :attr:`train_mse_` is in the units of ``r``.

    Fitted attributes
    -----------------
    loss_curve_ : (epochs_run,) float64, training loss of the selected restart per epoch.
    val_curve_ : (k,) float64, its held-out loss (fast engine).
    restart_scores_ : (R,) float64, held-out loss of each restart (inf: diverged).
    best_restart_ : int
    training_seconds_ : float
    threads_ : int, threads the training ran on (:func:`.schedule.training_threads`).
    epochs_run_ : int
    retries_ : int, divergence retries needed.
    r_scale_ : float
    r_max_ : float, the largest fitted radius.
    n_fit_ : int, points used for fitting (after subsampling).
    train_mse_ : float, MSE of r on the fitting points, in the units of r.
    frames_ : (R, 3, 3) float64 or None, the frame of each restart (see
        :func:`.inputs.restart_frames`, or the frames given to :meth:`fit`); None: one frame.
    inputs_ : str, ``config.inputs`` at fitting (angles, periodic or unit directions).
    sh_ : harmonics.SHFit (``network="sh"`` only): the chosen degree, its coefficients and
        the held-out MSE of every degree tried (also in ``val_curve_``, index = degree).
        With "sh" there are no epochs: ``epochs_run_`` is 0 and ``loss_curve_`` holds the
        one training MSE (scaled units).
    spline_ : spline.SplineFit (``network="spline"`` only): the interpolant, its number of
        support points and the band that chose them (None: every point). No epochs and no
        restarts; ``train_mse_`` is over the points of the band (thinned away or not):
        outside it the spline means nothing.
    """

    def __init__(self, config: CompletionConfig | None = None, **overrides: Any) -> None:
        cfg = config if config is not None else CompletionConfig()
        self.config = cfg.replace(**overrides) if overrides else cfg
        if self.config.network == "auto":
            raise ConfigError("RadialRegressor fits one model: network='auto' chooses among "
                              "them inside a completion (o3d_cpun.complete); name one of "
                              "'cpun', 'nn', 'nn-l', 'sh', 'spline'")

    @property
    def separable(self) -> bool:
        """The fit runs the separable solver (:mod:`.varpro`, NumPy only): the CPUN on the
        fast engine with ``solver="varpro"``; the other fits train with torch."""
        c = self.config
        return c.network == "cpun" and c.engine == "fast" and c.solver == "varpro"

    @property
    def validation_mode(self) -> str:
        """The hold-out: "rim" (the points nearest the edge of the observed directions) for
        ``network="sh"``, whose degree is chosen on it, and "random" for the networks, which
        the rim band stops before they fit."""
        return "rim" if self.config.network == "sh" else "random"

    # ------------------------------------------------------- estimator manners
    def get_params(self, deep: bool = True) -> dict[str, Any]:
        """The settings (scikit-learn convention): every :class:`CompletionConfig` field,
        so that ``RadialRegressor(**m.get_params())`` is an unfitted copy of ``m``."""
        return self.config.to_dict()

    def set_params(self, **params: Any) -> "RadialRegressor":
        """Change settings (validated; unknown names raise ConfigError); returns ``self``.
        A fitted model keeps its fit until :meth:`fit` is called again."""
        self.config = self.config.replace(**params)
        return self

    # ------------------------------------------------------------------ fitting
    def fit(self, theta: Any, phi: Any, r: Any,
            progress: Callable[[int, int, float], None] | None = None,
            frames: np.ndarray | str | None = None,
            support: np.ndarray | None = None) -> "RadialRegressor":
        """Fit r(theta, phi) on observed samples; returns ``self``.

        Parameters
        ----------
        theta, phi, r : (n,) float
            Polar angle, azimuth (radians) and radius > 0.
        progress : callable(epoch, epochs, best_loss), optional
        frames : (restarts, 3, 3) rotations or "same", optional
            The frame each restart sees (fast engine, several restarts, not ``"sh"``),
            instead of the fixed rotations of :func:`.inputs.restart_frames`; the first
            should be the identity. ``"same"``: every restart sees the directions as given
            (the Table-1 protocol fixes the spherical coordinates).
        support : (k, 3) unit directions, optional
            ``network="spline"`` only: the directions to be filled (the pipeline passes
            a 3 x 3 grid over each missing cell, edges included); the points within
            ``spline_band`` of them support the spline. None: every point does
            (thinned to ``spline_points``).
        """
        cfg = self.config
        theta, phi, r = _check_angles(theta, phi, r)
        n = r.shape[0]
        if n < cfg.min_points:
            raise TooFewPointsError(
                f"{n} point(s) to fit, fewer than min_points={cfg.min_points}")
        if np.any(r <= 0):
            raise InputError(f"{int((r <= 0).sum())} radius value(s) are <= 0")
        if cfg.network == "spline":
            return self._fit_spline(theta, phi, r, support)
        rng = np.random.default_rng(cfg.seed)
        fit_idx = np.arange(n)
        is_sh = cfg.network == "sh"
        cap = max(cfg.max_fit_points, SH_FIT_POINTS) if is_sh else cfg.max_fit_points
        if (cfg.engine == "fast" or is_sh) and n > cap:
            fit_idx = np.sort(rng.choice(n, size=cap, replace=False))
        th, ph, rr = theta[fit_idx], phi[fit_idx], r[fit_idx]
        self.r_scale_ = float(np.median(rr))
        self.r_max_ = float(r.max())
        self.n_fit_ = int(fit_idx.shape[0])
        R = 1 if cfg.engine == "reference" else cfg.restarts
        several = R > 1 and not is_sh
        if isinstance(frames, str):
            if frames != "same":
                raise InputError(f"frames must be an array of rotations or 'same', not "
                                 f"{frames!r}")
            self.frames_ = None
        elif frames is not None:
            frames = np.array(frames, dtype=np.float64)       # a copy: the model keeps it
            if frames.shape != (R, 3, 3):
                raise InputError(f"frames has shape {frames.shape}, expected ({R}, 3, 3)")
            if not (np.isfinite(frames).all() and np.allclose(frames[0], np.eye(3))
                    and np.allclose(frames @ frames.transpose(0, 2, 1), np.eye(3), atol=1e-9)
                    and (np.linalg.det(frames) > 0).all()):
                raise InputError("frames must be rotations, the first the identity")
            self.frames_ = frames if several else None
        else:
            self.frames_ = restart_frames(R) if several else None
        self.inputs_ = cfg.inputs
        x = frame_inputs(th, ph, self.frames_, self.inputs_)
        y = rr / self.r_scale_

        dtype = np.float64 if (cfg.engine == "reference" or cfg.precision == "float64") \
            else np.float32
        val_mask = np.zeros(th.shape[0], dtype=bool)
        self.validation_kind_ = "none"
        if (cfg.engine == "fast" or is_sh) and cfg.validation_fraction > 0:
            k = int(round(cfg.validation_fraction * th.shape[0]))
            if k >= 1 and th.shape[0] - k >= 8:
                if self.validation_mode == "rim":
                    val_mask = rim_holdout(th, ph, cfg.validation_fraction)
                    self.validation_kind_ = "rim"
                if not val_mask.any():
                    val_mask[rng.choice(th.shape[0], size=k, replace=False)] = True
                    self.validation_kind_ = "random"
        if is_sh:
            return self._fit_sh(th, ph, rr, y, val_mask)
        xt = np.compress(~val_mask, x, axis=-2).astype(dtype)
        yt = y[~val_mask].astype(dtype)
        xv = np.compress(val_mask, x, axis=-2).astype(dtype)
        yv = y[val_mask].astype(dtype)

        self.bending_points_ = 0
        bend = None
        if cfg.bending > 0 and cfg.network in ("cpun", "nn", "nn-l"):
            st = bending_stencil(theta, phi, cfg)
            if st is not None:
                xb = frame_inputs(st[0], st[1], self.frames_, self.inputs_)
                self.bending_points_ = st[0].shape[0] // 5
                bend = (xb.astype(dtype),
                        cfg.bending / math.radians(BENDING_STEP_DEG) ** 4)
        self.threads_ = training_threads(cfg.threads)
        # the CPUN's loss and gradient run in NumPy, its restarts in groups on the threads,
        # each group's matrix products on one thread
        if self.separable:
            with product_units.one_blas_thread():
                res, retries = self._train_with_retries(xt, yt, xv, yv, dtype, progress, bend)
        else:
            torch = import_torch()
            threads_before = torch.get_num_threads()
            # the CPUN's few torch steps per epoch are tiny: torch's own threads would only
            # spin beside the restart groups' (train.RestartGroups)
            torch.set_num_threads(1 if cfg.network == "cpun" else self.threads_)
            try:
                with product_units.one_blas_thread():
                    res, retries = self._train_with_retries(
                        *(torch.as_tensor(a) for a in (xt, yt, xv, yv)), dtype, progress,
                        None if bend is None else (torch.as_tensor(bend[0]), bend[1]))
            finally:
                torch.set_num_threads(threads_before)
        self.dtype_ = dtype
        self.params_ = res.params
        self.restart_scores_ = res.best_val
        self.best_restart_ = int(np.argmin(res.best_val))
        self.retries_ = retries
        self.loss_curve_ = res.train_curve[:, self.best_restart_].copy()
        self.val_curve_ = (res.val_curve[:, self.best_restart_].copy() if res.val_curve.size
                           else np.empty(0))
        self.training_seconds_ = res.seconds
        self.epochs_run_ = res.epochs_run
        pred = self.predict(th, ph)
        self.train_mse_ = float(np.mean((pred - rr) ** 2))
        return self

    def _fit_sh(self, th, ph, rr, y, val_mask) -> "RadialRegressor":
        """network="sh": least squares on the harmonics, degree chosen on ``val_mask``."""
        import time
        t = time.perf_counter()
        self.sh_ = harmonics.fit_degree(th, ph, y, val_mask, self.config.sh_max_degree)
        self.dtype_ = np.float64
        self.params_ = {}
        s = self.sh_.scores[self.sh_.degree]
        self.restart_scores_ = np.array([s if np.isfinite(s) else self.sh_.train_mse])
        self.best_restart_ = 0
        self.retries_ = 0
        self.loss_curve_ = np.array([self.sh_.train_mse])
        self.val_curve_ = self.sh_.scores.copy()
        self.epochs_run_ = 0
        self.training_seconds_ = time.perf_counter() - t
        self.train_mse_ = float(np.mean((self.predict(th, ph) - rr) ** 2))
        return self

    def _fit_spline(self, theta, phi, r, support) -> "RadialRegressor":
        """network="spline": a thin-plate spline on the directions (:mod:`.spline`)."""
        import time
        cfg = self.config
        t = time.perf_counter()
        if support is not None:
            support = np.asarray(support, dtype=np.float64).reshape(-1, 3)
            if not np.isfinite(support).all():
                raise InputError("support directions must be finite")
        self.r_scale_ = float(np.median(r))
        self.r_max_ = float(r.max())
        self.frames_ = None
        self.inputs_ = "directions"
        self.validation_kind_ = "none"
        try:
            self.spline_ = spline.fit_spline(theta, phi, r / self.r_scale_, support,
                                             cfg.spline_band, cfg.spline_points)
        except (np.linalg.LinAlgError, ValueError) as exc:
            # too few distinct support directions, or all of them on one plane through
            # the centre (a great circle), leave the linear part undetermined
            raise TrainingDivergedError(
                f"the spline cannot be fitted on its support ({exc}): too few distinct "
                "directions, or all on one great circle; "
                "widen spline_band or use another network") from exc
        self.n_fit_ = self.spline_.n_support
        self.dtype_ = np.float64
        self.params_ = {}
        self.best_restart_ = 0
        self.retries_ = 0
        self.epochs_run_ = 0
        self.val_curve_ = np.empty(0)
        self.restart_scores_ = np.zeros(1)      # one model, nothing to choose between
        self.training_seconds_ = time.perf_counter() - t
        band = self.spline_.band_index              # where the spline claims to fit
        pred = self.predict(theta[band], phi[band])
        self.train_mse_ = float(np.mean((pred - r[band]) ** 2))
        self.loss_curve_ = np.array([self.train_mse_ / self.r_scale_ ** 2])
        return self

    def _train_with_retries(self, xt, yt, xv, yv, dtype, progress, bend=None
                            ) -> tuple[TrainResult, int]:
        cfg = self.config
        h1, h2 = cfg.hidden_layers
        lr = cfg.initial_lr
        R = 1 if cfg.engine == "reference" else cfg.restarts
        for attempt in range(MAX_RETRIES + 1):
            seed = cfg.seed + attempt * RETRY_SEED_STEP
            if self.separable:
                params = product_units.init_arrays(np.random.default_rng(seed), R,
                                                   INPUT_DIMS[cfg.inputs], h1, h2, dtype)
                res = train_varpro(params, xt, yt, xv, yv, steps=cfg.epochs, lr0=lr,
                                   patience=cfg.patience, progress=progress, bend=bend,
                                   threads=self.threads_)
            else:
                torch = import_torch()

                from . import baselines
                from .train import train_fast, train_reference
                gen = torch.Generator().manual_seed(seed)
                init = (product_units.init_params if cfg.network == "cpun"
                        else baselines.init_params)
                params = init(gen, R, INPUT_DIMS[cfg.inputs], h1, h2,
                              dtype=torch.float64 if dtype == np.float64 else torch.float32)
                if cfg.engine == "reference":
                    res = train_reference(cfg.network, params, xt, yt, epochs=cfg.epochs,
                                          lr0=lr, progress=progress, bend=bend)
                else:
                    res = train_fast(cfg.network, params, xt, yt, xv, yv, epochs=cfg.epochs,
                                     lr0=lr, patience=cfg.patience, progress=progress,
                                     bend=bend, threads=self.threads_)
            if np.isfinite(res.best_val).any():
                return res, attempt
            lr *= 0.5
        raise TrainingDivergedError(
            f"training diverged (NaN or inf loss) on all {MAX_RETRIES + 1} attempt(s), "
            f"down to lr={lr * 2:g}; try a smaller lr or another seed")

    # --------------------------------------------------------------- prediction
    def _check_fitted(self) -> None:
        if not hasattr(self, "params_"):
            raise NotFittedError("this RadialRegressor is not fitted yet: call fit(theta, phi, r)"
                                 " first")

    def predict_restarts(self, theta: Any, phi: Any) -> np.ndarray:
        """Predicted radius of every restart, (R, k) float64; inf/NaN where a restart overflows."""
        self._check_fitted()
        theta, phi = _check_angles(theta, phi)
        chunk = PREDICTION_CHUNK
        if self.config.network in ("sh", "spline"):      # one model, no restarts
            fit = self.sh_ if self.config.network == "sh" else self.spline_
            out = np.empty((1, theta.shape[0]))
            for s in range(0, theta.shape[0], chunk):
                out[0, s:s + chunk] = fit.predict(theta[s:s + chunk], phi[s:s + chunk])
            return out * self.r_scale_
        out = np.empty((self.params_[next(iter(self.params_))].shape[0], theta.shape[0]))
        for s in range(0, theta.shape[0], chunk):
            x = frame_inputs(theta[s:s + chunk], phi[s:s + chunk], self.frames_, self.inputs_)
            if self.config.network == "cpun":     # NumPy's forward pass, as in training
                out[:, s:s + chunk] = product_units.predict_radius(self.params_, x)
                continue
            torch = import_torch()

            from .train import forward_r
            with torch.no_grad():
                xt = torch.as_tensor(x, dtype=torch.float64 if self.dtype_ == np.float64
                                     else torch.float32)
                out[:, s:s + chunk] = forward_r(self.config.network, self.params_,
                                                xt).double().numpy()
        with np.errstate(invalid="ignore", over="ignore"):
            return out * self.r_scale_

    def selected_restarts_(self) -> np.ndarray:
        """Indices of the restarts that predict: finite held-out loss within
        ``COMBINE_FACTOR`` times the best."""
        s = self.restart_scores_
        return np.flatnonzero(np.isfinite(s) & (s <= COMBINE_FACTOR * s.min()))

    def _combine(self, all_r: np.ndarray) -> "Prediction":
        """Prediction, spread and flags (k,) from the restarts' radii (R, k).

        The prediction is the median over the selected restarts, skipping non-finite
        values and, where at least one selected restart stays below it, values above
        ``config.plausible_radius * r_max`` (two restarts running away together would
        otherwise carry the median of four); where none is finite, the other restarts in order
        of their score are tried; then it is clipped to [0, R_CAP_FACTOR * r_max]. The
        spread is the standard deviation over the selected restarts (0 with one), the
        implausible ones included, each radius clipped to that same range and a restart
        that overflowed (+-inf or NaN) counted at its top, so a restart that ran away
        beyond float range disagrees at least as much as one that stopped at the cap;
        inf where the prediction was capped or no selected restart was finite. ``capped``
        marks the capped predictions, ``implausible`` the points where a restart was left
        out. The model is not changed.
        """
        sel = self.selected_restarts_()
        sub = all_r[sel]
        cap = R_CAP_FACTOR * self.r_max_
        with np.errstate(invalid="ignore", over="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)      # all-NaN columns
            finite = np.isfinite(sub)
            fin = np.where(finite, sub, np.nan)
            spread = (np.std(np.clip(np.where(finite, sub, cap), 0.0, cap), axis=0)
                      if sel.size > 1 else np.zeros(all_r.shape[1]))
            none_finite = ~finite.any(axis=0)
            keep, left_out = fin, np.zeros(all_r.shape[1], dtype=bool)
            if self.config.plausible_radius > 0:
                wild = fin > self.config.plausible_radius * self.r_max_
                drop = wild & (finite & ~wild).any(axis=0)
                keep, left_out = np.where(drop, np.nan, fin), drop.any(axis=0)
            pred = np.nanmedian(keep, axis=0)
        for j in np.argsort(self.restart_scores_):
            bad = ~np.isfinite(pred)
            if not bad.any():
                break
            if np.isfinite(self.restart_scores_[j]):
                pred[bad] = all_r[j][bad]
        capped = ~np.isfinite(pred) | (pred > cap)
        pred = np.clip(np.where(np.isnan(pred), cap, pred), 0.0, cap)
        spread = np.where(capped | none_finite, np.inf, spread)   # finite otherwise
        return Prediction(pred, spread, capped, left_out)

    def predict(self, theta: Any, phi: Any) -> np.ndarray:
        """Predicted radius (k,) float64 (see :meth:`_combine`); always finite and >= 0."""
        return self._combine(self.predict_restarts(theta, phi)).r

    def predict_with_spread(self, theta: Any, phi: Any) -> tuple[np.ndarray, np.ndarray]:
        """Prediction and the spread across the selected restarts, both (k,) float64."""
        p = self._combine(self.predict_restarts(theta, phi))
        return p.r, p.spread

    def predict_details(self, theta: Any, phi: Any) -> "Prediction":
        """:class:`Prediction`: radius, spread and which predictions were capped or had a
        restart left out as implausible, each (k,)."""
        return self._combine(self.predict_restarts(theta, phi))

    def __repr__(self) -> str:
        c = self.config
        state = "fitted" if hasattr(self, "params_") else "not fitted"
        return (f"RadialRegressor(network={c.network!r}, layers={c.hidden_layers}, "
                f"engine={c.engine!r}, epochs={c.epochs}, seed={c.seed}; {state})")
