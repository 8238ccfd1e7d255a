"""Walls made of boundary particles: fixed, or moved on a prescribed path.

A wall is a group of boundary rows (``Particles.group``). A moving group has a motion object
with one method,

    motion.evaluate(t, x0, x_out, v_out)

that writes positions and velocities at time t of the group's particles from their label
positions x0 (n, 3). The wave maker gives the floor the Lagrangian displacement of the
undisturbed wave this way; :class:`Translation` below covers a wall moved as a whole.
Fixed groups are never touched after the start.
"""
from __future__ import annotations

import math
from typing import Callable, Protocol

import numpy as np
from numba import njit


class Motion(Protocol):
    def evaluate(self, t: float, x0: np.ndarray, x_out: np.ndarray, v_out: np.ndarray) -> None:
        ...


class Translation:
    """Rigid translation: x = x0 + d(t), v = d'(t); d and d' return 3-vectors."""

    def __init__(self, d: Callable[[float], np.ndarray], d_dot: Callable[[float], np.ndarray]):
        self.d, self.d_dot = d, d_dot

    def evaluate(self, t, x0, x_out, v_out):
        d, u = np.asarray(self.d(t), dtype=float), np.asarray(self.d_dot(t), dtype=float)
        if d.shape != (3,) or u.shape != (3,):
            raise ValueError(f"Translation at t = {t!r}: d(t) has shape {d.shape} and d_dot(t) {u.shape}; "
                             f"allowed: 3-vectors (x, y, z) [m] and [m/s]")
        _translate(x0, d, u, x_out, v_out)


class Walls:
    """Prescribed motions of boundary groups; rows are found again after every resort."""

    def __init__(self):
        self.motions: dict[int, Motion] = {}
        self._rows: dict[int, np.ndarray] = {}
        self._buf: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self._x0: dict[int, np.ndarray] = {}
        #: (axis, lo, hi) of periodic axes (set by the solver): a moving row stays on the
        #: periodic branch of the last list build, so it never jumps by a period between builds
        self.periodic: tuple = ()
        #: set by a 2D solver: a motion must keep z = 0 (a scalar d(t) moved the walls off the plane)
        self.planar = False

    def add(self, group: int, motion: Motion) -> None:
        if group < 0:
            raise ValueError(f"wall group must be >= 0, got {group!r}")
        self.motions[int(group)] = motion

    def reindex(self, P) -> None:
        """Find each moving group's local rows (after the neighbour search sorted them)."""
        g = P.group[: P.n_local]
        for grp in self.motions:
            rows = np.nonzero(g == grp)[0]
            self._rows[grp] = rows
            self._x0[grp] = P.x0[rows]  # labels in the new row order, copied once per build
            if grp not in self._buf or self._buf[grp][0].shape[0] != rows.shape[0]:
                self._buf[grp] = (np.empty((rows.shape[0], 3)), np.empty((rows.shape[0], 3)))

    def move(self, P, t: float) -> None:
        """Set positions and velocities of every moving group at time t."""
        for grp, motion in self.motions.items():
            rows = self._rows[grp]
            xb, vb = self._buf[grp]
            motion.evaluate(t, self._x0[grp], xb, vb)
            # a motion's bad output named by its group, not by a particle's instability later
            bad = _bad_motion(xb, vb, self.planar)
            if bad == 1:
                raise ValueError(f"wall group {grp}: its motion gave a non-finite position or velocity "
                                 f"at t = {t!r}; allowed: finite values")
            if bad == 2:
                raise ValueError(f"wall group {grp}: its motion moves rows off the plane of a 2D scene at "
                                 f"t = {t!r} (largest |z| {float(np.abs(xb[:, 2]).max()):.3g} m, |v_z| "
                                 f"{float(np.abs(vb[:, 2]).max()):.3g} m/s); allowed: z = 0, v_z = 0")
            for a, lo, hi in self.periodic:
                _same_branch(P.x, rows, xb, a, hi - lo)
            _scatter(P.x, P.v, rows, xb, vb)


@njit(cache=True)
def _bad_motion(xb, vb, planar):
    """0 when every row of a motion's output is finite (and, ``planar``, at z = 0, v_z = 0), 1
    for a non-finite value, 2 for a row off the plane (one scan, no temporary arrays)."""
    off = False
    for k in range(xb.shape[0]):
        for d in range(3):
            if not (math.isfinite(xb[k, d]) and math.isfinite(vb[k, d])):
                return 1
        if planar and (xb[k, 2] != 0.0 or vb[k, 2] != 0.0):
            off = True
    return 2 if off else 0


@njit(cache=True)
def _translate(x0, d, u, x_out, v_out):
    """x_out = x0 + d, v_out = u row by row (numpy's broadcast add allocated its iteration
    buffer, 12 kB, every step)."""
    for k in range(x0.shape[0]):
        for i in range(3):
            x_out[k, i] = x0[k, i] + d[i]
            v_out[k, i] = u[i]


@njit(cache=True)
def _scatter(x, v, rows, xb, vb):
    """x[rows] = xb, v[rows] = vb in place (the fancy-index assignment allocated 24 bytes a row
    every step)."""
    for k in range(rows.shape[0]):
        for d in range(3):
            x[rows[k], d] = xb[k, d]
            v[rows[k], d] = vb[k, d]


@njit(cache=True)
def _same_branch(x, rows, xb, a, L):
    """xb[k, a] moved by whole periods L onto the branch of x[rows[k], a] (in place, no
    temporary arrays in the step)."""
    for k in range(rows.shape[0]):
        xb[k, a] += L * round((x[rows[k], a] - xb[k, a]) / L)
