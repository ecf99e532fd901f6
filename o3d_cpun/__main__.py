"""``python -m o3d_cpun``: the same command line as the ``o3d-cpun`` script."""

from .cli.commands import console

console()
