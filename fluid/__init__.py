"""fluid: weakly compressible SPH (numba). See fluid/solver.py for the step."""
import os

# numba's OpenMP threads spin at every barrier by default; on a loaded machine (MPI ranks,
# other jobs) that makes a step ten times slower. Passive waiting costs nothing when idle.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

# cached kernels keyed on every file of the package (a kernel inlines helpers of other modules)
from .numba_cache import stamp_package  # noqa: E402

stamp_package(os.path.dirname(__file__))
