"""A preCICE-shaped participant over a transport (coupling/transport.py).

The calls and their order (the same on every rank, so that MPI collectives match; a
preCICE transport could replace ours behind the same calls)::

    p = Participant("Structure" | "Fluid", transport, n_vertices, dim)
    p.initialize()                 # structure: writes initial Position/Velocity/Mass first
    while running:
        p.propose_time_step(limit) # this side's stable step
        dt = p.get_max_time_step_size()    # the agreed dt: min over every rank
        structure: F = p.read_data("Force"); solve(dt, F); p.write_data("Position", x); ...
        fluid:     x = p.read_data("Position"); solve(dt, x); p.write_data("Force", f)
        p.advance(dt)
    p.finalize()

Data on the interface mesh (one vertex per interface node, ids 0..n-1): the structure writes
"Position", "Velocity" (n, 3) at the end of its window (explicit staggered, structure first);
the fluid writes "Force" (n, 3) [N], its part of the nodal contact forces (conservative
mapping: the nodal forces are the exact reactions of the particle forces), and "Stiffness"
(n, 12): the lumped contact stiffness K of each node [N/m] (row-major 3 x 3) and the rate
H = sum k u u.v_i [N/s] at which its particles' motion changes the contact force (the
sub-cycled structure updates the contact force with both between fluid steps); both travel
in one message. A read returns
the partner's latest write: the exchange happens in the writer's ``advance`` and the
reader's first ``read_data`` of the window. The fluid's ``advance`` returns the total
(all fluid ranks' parts summed) of what the fluid wrote.

A side that stops (StabilityError) calls ``signal_failure()`` and then ``advance``: each message
carries one extra row, a failure flag, so the partner reads ``partner_failed`` instead of
waiting for a message that never comes (coupling/coupled.py stops both sides together).
"""
from __future__ import annotations

import numpy as np


