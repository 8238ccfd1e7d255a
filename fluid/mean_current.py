"""Holding the water's mean current at the wave theory's (an option of the wave scenes).

In a periodic tank whose floor is moved on the undisturbed wave's orbits (wavemaker.py), the
floor does work on the water to replace what the SPH wave loses, and with that work it pushes
horizontal momentum into the water (power P, momentum P/c per second). Nothing takes that
momentum out again, so it piles up as a mean current that the theory does not have, and the
current detunes the forcing (benchmarks/waves/README.md, sections 1 and 7). This hook takes
it out the way periodic channel flows are driven at a constant flow rate: one uniform
horizontal acceleration of every fluid row,

    a_h = -(<u>_h - r(t)^2 <U_s> e_h) / tau,   <u> = sum_i m_i v_i / sum_i m_i  (fluid rows),

where <U_s> is the mass-weighted mean over the fluid labels of the Stokes drift U_s(z0)
(the theory's momentum of the water over its mass), e_h the wave's heading and r the wave
maker's ramp (the drift grows with r^2, as the floor's). The hook runs after the momentum
stage of the step from t^n to t^n + dt; it reads <u> from the half-step velocities and r at
t^n (tau = T/4 is thousands of steps, so neither shift matters). It changes the mean flow only: the
profile of the drift with depth, the orbits and the pressure field are left to the SPH.

The momentum sum is exact and independent of the row order and of the rank count: each row's
m_i v_i is rounded to a fixed-point integer (a power-of-two quantum, 2^-62 of a bound on the
total) and the integers are added, so a distributed run computes the same acceleration as one
process, bit for bit (fluid/parallel.py, ``canonical``).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from .particles import Kind

FLUID = int(Kind.FLUID)


@njit(cache=True)
def fixed_momentum(m, v, kind, n, inv_q, out):
    """out[d] = sum over the fluid rows [0, n) of round(m_i v_id / q), d = 0, 1, 2 (int64)."""
    s0 = np.int64(0)
    s1 = np.int64(0)
    s2 = np.int64(0)
    for i in range(n):
        if kind[i] != FLUID:
            continue
        s0 += np.int64(np.rint(m[i] * v[i, 0] * inv_q))
        s1 += np.int64(np.rint(m[i] * v[i, 1] * inv_q))
        s2 += np.int64(np.rint(m[i] * v[i, 2] * inv_q))
    out[0] = s0
    out[1] = s1
    out[2] = s2


@njit(cache=True)
def add_uniform(a, kind, n, a0, a1, a2):
    """a_i += (a0, a1, a2) for the fluid rows [0, n)."""
    for i in range(n):
        if kind[i] == FLUID:
            a[i, 0] += a0
            a[i, 1] += a1
            a[i, 2] += a2


class MeanCurrentHold:
    """Force hook (FluidSolver.add_force_hook) relaxing the fluid's mean horizontal velocity to
    r(t)^2 <U_s> along the heading over ``tau`` [s] (module docstring).

    maker : the scene's WaveMaker (its wave, heading and ramp); P : the particles at the start
    (all of them: build this before a distributed solver takes its share); dim : 2 (x along,
    y up) or 3 (x, y horizontal, z up); u_bound : a speed no mean velocity reaches [m/s]
    (sets the fixed-point quantum).
    """

    def __init__(self, maker, P, dim: int, tau: float, u_bound: float = 1.0e3):
        if not (tau > 0.0 and math.isfinite(tau)):
            raise ValueError(f"mean current hold: tau = {tau!r} s; allowed: tau > 0")
        n = P.n_local
        f = P.kind[:n] == FLUID
        m = P.m[:n][f]
        self.mass = float(np.sum(m))
        if not self.mass > 0.0:
            raise ValueError("mean current hold: no fluid rows")
        up = dim - 1
        wave = maker.wave
        self.us_mean = float(np.sum(m * wave.stokes_drift(P.x0[:n][f, up])) / self.mass)
        self.heading = np.zeros(3)
        self.heading[0] = wave.direction[0]
        if dim == 3:
            self.heading[1] = wave.direction[1]
        self.horizontal = np.zeros(3)  # the axes along the tank: x (2D), x and y (3D)
        self.horizontal[: dim - 1] = 1.0
        self.maker, self.tau = maker, float(tau)
        # quantum: a power of two with 2^62 quanta above mass * u_bound
        self.q = 2.0 ** (math.ceil(math.log2(self.mass * u_bound)) - 62)
        self._sum = np.zeros(3, dtype=np.int64)
        self._u = np.zeros(3)
        #: the last acceleration added [m/s^2] (diagnostics)
        self.a = np.zeros(3)

    def mean_velocity(self, solver) -> np.ndarray:
        """<u> of the fluid rows over every rank [m/s] (a kept buffer)."""
        P = solver.P
        fixed_momentum(P.m, P.v, P.kind, P.n_local, 1.0 / self.q, self._sum)
        np.multiply(solver.allreduce_sum(self._sum), self.q / self.mass, out=self._u)
        return self._u

    def __call__(self, solver) -> None:
        r = self.maker.ramp(solver.t)[0]
        u = self.mean_velocity(solver)
        target = r * r * self.us_mean
        for d in range(3):
            self.a[d] = -(u[d] - target * self.heading[d]) * self.horizontal[d] / self.tau
        P = solver.P
        add_uniform(P.a, P.kind, P.n_local, self.a[0], self.a[1], self.a[2])
