"""Same seed, same result, also on a loaded machine.

With dynamic threading, MKL and OpenMP may run a reduction on fewer threads when the cores
are busy; the sum then runs in another order and a fit takes another path (measured: the
bottle case of ``benchmarks/bottle_completion.py`` gave 6,111 instead of 6,114 points with
two busy processes beside it, and 6,114 with these set). Both libraries read the variables
once, when torch loads them, so this module is imported first by ``o3d_cpun`` and works
only when ``o3d_cpun`` is imported before torch. A caller's own setting wins.
"""

import os

os.environ.setdefault("MKL_DYNAMIC", "FALSE")
os.environ.setdefault("OMP_DYNAMIC", "FALSE")
