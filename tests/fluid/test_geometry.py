"""fluid/geometry: the wall layers against the filtered lattice they are defined as."""
import numpy as np
import pytest

from fluid.geometry import box_walls, lattice


def walls_by_filter(lo, hi, dx, dim, layers, open_top=True, sides=None):
    """The definition, brute force: the lattice over the box grown by the layers on each
    given side, less its rows strictly inside the box."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    if sides is None:
        sides = [(d, s) for d in range(dim) for s in (0, 1) if not (open_top and d == dim - 1 and s == 1)]
    a, b = lo.copy(), hi.copy()
    for d, s in sides:
        if s == 0:
            a[d] -= layers * dx
        else:
            b[d] += layers * dx
    pts = lattice(a, b, dx, dim)
    inside = np.ones(len(pts), bool)
    for d in range(dim):
        inside &= (pts[:, d] > lo[d]) & (pts[:, d] < hi[d])
    return pts[~inside]


A = 0.05715


@pytest.mark.parametrize("args", [
    ((0, 0), (8 * A, 4 * A), A / 40, 2, 3, True, None),
    ((0, 0, 0), (8 * A, 4 * A, A), A / 12, 3, 3, True, None),
    ((0, 0), (1.0, 0.75), 0.02, 2, 4, True, [(0, 0), (0, 1)]),
    ((0, -0.1), (1.0, 2.4), 0.1, 2, 2, True, [(0, 0), (0, 1)]),
    ((0, 0), (2.0, 0.4), 0.0125, 2, 3, False, None),
    ((0, 0, 0), (1, 1, 1), 0.1, 3, 2, True, [(2, 0)]),
    ((0, 0), (1, 1), 0.1, 2, 2, True, []),
])
def test_wall_layers_are_the_filtered_lattice_in_its_order(args):
    """Built slab by slab (the whole box's lattice would be 16 x a dam break's water): the same
    rows, in the same order, as the definition."""
    lo, hi, dx, dim, layers, open_top, sides = args
    got = box_walls(lo, hi, dx, dim, layers, open_top=open_top, sides=sides)
    want = walls_by_filter(lo, hi, dx, dim, layers, open_top, sides)
    assert got.shape == want.shape and np.array_equal(got, want)
