"""``python -m o3d_cpun``: the same command line as the ``o3d-cpun`` script."""

import sys

from .cli import main

sys.exit(main())
