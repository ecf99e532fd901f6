"""The shared core: NumPy arrays and torch tensors only (never open3d or pymeshlab)."""

from .regressor import RadialRegressor
from .spherical import SphericalSamples, from_spherical, to_spherical, unit_directions

__all__ = ["RadialRegressor", "SphericalSamples", "to_spherical", "from_spherical",
           "unit_directions"]
