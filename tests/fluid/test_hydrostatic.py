"""Hydrostatic start (fluid/hydrostatic.py): the surface found per column, dry walls, covered
water, water above water (a review helper's cases)."""
import numpy as np
import pytest

from cases.fluid_model import new_particles
from fluid.geometry import box_walls, lattice
from fluid.hydrostatic import surface_height

DX = 0.02


def rows_at(P, x, y, fluid=True):
    n = P.n_local
    k = (P.kind[:n] == 0) == fluid
    return k & (np.abs(P.x[:n, 0] - x) < 1e-9) & (np.abs(P.x[:n, 1] - y) < 1e-9)


def test_dry_walls_far_from_the_water_start_at_rest_density():
    """A dam break's column 0.1 x 0.2 m in a 0.4 m tank: the floor under it and the wall
    beside it are hydrostatic, the floor 0.3 m away and the far wall dry (they took the
    nearest column's surface: 0.195-0.225 m of water, 1.9-2.2 kPa, before)."""
    a = 0.1
    P = new_particles(lattice((0, 0), (a, 2 * a), DX, 2), box_walls((0, 0), (4 * a, 4 * a), DX, 2, 3))
    _, d = surface_height(P, DX, 1)
    assert d[rows_at(P, 0.05, -0.01, fluid=False)] == pytest.approx([0.21])     # floor under it
    assert d[rows_at(P, -0.03, 0.05, fluid=False)] == pytest.approx([0.15])     # third wall layer
    assert d[rows_at(P, 0.31, -0.01, fluid=False)] == [0.0]                      # dry floor
    assert d[rows_at(P, 0.41, 0.01, fluid=False)] == [0.0]                       # far wall
    assert (d[rows_at(P, 0.05, 0.01)] == pytest.approx([0.19]))


def test_water_under_a_body_takes_the_open_surface():
    """A block of boundary rows dipping 0.2 m into 0.5 m of water: the water under it is as
    deep as the open water at the same height (it was measured from the block's underside,
    0.29 m instead of 0.49 m: the pressure 41 % low)."""
    water = lattice((0, 0), (1.0, 0.5), DX, 2)
    water = water[~((water[:, 0] > 0.4) & (water[:, 0] < 0.6) & (water[:, 1] > 0.3))]
    block = lattice((0.4, 0.3), (0.6, 0.6), DX, 2)
    P = new_particles(water, np.vstack([box_walls((0, 0), (1.0, 0.8), DX, 2, 3), block]))
    _, d = surface_height(P, DX, 1)
    assert d[rows_at(P, 0.51, 0.01)] == pytest.approx([0.49])
    assert d[rows_at(P, 0.11, 0.01)] == pytest.approx([0.49])


def test_water_above_water_is_refused_and_a_given_surface_used():
    """A pool under a shelf with water on it has no one surface: refused by column, with the
    way out (the lower pool was measured from the upper one's surface: 0.55 m for 0.19 m)."""
    pool = lattice((0, 0), (1.0, 0.2), DX, 2)
    upper = lattice((0, 0.36), (0.5, 0.56), DX, 2)
    shelf = lattice((0, 0.30), (0.5, 0.36), DX, 2)
    P = new_particles(np.vstack([pool, upper]), np.vstack([box_walls((0, 0), (1, 0.8), DX, 2, 3), shelf]))
    with pytest.raises(ValueError, match=r"column at x = 0\.01 m has a gap from y = 0\.19 to 0\.37 m.*surface="):
        surface_height(P, DX, 1)
    # the same without the shelf's rows: air between the two waters
    P = new_particles(np.vstack([pool, upper]), box_walls((0, 0), (1, 0.8), DX, 2, 3))
    with pytest.raises(ValueError, match=r"column at x = 0\.01 m has a gap from y = 0\.19 to 0\.37 m"):
        surface_height(P, DX, 1)
    zs, d = surface_height(P, DX, 1, surface=0.2)
    assert np.all(zs == 0.2) and d[rows_at(P, 0.11, 0.01)] == pytest.approx([0.19])


@pytest.mark.parametrize("lattice_kind", ["hexagonal", "jittered"])
def test_water_off_a_square_lattice_is_one_body(lattice_kind):
    """A hexagonal lattice (alternate rows offset by dx/2, rows sqrt(3)/2 dx apart) and a
    square one jittered by +-0.3 dx: one body of water (a gap rule of 1.5 dx refused both;
    review helper). Depths within a spacing of the column's."""
    if lattice_kind == "hexagonal":
        dy = np.sqrt(3) / 2 * DX
        pts = np.array([[(i + 0.5 * (j % 2) + 0.25) * DX, (j + 0.5) * dy, 0.0]
                        for j in range(int(0.3 / dy)) for i in range(int(0.5 / DX) - 1)])
    else:
        pts = lattice((0, 0), (0.5, 0.3), DX, 2)
        pts[:, :2] += 0.3 * DX * np.random.default_rng(3).uniform(-1, 1, (len(pts), 2))
    P = new_particles(pts, box_walls((0, 0), (0.5, 0.5), DX, 2, 3))
    _, d = surface_height(P, DX, 1)
    n = P.n_local
    f = P.kind[:n] == 0
    top = pts[:, 1].max()
    assert np.all(np.abs(d[f] - (top - P.x[:n, 1][f])) < 1.5 * DX)