class Participant:
    def __init__(self, name: str, transport, n_vertices: int, dim: int = 3):
        if name not in ("Fluid", "Structure"):
            raise ValueError(f"participant name {name!r}; allowed: 'Fluid' or 'Structure'")
        self.name = name
        self.tr = transport
        self.n = int(n_vertices)
        # motion message: positions, velocities (n, 3) each, packed; row n: the failure flag
        # (positions' row) and the structure's next step limit (velocities' row)
        self._motion = np.zeros((2, self.n + 1, 3))
        # force message: Force (n, 3) and Stiffness (n, 12), packed; row n: failure flag
        self._force = np.zeros((self.n + 1, 15))
        self._force_in = np.zeros((self.n + 1, 15))
        self._fresh_motion = False
        self._fresh_force = False
        self.mass = None
        self.windows = 0
        self.initialized = False

    # -- lifecycle ------------------------------------------------------------------------
    def initialize(self, mass: np.ndarray | None = None) -> None:
        """Exchange the initial interface: node masses (for the contact bound) and the
        Position/Velocity written before this call (structure) -> fluid."""
        m = np.zeros((1, self.n, 3))
        if self.name == "Structure":
            m[0, :, 0] = mass
        self._send_or_recv_motion(m, self.name == "Structure")
        self.mass = m[0, :, 0].copy()
        self._exchange_motion(self.name == "Structure")
        self._fresh_motion = False  # the initial motion is read now; each window brings new
        self.initialized = True

    def initial_data(self, name: str) -> np.ndarray:
        """Fluid: the Position/Velocity/Mass exchanged by initialize()."""
        if name == "Mass":
            return self.mass
        return self._motion[0 if name == "Position" else 1, :self.n]

    def finalize(self) -> None:
        """End of the run. If the structure has not yet taken the fluid's last forces (it
        takes them at the end of each window, coupling/coupled.py), it takes them now: on MPI
        they are a collective reduction, and the fluid ranks wait in it until the structure
        joins."""
        if self.initialized and self.name == "Structure" and not self._fresh_force:
            self._force_in = self.tr.forces(self._force_in, sender=False)
            self._fresh_force = True
        self.initialized = False

    # -- time step ------------------------------------------------------------------------
    def propose_time_step(self, dt_local: float) -> None:
        self.tr.propose_dt(dt_local)

    def get_max_time_step_size(self) -> float:
        return self.tr.min_dt()

    # -- data -----------------------------------------------------------------------------
    def write_data(self, name: str, values: np.ndarray) -> None:
        v = np.asarray(values, dtype=float)
        if name == "Position" and self.name == "Structure":
            self._motion[0, :self.n, :v.shape[1]] = v
        elif name == "Velocity" and self.name == "Structure":
            self._motion[1, :self.n, :v.shape[1]] = v
        elif name == "Force" and self.name == "Fluid":
            self._force[:self.n, :v.shape[1]] = v
        elif name == "Stiffness" and self.name == "Fluid":
            self._force[:self.n, 3:15] = v.reshape(self.n, 12)
        else:
            raise ValueError(f"participant {self.name} cannot write {name!r}")

    def read_data(self, name: str) -> np.ndarray:
        if self.name == "Fluid" and name in ("Position", "Velocity"):
            if not self._fresh_motion:
                self._exchange_motion(False)
            return self._motion[0 if name == "Position" else 1, :self.n]
        if self.name == "Structure" and name in ("Force", "Stiffness"):
            if not self._fresh_force:
                self._force_in = self.tr.forces(self._force_in, sender=False)
                self._fresh_force = True
            f = self._force_in[:self.n]
            return f[:, :3] if name == "Force" else f[:, 3:15]
        if name == "Mass":
            return self.mass
        raise ValueError(f"participant {self.name} cannot read {name!r}")

    def advance(self, dt: float):
        """End of the window: send what this side wrote. Fluid: returns the total (n, 15)
        over the fluid ranks of Force and Stiffness (None for the structure)."""
        self.windows += 1
        if self.name == "Structure":
            self._exchange_motion(True)
            self._fresh_force = False
            return None
        self._fresh_motion = False
        return self._total(self.tr.forces(self._force, sender=True))

    # -- the structure's step limit --------------------------------------------------------
    def write_limit(self, dt: float) -> None:
        """Structure: its next step limit, sent with the motion (``advance``, ``initialize``)."""
        self._motion[1, self.n, 0] = dt

    def partner_limit(self) -> float:
        """Fluid: the structure's step limit its last motion message carried (the fluid ranks
        estimate the next step with it, as one process does: alone, a fluid rank's estimate
        was 70-100 x the step taken with subcycle = false; review helper)."""
        return float(self._motion[1, self.n, 0])

    # -- failure --------------------------------------------------------------------------
    def signal_failure(self) -> None:
        """This side stops: the next message it sends (``advance``) carries the flag."""
        if self.name == "Structure":
            self._motion[0, self.n, 0] = 1.0
        else:
            self._force[self.n, 0] = 1.0

    @property
    def partner_failed(self) -> bool:
        """The partner's last message said it stopped (read after ``read_data``)."""
        if self.name == "Fluid":
            return bool(self._motion[0, self.n, 0] > 0)
        return bool(self._force_in[self.n, 0] > 0)

    def _total(self, buf):
        return None if buf is None else np.asarray(buf)[:self.n]

    # -- internals ------------------------------------------------------------------------
    def _send_or_recv_motion(self, buf, sender):
        self.tr.setup(buf, sender=sender)

    def _exchange_motion(self, sender: bool) -> None:
        self.tr.motion(self._motion, sender=sender)
        if not sender:
            self._fresh_motion = True

    def initial_forces(self) -> None:
        """Fluid: send the forces of the start (t = 0) so that the structure's first window
        has them; structure: receive them (read_data('Force') then returns them)."""
        if self.name == "Fluid":
            return self._total(self.tr.forces(self._force, sender=True))
        self._force_in = self.tr.forces(self._force_in, sender=False)
        self._fresh_force = True
        return None
