"""Gauges (paper section 2.4): pressure gauges and free-surface level gauges.

Gauges are points, not particles: they exert no force and take no part in the SPH sums.

* Pressure gauge at x_g with radius r_g (kernel support, h_g = r_g / 2):
      p_g = sum_j p_j W(x_g - x_j, h_g) V_j / sum_j W(x_g - x_j, h_g) V_j,   V_j = m_j / rho_j
  over fluid and boundary rows (the Shepard-normalised kernel average). The point is fixed, or
  follows a prescribed path ``path(t) -> (3,)``.
* Level gauge from a base point along a unit direction: the fill
      f(s) = sum_j V_j W(x(s) - x_j, h),  x(s) = base + s * direction,
  over fluid rows is ~1 inside the liquid and 1/2 at a free surface; the gauge reports the
  largest s where f crosses 1/2, found by sampling then bisection.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np
from numba import njit

from .kernels import sigma, w
from .particles import Kind

FLUID = int(Kind.FLUID)
GAUGE = int(Kind.GAUGE)


@njit(cache=True)
def _pressure_average(q, start, rows, x, p, m, rho, kind, kernel_id, h, s, out):
    inv_h = 1.0 / h
    for g in range(q.shape[0]):
        num = 0.0
        den = 0.0
        for k in range(start[g], start[g + 1]):
            j = rows[k]
            if kind[j] == GAUGE:
                continue
            d0 = q[g, 0] - x[j, 0]
            d1 = q[g, 1] - x[j, 1]
            d2 = q[g, 2] - x[j, 2]
            wj = w(kernel_id, math.sqrt(d0 * d0 + d1 * d1 + d2 * d2) * inv_h, s) * m[j] / rho[j]
            num += p[j] * wj
            den += wj
        out[g] = num / den if den > 0.0 else 0.0


@njit(cache=True)
def _fill(q, start, rows, x, m, rho, kind, kernel_id, h, s, out):
    inv_h = 1.0 / h
    for g in range(q.shape[0]):
        f = 0.0
        for k in range(start[g], start[g + 1]):
            j = rows[k]
            if kind[j] != FLUID:
                continue
            d0 = q[g, 0] - x[j, 0]
            d1 = q[g, 1] - x[j, 1]
            d2 = q[g, 2] - x[j, 2]
            f += w(kernel_id, math.sqrt(d0 * d0 + d1 * d1 + d2 * d2) * inv_h, s) * m[j] / rho[j]
        out[g] = f


@dataclass
class PressureGauge:
    name: str
    point: tuple
    radius: float
    path: Callable[[float], np.ndarray] | None = None

    def position(self, t: float) -> np.ndarray:
        return np.asarray(self.path(t) if self.path else self.point, dtype=float).reshape(3)


@dataclass
class LevelGauge:
    name: str
    base: tuple
    direction: tuple
    length: float


class Gauges:
    """Evaluates a set of gauges on the current particle state."""

    def __init__(self, pressure=(), level=(), kernel_id=0, h=1.0, dim=2):
        self.pressure = list(pressure)
        self.level = list(level)
        self.kernel_id, self.h, self.dim = kernel_id, h, dim
        names = [g.name for g in self.pressure + self.level]
        if len(set(names)) != len(names):
            raise ValueError(f"gauge names must be unique, got {names}")
        for g in self.pressure:
            if not g.radius > 0:
                raise ValueError(f"pressure gauge '{g.name}': radius {g.radius!r} must be > 0 m")
        for g in self.level:
            d = np.asarray(g.direction, dtype=float)
            if not (g.length > 0 and np.linalg.norm(d) > 0):
                raise ValueError(f"level gauge '{g.name}': needs length > 0 and a non-zero direction")

    def points(self, t: float) -> np.ndarray:
        return np.array([g.position(t) for g in self.pressure]).reshape(-1, 3)

    def sample(self, P, search, t: float) -> dict[str, float]:
        out: dict[str, float] = {}
        xs = search.gather(P.x)
        if self.pressure:
            q = self.points(t)
            for g, qg in zip(self.pressure, q):
                start, rows = search.query_points(qg[None, :], g.radius, P.x, xs)
                hg = 0.5 * g.radius
                val = np.zeros(1)
                _pressure_average(qg[None, :], start, rows, P.x, P.p, P.m, P.rho, P.kind,
                                  self.kernel_id, hg, sigma(self.kernel_id, self.dim, hg), val)
                out[g.name] = float(val[0])
        for g in self.level:
            out[g.name] = self.level_of(g, P, search, xs)
        return out

    def fill(self, pts: np.ndarray, P, search, xs=None) -> np.ndarray:
        h = self.h
        start, rows = search.query_points(pts, 2.0 * h, P.x, xs)
        f = np.zeros(len(pts))
        _fill(np.ascontiguousarray(pts), start, rows, P.x, P.m, P.rho, P.kind, self.kernel_id,
              h, sigma(self.kernel_id, self.dim, h), f)
        return f

    def level_of(self, g: LevelGauge, P, search, xs=None) -> float:
        d = np.asarray(g.direction, dtype=float)
        d = d / np.linalg.norm(d)
        base = np.asarray(g.base, dtype=float)
        ns = max(int(g.length / (0.25 * self.h)) + 1, 2)
        s = np.linspace(0.0, g.length, ns)
        if xs is None:
            xs = search.gather(P.x)
        f = self.fill(base + s[:, None] * d, P, search, xs)
        above = np.nonzero((f[:-1] >= 0.5) & (f[1:] < 0.5))[0]
        if len(above) == 0:
            return float("nan") if f.max() < 0.5 else float(g.length)
        k = above[-1]
        a, b = s[k], s[k + 1]
        for _ in range(30):  # bisection on f(s) = 1/2
            mid = 0.5 * (a + b)
            fm = self.fill((base + mid * d)[None, :], P, search, xs)[0]
            if fm >= 0.5:
                a = mid
            else:
                b = mid
        return float(0.5 * (a + b))
