"""No per-step heap allocation inside the contact's numba kernels (review helper): the
kernel completion's point grid copied its CSR offsets into a new fill array every fluid
step (one NRT allocation per call beyond its arguments' unboxing)."""
import numpy as np
from numba import njit
from numba.core.runtime import _nrt_python, rtsys

from coupling.contact import _point_grid_2d


@njit
def _touch(a, b, c, d, e):
    """The same number of array arguments, nothing allocated: unboxing costs one NRT
    record per array argument."""
    return a[0, 0] + b[0] + c[0] + d[0] + e[0]


def nrt_allocs(fn, *args, reps=10):
    fn(*args)
    was = _nrt_python.memsys_stats_enabled()
    _nrt_python.memsys_enable_stats()
    try:
        s0 = rtsys.get_allocation_stats().alloc
        for _ in range(reps):
            fn(*args)
        return (rtsys.get_allocation_stats().alloc - s0) / reps
    finally:
        if not was:
            _nrt_python.memsys_disable_stats()


def test_point_grid_allocates_nothing_per_call():
    rng = np.random.default_rng(0)
    xv = rng.uniform(0.0, 1.0, (60, 3))
    lo = np.zeros(2)
    start = np.zeros(17, np.int64)
    items = np.zeros(60, np.int64)
    fill = np.zeros(16, np.int64)
    own = nrt_allocs(_point_grid_2d, xv, lo, 4.0, 4, 4, start, items, fill)
    base = nrt_allocs(_touch, xv, lo, start, items, fill)
    assert own == base, (own, base)
    # and it still sorts: every point in its cell, the cells in order
    cells = np.minimum((xv[:, 1] * 4).astype(int), 3) * 4 + np.minimum((xv[:, 0] * 4).astype(int), 3)
    assert start[16] == 60
    for c in range(16):
        assert sorted(items[start[c]:start[c + 1]]) == sorted(np.nonzero(cells == c)[0])
