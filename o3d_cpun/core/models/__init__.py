"""The radial models r(theta, phi) a completion fits (paper section 2.4).

:mod:`.product_units` (the complex-valued product-unit network, its loss and gradient),
:mod:`.baselines` (the ReLU networks of Table 1), :mod:`.train` (Adam with the paper's
decay, the restarts), :mod:`.inputs` (what a network sees of a direction),
:mod:`.harmonics` (spherical-harmonics least squares), :mod:`.spline` (the thin-plate
spline on the sphere), :mod:`.regressor` (:class:`RadialRegressor`, all of them behind
one estimator), :mod:`.surface` (the model corrected at a hole's rim by a residual
spline) and :mod:`.select` (``network="auto"``: the model that extrapolates best). It
imports :mod:`o3d_cpun.core.geometry` and the package's config and errors; no stage.
"""

from .regressor import RadialRegressor

__all__ = ["RadialRegressor"]
