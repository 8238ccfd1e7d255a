"""Hydrostatic initialisation (paper section 2.3).

The free surface above each particle is found automatically for one liquid: the rows are
binned in vertical columns of one spacing; the surface of a column is its highest fluid
particle plus half a spacing. Each particle's density follows from its depth below that
surface (eos.hydrostatic_density), so a tank starts at rest:

* a column whose top fluid particle has a boundary row right above it (within 1.5 dx: a
  lid, the underside of a body in the water) takes the surface of the nearest column that
  is open to the air (the same water in hydrostatic equilibrium), where there is one;
* a boundary row in a column without fluid takes the nearest fluid column's surface if
  that column lies within ``reach`` spacings (5: the kernel support at the largest h, 2.5
  dx: the rows the water touches), and depth 0 otherwise (a dry floor or wall farther from
  the water starts at rho0: it took the nearest column's surface before, a dam break's dry
  floor started at 1.9 kPa);
* a column whose fluid has a gap of more than 2.5 dx (a body in the water with water above
  it, water above water, a droplet; a jittered or hexagonal lattice leaves up to sqrt(3) dx)
  has no one surface: refused, and the caller gives the surface height (``surface``), as for
  water under a structure that has no boundary rows (coupling faces), which this search
  cannot see.
"""
from __future__ import annotations

import numpy as np

from .eos import hydrostatic_density
from .particles import Kind

#: a lid above the top fluid particle is within this many spacings
NEAR = 1.5
#: a gap in a column's fluid wider than this many spacings is air between two waters
GAP = 2.5


def surface_height(P, dx: float, up: int, reach: float = 5.0,
                   surface: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Free-surface height above every local row, and the row's depth below it (module
    docstring); ``surface``: one given height for every row instead."""
    n = P.n_local
    x = P.x[:n]
    if surface is not None:
        zs = np.full(n, float(surface))
        return zs, np.maximum(zs - x[:, up], 0.0)
    fluid = P.kind[:n] == Kind.FLUID
    if not fluid.any():
        return np.zeros(n), np.zeros(n)
    horiz = [d for d in range(3) if d != up and np.ptp(x[:, d]) > 0]
    # column keys relative to the fluid's lattice offset (the circular mean of x / dx): its
    # columns then sit on whole numbers, jittered rows too (binning by floor(x / dx) put two
    # columns of a lattice offset by dx/2 into one bin; a jittered row as the origin split
    # columns)
    phase = np.exp(2j * np.pi * x[fluid][:, horiz] / dx).mean(axis=0)
    ref = np.angle(phase) * dx / (2.0 * np.pi)
    keys = np.rint((x[:, horiz] - ref) / dx).astype(np.int64) if horiz else np.zeros((n, 0), np.int64)
    cols, inv = np.unique(keys, axis=0, return_inverse=True)
    inv = inv.ravel()
    y = x[:, up]
    top = np.full(len(cols), -np.inf)
    np.maximum.at(top, inv[fluid], y[fluid])
    wet = np.isfinite(top)
    b = ~fluid

    def refuse(what, r):
        where = ", ".join(f"{'xyz'[d]} = {x[r, d]:.6g}" for d in horiz)
        raise ValueError(f"hydrostatic start: the water in the column at {where} m {what}: no one free "
                         f"surface above it; allowed: one body of water open to the air above, or give the "
                         f"surface height (surface=...)")
    fi = np.nonzero(fluid)[0]
    order = fi[np.lexsort((y[fi], inv[fi]))]
    same = inv[order[1:]] == inv[order[:-1]]
    gap = same & (np.diff(y[order]) > GAP * dx)
    if gap.any():
        k = int(np.argmax(gap))
        refuse(f"has a gap from {'xyz'[up]} = {y[order[k]]:.6g} to {y[order[k + 1]]:.6g} m (a body in the "
               f"water, or water above water)", order[k])
    # a boundary row just above a column's top fluid particle: the water is covered there
    lid_rows = b & wet[inv] & (y > top[inv]) & (y - top[inv] <= NEAR * dx)
    covered = np.zeros(len(cols), dtype=bool)
    covered[inv[lid_rows]] = True
    surf = top + 0.5 * dx
    from scipy.spatial import cKDTree
    kf = cols.astype(float)
    open_ = wet & ~covered
    if covered.any() and open_.any() and horiz:
        _, k = cKDTree(kf[open_]).query(kf[covered])
        surf[np.nonzero(covered)[0]] = surf[np.nonzero(open_)[0][k]]
    # columns without fluid: the nearest wet column's surface within reach, else dry
    dry = ~wet
    if dry.any():
        surf[dry] = -np.inf
        if horiz:
            dist, k = cKDTree(kf[wet]).query(kf[dry])
            near = dist <= reach
            surf[np.nonzero(dry)[0][near]] = surf[np.nonzero(wet)[0][k[near]]]
    zs = surf[inv]
    depth = np.where(np.isfinite(zs), np.maximum(zs - y, 0.0), 0.0)
    return zs, depth


def initialise(P, dx: float, up: int, g: float, eos_id: int, rho0: float, c0: float,
               gamma: float, dim: int, surface: float | None = None) -> np.ndarray:
    """Set rho (and m = rho dx^dim) of every local row from its depth; returns the depths.
    ``surface``: the free-surface height of every row, given (module docstring)."""
    _, depth = surface_height(P, dx, up, surface=surface)
    n = P.n_local
    P.rho[:n] = hydrostatic_density(depth, g, eos_id, rho0, c0, gamma)
    P.m[:n] = P.rho[:n] * dx**dim
    return depth
