"""Particle lattices for scenes: blocks of fluid and layered walls (numpy, set-up only)."""
from __future__ import annotations

import math

import numpy as np

from .solver import check_memory


def lattice(lo, hi, dx: float, dim: int, fluid=None) -> np.ndarray:
    """Cell-centred square (cubic) lattice filling the box [lo, hi]; returns (n, 3).

    ``fluid``: the FluidConfig of the solver the rows are for. Their count is then checked
    against this machine's memory before anything is allocated (fluid.solver.check_memory, the
    solver's own check, which would come only after the lattice, the particle arrays and the
    start were made: a spacing far too fine was killed by the system's out-of-memory killer
    while making them, with no message)."""
    lo = np.asarray(lo, dtype=float)
    hi = np.asarray(hi, dtype=float)
    counts = [int(round((hi[d] - lo[d]) / dx)) for d in range(dim)]
    if fluid is not None:
        check_memory(fluid, math.prod(counts))
    axes = []
    for d in range(dim):
        axes.append(lo[d] + dx * (np.arange(counts[d]) + 0.5))
    grids = np.meshgrid(*axes, indexing="ij")
    pts = np.zeros((grids[0].size, 3))
    for d in range(dim):
        pts[:, d] = grids[d].ravel()
    return pts


def box_walls(lo, hi, dx: float, dim: int, layers: int, open_top: bool = True,
              sides=None) -> np.ndarray:
    """Boundary particles in ``layers`` layers outside the box [lo, hi] (floor and side walls).

    ``sides`` lists the wall faces to make as (axis, 0 for low / 1 for high); by default every
    face except the top (axis dim-1, high) when open_top. The lattice continues the fluid's
    cell-centred lattice, so the first layer sits dx/2 outside the box.
    """
    lo = np.asarray(lo, dtype=float)
    hi = np.asarray(hi, dtype=float)
    up = dim - 1
    if sides is None:
        sides = [(d, s) for d in range(dim) for s in (0, 1) if not (open_top and d == up and s == 1)]
    ext_lo = lo.copy()
    ext_hi = hi.copy()
    for d, s in sides:
        if s == 0:
            ext_lo[d] -= layers * dx
        else:
            ext_hi[d] += layers * dx
    pts = lattice(ext_lo, ext_hi, dx, dim)
    inside = np.ones(len(pts), dtype=bool)
    for d in range(dim):
        inside &= (pts[:, d] > lo[d]) & (pts[:, d] < hi[d])
    return pts[~inside]
