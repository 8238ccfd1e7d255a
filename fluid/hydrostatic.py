"""Hydrostatic initialisation (paper section 2.3).

The free surface above each particle is found automatically for one liquid: fluid particles
are binned in vertical columns of one spacing; the surface of a column is the highest fluid
particle plus half a spacing. Each particle's density follows from its depth below that
surface (eos.hydrostatic_density), boundary particles included (their column's surface, or
the nearest column's), so a tank starts at rest.
"""
from __future__ import annotations

import numpy as np

from .eos import hydrostatic_density
from .particles import Kind


def surface_height(P, dx: float, up: int) -> tuple[np.ndarray, np.ndarray]:
    """Free-surface height above every local row, and the row's depth below it."""
    n = P.n_local
    x = P.x[:n]
    horiz = [d for d in range(3) if d != up and np.ptp(x[:, d]) > 0]
    keys = np.floor(x[:, horiz] / dx).astype(np.int64) if horiz else np.zeros((n, 0), np.int64)
    fluid = P.kind[:n] == Kind.FLUID
    if not fluid.any():
        return np.zeros(n), np.zeros(n)
    # surface per fluid column
    cols, inv = np.unique(keys[fluid], axis=0, return_inverse=True)
    top = np.full(len(cols), -np.inf)
    np.maximum.at(top, inv.ravel(), x[fluid, up])
    top += 0.5 * dx
    # every row takes its own column's surface, or the nearest fluid column's
    from scipy.spatial import cKDTree
    if horiz:
        _, near = cKDTree(cols.astype(float)).query(keys.astype(float))
    else:
        near = np.zeros(n, dtype=np.int64)
    zs = top[near]
    return zs, np.maximum(zs - x[:, up], 0.0)


def initialise(P, dx: float, up: int, g: float, eos_id: int, rho0: float, c0: float,
               gamma: float, dim: int) -> np.ndarray:
    """Set rho (and m = rho dx^dim) of every local row from its depth; returns the depths."""
    _, depth = surface_height(P, dx, up)
    n = P.n_local
    P.rho[:n] = hydrostatic_density(depth, g, eos_id, rho0, c0, gamma)
    P.m[:n] = P.rho[:n] * dx**dim
    return depth
