"""Gauges (paper section 2.4): pressure gauges and free-surface level gauges.

Gauges are points, not particles: they exert no force and take no part in the SPH sums.

* Pressure gauge at x_g with radius r_g (kernel support, h_g = r_g / 2):
      p_g = sum_j p_j W(x_g - x_j, h_g) V_j / sum_j W(x_g - x_j, h_g) V_j,   V_j = m_j / rho_j
  over fluid and boundary rows (the Shepard-normalised kernel average); a gauge with no fluid
  row within its radius reads 0 (the air's, gauge pressure): the wall rows alone keep the
  density the water left them, or the hydrostatic start's, and are no reading. The point is
  fixed, or follows a prescribed path ``path(t) -> (3,)``.
* Level gauge from a base point along a unit direction: the fill
      f(s) = sum_j V_j W(x(s) - x_j, h),  x(s) = base + s * direction,
  over fluid rows is ~1 inside the liquid and 1/2 at a free surface; the gauge reports the s
  where f first falls below 1/2 above the first wet point of the line (the end of the wet run
  from the base: a splash or a droplet above the surface is not the level; the largest
  crossing, taken before, read a 2 x 2 droplet 0.1 m above still water as the level): f
  sampled every h/4 along the line, that crossing's interval split into 16 three times over
  (each split one vectorised evaluation; the interval shrinks to h/4 / 4096), then f
  interpolated linearly in the last sub-interval.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np
from numba import njit

from .halo import periodic_shifts
from .kernels import sigma, w
from .particles import Kind

FLUID = int(Kind.FLUID)
GAUGE = int(Kind.GAUGE)
LEVEL_SPLITS, LEVEL_PARTS = 3, 16  # a level gauge's crossing interval split 3 times in 16


@njit(cache=True)
def _gauge_sums(q, start, rows, x, p, m, rho, kind, n_rows, kernel_id, h, s, fill_mode, num, den, wet):
    """Per point g, sums over the rows j < n_rows of its list: pressure gauge (fill_mode False,
    rows not GAUGE) num = sum p_j W V_j, den = sum W V_j; fill (FLUID rows) num = sum W V_j;
    wet = sum W V_j over the FLUID rows in both. Partial sums, so that they can also be added
    over MPI ranks (parallel.py)."""
    inv_h = 1.0 / h
    for g in range(q.shape[0]):
        a = 0.0
        b = 0.0
        c = 0.0
        for k in range(start[g], start[g + 1]):
            j = rows[k]
            if j >= n_rows:
                continue
            if fill_mode:
                if kind[j] != FLUID:
                    continue
            elif kind[j] == GAUGE:
                continue
            d0 = q[g, 0] - x[j, 0]
            d1 = q[g, 1] - x[j, 1]
            d2 = q[g, 2] - x[j, 2]
            wj = w(kernel_id, math.sqrt(d0 * d0 + d1 * d1 + d2 * d2) * inv_h, s) * m[j] / rho[j]
            a += wj if fill_mode else p[j] * wj
            b += wj
            if kind[j] == FLUID:
                c += wj
        num[g] = a
        den[g] = b
        wet[g] = c


def _point(name: str, p) -> np.ndarray:
    """A gauge point as a (3,) array; a NaN or infinite one is refused (it would find no row
    and read 0 Pa, or no level)."""
    try:
        q = np.asarray(p, dtype=float)
    except (TypeError, ValueError):
        q = np.zeros(0)
    if q.shape != (3,) or not np.all(np.isfinite(q)):
        raise ValueError(f"gauge '{name}': point {p!r} must be 3 finite coordinates (x, y, z) [m]")
    return q


def _number(v) -> float:
    """v as a float, NaN for what is none (None, a string): the range checks then refuse it by
    name (a None radius raised TypeError from a comparison)."""
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def _wrap(pts: np.ndarray, periodic) -> np.ndarray:
    """Points outside a periodic box moved into it by whole periods, as the neighbour search
    wraps particles (in place; points inside keep their bits)."""
    for a, lo, hi in periodic:
        x = pts[:, a]
        out = (x < lo) | (x > hi)
        if out.any():
            x[out] = lo + np.mod(x[out] - lo, hi - lo)
    return pts


@dataclass
class PressureGauge:
    name: str
    point: tuple
    radius: float
    path: Callable[[float], np.ndarray] | None = None

    def position(self, t: float) -> np.ndarray:
        return _point(self.name, self.path(t) if self.path else self.point)


@dataclass
class LevelGauge:
    name: str
    base: tuple
    direction: tuple
    length: float


class Gauges:
    """Evaluates a set of gauges on the current particle state."""

    def __init__(self, pressure=(), level=(), kernel_id=None, h=None, dim=None):
        """``kernel_id``, ``h``, ``dim``: the kernel the gauges average with; left None, the
        solver they are given to sets its own (:meth:`attach`). Given, they must be the
        solver's: a gauge with another h or dimension reads wrong values without a word (the
        old defaults, the cubic spline at h = 1 m in 2D, gave NaN levels in a 5 cm tank)."""
        self.pressure = list(pressure)
        self.level = list(level)
        self.kernel_id, self.h, self.dim = kernel_id, h, dim
        names = [g.name for g in self.pressure + self.level]
        if len(set(names)) != len(names):
            raise ValueError(f"gauge names must be unique, got {names}")
        for g in self.pressure:
            if not (_number(g.radius) > 0 and math.isfinite(_number(g.radius))):
                raise ValueError(f"pressure gauge '{g.name}': radius {g.radius!r} must be a finite number > 0 m")
            if g.path is None:
                _point(g.name, g.point)
        for g in self.level:
            try:
                d = np.asarray(g.direction, dtype=float)
            except (TypeError, ValueError):
                d = np.zeros(0)
            length = _number(g.length)
            if not (length > 0 and math.isfinite(length) and d.shape == (3,) and np.all(np.isfinite(d))
                    and np.linalg.norm(d) > 0):
                raise ValueError(f"level gauge '{g.name}': needs a finite length > 0 and a non-zero "
                                 f"finite direction (x, y, z), got {g.length!r} and {g.direction!r}")
            _point(g.name, g.base)

    def attach(self, kernel_id: int, h: float, dim: int) -> None:
        """Take the solver's kernel, h and dimension where none was given; ValueError where one
        given differs (the solver calls this). Then the gauges against the dimension: in 2D no
        point off the plane (a pressure gauge at z = 0.5 read 0 Pa) and no level direction
        along z; a level direction must not point down (the gauge finds the last crossing from
        water to air along it: one looking down from the air returned its whole length); a line
        of more than 10^7 samples is refused (length 1e9 m asked for 458 GiB)."""
        for name, mine in (("kernel_id", kernel_id), ("h", h), ("dim", dim)):
            given = getattr(self, name)
            if given is None:
                setattr(self, name, mine)
            elif not given == mine:
                raise ValueError(f"gauges: field '{name}' = {given!r} differs from the solver's {mine!r}; "
                                 f"allowed: the solver's value, or None (the solver sets it)")
        up = dim - 1
        for g in self.pressure:
            if dim == 2 and g.path is None and _point(g.name, g.point)[2] != 0.0:
                raise ValueError(f"pressure gauge '{g.name}': point {g.point!r} is off the plane of a 2D "
                                 f"scene; allowed: z = 0")
        for g in self.level:
            d = np.asarray(g.direction, dtype=float)
            b = _point(g.name, g.base)
            if dim == 2 and (d[2] != 0.0 or b[2] != 0.0):
                raise ValueError(f"level gauge '{g.name}': base {g.base!r} / direction {g.direction!r} leave "
                                 f"the plane of a 2D scene; allowed: z = 0 and a direction in x-y")
            if d[up] < 0.0:
                raise ValueError(f"level gauge '{g.name}': direction {g.direction!r} points down; allowed: "
                                 f"a direction from the water to the air (up, or along the surface)")
            if float(g.length) / (0.25 * h) > 1e7:
                raise ValueError(f"level gauge '{g.name}': length {g.length!r} m is {float(g.length) / (0.25 * h):.3g} "
                                 f"samples of h/4; allowed: at most 1e7 (length <= {2.5e6 * h:.4g} m)")

    def points(self, t: float) -> np.ndarray:
        return np.array([_point(g.name, g.position(t)) for g in self.pressure]).reshape(-1, 3)

    def _sums(self, pts, radius, h, fill_mode, P, search, xs, n_rows, shifts):
        """Partial sums over rows j < n_rows of the points pts and of their images pts + S
        for every shift S in ``shifts`` (one zero shift when the ghost rows are summed)."""
        pts = np.ascontiguousarray(pts, dtype=np.float64).reshape(-1, 3)
        num = np.zeros(pts.shape[0])
        den = np.zeros(pts.shape[0])
        wet = np.zeros(pts.shape[0])
        a = np.empty(pts.shape[0])
        b = np.empty(pts.shape[0])
        c = np.empty(pts.shape[0])
        s = sigma(self.kernel_id, self.dim, h)
        for S in shifts:
            q = pts + S
            start, rows = search.query_points(q, radius, P.x, xs)
            _gauge_sums(q, start, rows, P.x, P.p, P.m, P.rho, P.kind, n_rows, self.kernel_id, h,
                        s, fill_mode, a, b, c)
            num += a
            den += b
            wet += c
        return num, den, wet

    def sample(self, P, search, t: float, reduce=None, n_rows=None) -> dict[str, float]:
        """Every gauge's value. ``reduce`` sums partial sums over processes (default: none)
        and ``n_rows`` limits the sums to the rows this process owns (default: all rows).
        Summing owned rows only leaves out the periodic images (ghost rows): the gauge
        points are then also shifted by every periodic length, so that a gauge at a periodic
        face sees the rows across it."""
        reduce = reduce or (lambda a: a)
        periodic = getattr(search, "periodic", ())
        own = (P.n_local if n_rows is None else n_rows, periodic_shifts(periodic))
        # every row and its ghost images: the images are the rows within r_c of a periodic
        # face at the last build, moved up to skin/2 since, so they hold every row within
        # r_c - skin/2 of a point in the box; a wider gauge sums owned rows at shifted points
        every = (P.n, [np.zeros(3)])
        wide = search.rc - 0.5 * search.skin
        mode = (lambda radius: own) if n_rows is not None else \
            (lambda radius: own if periodic and radius > wide else every)
        out: dict[str, float] = {}
        xs = search.gather(P.x)
        if self.pressure:
            q = _wrap(self.points(t), periodic)
            nd = np.zeros(3 * len(self.pressure))
            for k, (g, qg) in enumerate(zip(self.pressure, q)):
                num, den, wet = self._sums(qg[None, :], g.radius, 0.5 * g.radius, False, P, search,
                                           xs, *mode(g.radius))
                nd[3 * k], nd[3 * k + 1], nd[3 * k + 2] = num[0], den[0], wet[0]
            nd = reduce(nd)
            for k, g in enumerate(self.pressure):
                # no fluid within the radius: the air's 0, not the wall rows' leftover pressure
                out[g.name] = float(nd[3 * k] / nd[3 * k + 1]) if nd[3 * k + 2] > 0 else 0.0
        fill = lambda pts: reduce(self._sums(_wrap(pts, periodic), 2.0 * self.h, self.h, True,
                                             P, search, xs, *mode(2.0 * self.h))[0])
        for g in self.level:
            out[g.name] = self.level_of(g, fill)
        return out

    def level_of(self, g: LevelGauge, fill) -> float:
        """The s on the gauge's line where fill(points) first falls below 1/2 (module docstring).

        Each call of ``fill`` is one neighbour query and one kernel sum (a collective under
        MPI), so the search makes few calls with many points: 4 here, against 31 of a
        bisection to the same interval, which cost a third of stokes-73.5's run at dx 0.5."""
        d = np.asarray(g.direction, dtype=float)
        d = d / np.linalg.norm(d)
        base = np.asarray(g.base, dtype=float)
        ns = max(int(g.length / (0.25 * self.h)) + 1, 2)
        s = np.linspace(0.0, g.length, ns)
        f = fill(base + s[:, None] * d)
        for split in range(LEVEL_SPLITS + 1):
            # the end of the first wet run (on a split interval: its one crossing)
            cross = np.nonzero((f[:-1] >= 0.5) & (f[1:] < 0.5))[0]
            if len(cross) == 0:  # only on the first line: a split interval keeps its crossing
                return float("nan") if f.max() < 0.5 else float(g.length)
            k = cross[0]
            if split == LEVEL_SPLITS:
                fa, fb = f[k], f[k + 1]
                return float(s[k] + (fa - 0.5) / (fa - fb) * (s[k + 1] - s[k]))
            fa, fb = f[k], f[k + 1]
            s = np.linspace(s[k], s[k + 1], LEVEL_PARTS + 1)
            f = fill(base + s[:, None] * d)
            f[0], f[-1] = fa, fb  # the ends as found: the crossing stays inside
