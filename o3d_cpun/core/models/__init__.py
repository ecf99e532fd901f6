"""The radial models r(theta, phi) a completion fits (paper section 2.4).

:mod:`.product_units` (the complex-valued product-unit network, its loss and gradient),
:mod:`.varpro` (the default fit: the output layer solved at every step, NumPy only),
:mod:`.schedule` (the learning-rate schedule, the result type, the threads),
:mod:`.baselines` (the ReLU networks of Table 1) and :mod:`.train` (Adam on every
weight, the paper's training; these two need torch), :mod:`.inputs` (what a network sees of a direction),
:mod:`.harmonics` (spherical-harmonics least squares), :mod:`.spline` (the thin-plate
spline on the sphere), :mod:`.regressor` (:class:`RadialRegressor`, all of them behind
one estimator), :mod:`.surface` (the model corrected at a hole's rim by a residual
spline), :mod:`.select` (``network="auto"``: the model that extrapolates best) and
:mod:`.patches` (the planes and quadric patches a hole may choose instead). It
imports :mod:`o3d_cpun.core.geometry` and the package's config, errors and optional
imports; no stage.
"""

from .regressor import RadialRegressor

__all__ = ["RadialRegressor"]
