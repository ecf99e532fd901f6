"""The geometry of a completion: directions, grids, frames and shapes, on NumPy arrays.

:mod:`.spherical` (points to (theta, phi, r) about a centre and back, paper eq. 3-5),
:mod:`.grid` (the equal-area grid over the directions and the cells marked on it),
:mod:`.pose` (the canonical orientation), :mod:`.star` (how far a cloud is from
star-shaped, and its separate pieces), :mod:`.rims` (the edges of holes found without a
centre, and the local centre behind each) and :mod:`.view` (one camera's view: its centre
and the directions it could not see). It imports only NumPy, SciPy and the package's
errors: no model, no stage.
"""
