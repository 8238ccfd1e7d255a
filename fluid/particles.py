"""Particle state as a structure of arrays.

Every per-particle array lives in :class:`Particles`. Rows ``[0, n_local)`` are the particles
this process owns; rows ``[n_local, n_local + n_ghost)`` are ghost copies (periodic images now,
MPI halo copies later) whose source row and position shift are in ``ghost_src``/``ghost_shift``.
Positions and velocities always have three components; a 2D scene keeps z = 0 (its vertical
axis is y) so that one set of arrays serves both (the solver refuses a 2D state with z != 0:
the 2D copies of the pair loops leave the third component out, fluid/symmetric.py).
"""
from __future__ import annotations

from enum import IntEnum

import numpy as np


class Kind(IntEnum):
    """Particle kinds (the ``kind`` array)."""

    FLUID = 0     #: moves by the momentum equation
    BOUNDARY = 1  #: wall particle: takes part in the sums, moves as prescribed
    GAUGE = 2     #: measuring point: no force, not in SPH sums (gauges.py)


#: per-particle arrays and their (dtype, trailing shape)
FIELDS = {
    "gid": (np.int64, ()),      # global id, stable across reordering and ranks
    "kind": (np.int8, ()),
    "group": (np.int16, ()),    # boundary motion group (-1: fixed / fluid)
    "x": (np.float64, (3,)),    # position [m]
    "v": (np.float64, (3,)),    # velocity [m/s]
    "x0": (np.float64, (3,)),   # label (initial) position [m]
    "m": (np.float64, ()),      # mass [kg] (per metre in 2D)
    "rho": (np.float64, ()),    # density [kg/m^3]
    "p": (np.float64, ()),      # pressure [Pa]
    "c": (np.float64, ()),      # speed of sound [m/s]
    "drho": (np.float64, ()),   # D rho / Dt [kg/m^3/s]
    "a": (np.float64, (3,)),    # Dv/Dt [m/s^2]
}
#: arrays a step does not change: only set-up, a reordering of the rows (permute_local, a
#: migration between ranks) or load_state changes them, and each of those bumps
#: Particles.layout (the solver's last-good copy takes them only then)
CONSTANT_FIELDS = ("gid", "kind", "group", "x0", "m")
#: arrays allocated only when the scene asks for the physics that needs them
OPTIONAL_FIELDS = {
    "dx_xsph": (np.float64, (3,)),  # XSPH velocity correction, eq. (4) [m/s]
}


class Particles:
    """All particle arrays of one process, local rows first, then ghosts."""

    def __init__(self, n: int, capacity: int | None = None, xsph: bool = False):
        self.capacity = max(int(capacity or 0), n)
        self.n_local = n
        self.n_ghost = 0
        self.names = list(FIELDS) + ([k for k in OPTIONAL_FIELDS] if xsph else [])
        spec = dict(FIELDS, **OPTIONAL_FIELDS)
        for name in self.names:
            dtype, shape = spec[name]
            setattr(self, name, np.zeros((self.capacity,) + shape, dtype=dtype))
        self.group[:] = -1
        #: bumped whenever the local rows are reordered, exchanged or reloaded (CONSTANT_FIELDS)
        self.layout = 0
        self.ghost_src = np.zeros(0, dtype=np.int64)
        self.ghost_shift = np.zeros((0, 3))

    def add_field(self, name: str) -> None:
        """Allocate one of OPTIONAL_FIELDS (zeros) if it is not there yet."""
        if name in self.names:
            return
        dtype, shape = OPTIONAL_FIELDS[name]
        setattr(self, name, np.zeros((self.capacity,) + shape, dtype=dtype))
        self.names.append(name)

    @property
    def n(self) -> int:
        """Local plus ghost rows in use."""
        return self.n_local + self.n_ghost

    def arrays(self):
        return {name: getattr(self, name) for name in self.names}

    def reserve(self, capacity: int) -> None:
        """Grow every array to at least ``capacity`` rows, keeping the rows in use."""
        if capacity <= self.capacity:
            return
        capacity = int(capacity * 1.25) + 16
        for name, arr in self.arrays().items():
            new = np.zeros((capacity,) + arr.shape[1:], dtype=arr.dtype)
            new[: self.n] = arr[: self.n]
            setattr(self, name, new)
        self.capacity = capacity

    def permute_local(self, order: np.ndarray) -> None:
        """Reorder the local rows by ``order`` (a permutation of range(n_local)); drops ghosts."""
        n = self.n_local
        for name, arr in self.arrays().items():
            arr[:n] = arr[:n][order]
        self.n_ghost = 0
        self.layout += 1

    def fluid_volume(self) -> float:
        """Sum of m / rho over the local fluid rows [m^3; m^2, per metre, in 2D]."""
        n = self.n_local
        f = self.kind[:n] == Kind.FLUID
        return float(np.sum(self.m[:n][f] / self.rho[:n][f]))

    def state(self, prefix: str = "p_") -> dict[str, np.ndarray]:
        """Copies of the local rows of every array (restart files)."""
        n = self.n_local
        return {prefix + name: arr[:n].copy() for name, arr in self.arrays().items()}

    def load_state(self, state: dict[str, np.ndarray], prefix: str = "p_") -> None:
        n = len(state[prefix + "gid"])
        self.reserve(n)
        self.n_local, self.n_ghost = n, 0
        for name in self.names:
            getattr(self, name)[:n] = state[prefix + name]
        self.layout += 1
