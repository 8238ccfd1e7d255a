"""Leap-frog (kick-drift-kick) time integration and the time-step controller.

Density is integrated like a position and velocity like a momentum, which makes the step the
Stormer-Verlet scheme for the acoustic system (stable for omega dt < 2, no energy growth);
a one-evaluation predictor-corrector (Heun) step grows acoustic noise instead. From t^n:

1. kick:    v^{n+1/2} = v^n + dt/2 a^n                                  (fluid rows)
2. drift:   x^{n+1} = x^n + dt (v^{n+1/2} + dx_xsph)                     (walls: their motion)
3. continuity at (x^{n+1}, v^{n+1/2}):  rho^{n+1} = rho^n + dt (Drho/Dt)^{n+1/2}
   (also the XSPH correction of the next drift)
4. EOS and momentum at (x^{n+1}, rho^{n+1}), viscosity with v^{n+1/2}: a^{n+1}
5. kick:    v^{n+1} = v^{n+1/2} + dt/2 a^{n+1}

XSPH (eq. 4) moves positions only; strains (density) use the uncorrected velocity.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .particles import Kind

FLUID = int(Kind.FLUID)


@njit(cache=True, parallel=True)
def kick(v, a, kind, n, half_dt):
    """v += half_dt a on fluid rows (stages 1 and 5)."""
    for i in prange(n):
        if kind[i] == FLUID:
            v[i, 0] += half_dt * a[i, 0]
            v[i, 1] += half_dt * a[i, 1]
            v[i, 2] += half_dt * a[i, 2]


@njit(cache=True, parallel=True)
def drift(x, v, dx_xsph, kind, n, dt, use_xsph):
    """x += dt (v + dx_xsph) on fluid rows (stage 2)."""
    for i in prange(n):
        if kind[i] == FLUID:
            if use_xsph:
                x[i, 0] += dt * (v[i, 0] + dx_xsph[i, 0])
                x[i, 1] += dt * (v[i, 1] + dx_xsph[i, 1])
                x[i, 2] += dt * (v[i, 2] + dx_xsph[i, 2])
            else:
                x[i, 0] += dt * v[i, 0]
                x[i, 1] += dt * v[i, 1]
                x[i, 2] += dt * v[i, 2]


@njit(cache=True, parallel=True)
def update_density(rho, drho, n, dt):
    """rho += dt Drho/Dt on every row (stage 3)."""
    for i in prange(n):
        rho[i] += dt * drho[i]


@njit(cache=True, parallel=True)
def force_limits(a, kind, n, limits):
    """limits[i, 1] = |a_i|^2 of the fluid rows (0 for walls) after accelerations were added to
    the momentum stage's (force hooks: contact forces of a coupling)."""
    for i in prange(n):
        if kind[i] == FLUID:
            limits[i, 1] = a[i, 0] * a[i, 0] + a[i, 1] * a[i, 1] + a[i, 2] * a[i, 2]
        else:
            limits[i, 1] = 0.0


@njit(cache=True)
def step_limit(limits, n, h, alpha, beta):
    """dt limits over rows: acoustic h / max(s + 0.6 (alpha s + beta phi)), s = c + |v|, and
    force sqrt(h/|a|), from limits[:, 1] = |a|^2: the square root of the largest only (sqrt is
    monotone and correctly rounded, so the same bits as the largest of the square roots).

    Monaghan 1992 (ARA&A 30, eq. 4.11 with the viscous term; alpha s instead of alpha c errs
    on the safe side) and Monaghan 1989 (force limit). Returns (dt_acoustic, dt_force), NaN
    when a row's quantities are not finite (the stability guard then stops the run).
    """
    smax = 0.0
    amax = 0.0
    bad = False
    for i in range(n):
        sig = limits[i, 0] + 0.6 * (alpha * limits[i, 0] + beta * limits[i, 2])
        bad |= not (sig == sig and limits[i, 1] == limits[i, 1])
        if sig > smax:
            smax = sig
        if limits[i, 1] > amax:
            amax = limits[i, 1]
    if bad:
        return np.nan, np.nan
    dt_a = h / smax if smax > 0.0 else np.inf
    dt_f = math.sqrt(h / math.sqrt(amax)) if amax > 0.0 else np.inf
    return dt_a, dt_f


@njit(cache=True)
def first_bad(x, v, rho, n):
    """The first row with a non-finite position, else the first with a non-finite velocity,
    else the first with a non-finite or non-positive density, and which (-1 if none): within a
    step a bad value spreads to the neighbours' density and velocity, and only the row where
    it started has a bad position (one pass, row by row, named a neighbour, often a wall row)."""
    for i in range(n):
        for d in range(3):
            if not math.isfinite(x[i, d]):
                return i, 0
    for i in range(n):
        for d in range(3):
            if not math.isfinite(v[i, d]):
                return i, 1
    for i in range(n):
        if not (math.isfinite(rho[i]) and rho[i] > 0.0):
            return i, 2
    return -1, -1


@njit(cache=True)
def first_outside(x, n, lo, hi):
    for i in range(n):
        for d in range(3):
            if x[i, d] < lo[d] or x[i, d] > hi[d]:
                return i
    return -1


@njit(cache=True)
def max_speed2(v, n):
    """max_i |v_i|^2 over rows [0, n) (no temporary array)."""
    m = 0.0
    for i in range(n):
        s = v[i, 0] * v[i, 0] + v[i, 1] * v[i, 1] + v[i, 2] * v[i, 2]
        if s > m:
            m = s
    return m
