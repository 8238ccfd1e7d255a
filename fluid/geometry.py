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
    # the rows of the lattice over the extended box that lie outside the box, in that
    # lattice's order, made slab by slab: the whole lattice (a dam break's tank holds 16 times
    # its water) would be allocated only to be thrown away, past the solver's memory check
    counts = [int(round((ext_hi[d] - ext_lo[d]) / dx)) for d in range(dim)]
    axes = [ext_lo[d] + dx * (np.arange(counts[d]) + 0.5) for d in range(dim)]
    within = [(axes[d] > lo[d]) & (axes[d] < hi[d]) for d in range(dim)]
    index, blocks = [], []
    for d in range(dim):  # slab d: outside along d, inside along every axis before it
        sel = [np.flatnonzero(within[e]) if e < d else
               np.flatnonzero(~within[e]) if e == d else np.arange(counts[e]) for e in range(dim)]
        if any(len(k) == 0 for k in sel):
            continue
        grids = np.meshgrid(*sel, indexing="ij")
        flat = np.zeros(grids[0].size, dtype=np.int64)
        for e in range(dim):
            flat = flat * counts[e] + grids[e].ravel()
        index.append(flat)
        blocks.append(np.column_stack([axes[e][grids[e].ravel()] for e in range(dim)]))
    if not blocks:
        return np.zeros((0, 3))
    order = np.argsort(np.concatenate(index), kind="stable")
    pts = np.zeros((order.size, 3))
    pts[:, :dim] = np.concatenate(blocks)[order]
    return pts
