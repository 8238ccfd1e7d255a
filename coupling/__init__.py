"""coupling package."""
import os

import fluid
from fluid.numba_cache import stamp_package

# the contact kernels call fluid.kernels: their cache is keyed on both packages' sources
stamp_package(os.path.dirname(__file__), also=(os.path.dirname(fluid.__file__),))
