"""Transports of the coupling data: in-memory (one process) and mpi4py (process groups).

Both offer the same operations, called in the same order by both sides of the explicit
staggered scheme (coupling/coupled.py), so the MPI collectives always match:

- ``min_dt(dt_local) -> dt``: the agreed time step, min over every rank;
- ``motion(buf)``: interface node positions/velocities, structure -> every fluid rank
  (MPI: Bcast from the structure rank; buf is filled on the fluid ranks);
- ``forces(buf) -> total``: nodal forces, sum of the fluid ranks' parts, on the structure
  rank (MPI: Reduce(SUM) to the structure rank; the structure contributes zeros) and, for
  monitors (the load a scene samples), on every fluid rank too (Allreduce over the fluid
  ranks only: the fluid's last send of a run has no matching structure read);
- ``fluid_sum(arr)``: in-place sum over the fluid ranks (particle contact accelerations of a
  fluid replicated on several ranks, each rank computing the contact of its block of rows);
- ``fluid_gather(vec) -> (n_fluid, len)``: a small vector of every fluid rank, in rank order
  (contact counters; summed in rank order, the same bits on every rank);
- ``from_structure(obj) -> obj``: a small picklable object of the structure rank on every rank
  (MPI: bcast over every rank; the monitors of the structure a scene samples, Coupled.structure_values).

With a decomposed fluid (``mpiexec -n N``, N >= 3: N - 1 fluid ranks, each owning a
subdomain) the contact of each rank is that of its owned particle rows; the nodal forces are
partial sums that ``forces`` adds up.

Roles: :class:`InMemoryTransport` holds both roles in one process. :class:`MpiTransport`
splits COMM_WORLD into the fluid ranks and one structure rank (the last rank by default).
``make_transport()`` chooses by how the program was started (``mpiexec -n k`` with k >= 2
gives MPI).
"""
from __future__ import annotations

import numpy as np


class InMemoryTransport:
    """Both participants in this process: the mailboxes are plain arrays."""

    is_fluid = True
    is_structure = True
    fluid_rank = 0
    n_fluid = 1
    ranks = 1
    is_root = True

    def __init__(self):
        self._motion = None
        self._forces = None
        self._dts: list[float] = []
        self.bytes_sent = 0

    # structure side puts, fluid side takes (same process, called in that order)
    def setup(self, buf: np.ndarray, sender: bool = False) -> None:
        """Once at initialize: structure -> fluid (node masses)."""
        if sender:
            self._setup = buf.copy()
        else:
            buf[...] = self._setup

    def motion(self, buf: np.ndarray, sender: bool = False) -> None:
        if sender:
            self._motion = buf.copy()
            self.bytes_sent += buf.nbytes
        else:
            buf[...] = self._motion

    def forces(self, buf: np.ndarray, sender: bool = False):
        """Fluid (sender): store the forces, return the total (its own); structure: the total."""
        if sender:
            self._forces = buf.copy()
            self.bytes_sent += buf.nbytes
            return self._forces.copy()
        return self._forces.copy()

    def propose_dt(self, dt: float) -> None:
        self._dts.append(float(dt))

    def min_dt(self) -> float:
        """The min of the proposals of this round (every side proposes before either asks)."""
        if self._dts:
            self._agreed = min(self._dts)
            self._dts = []
        return self._agreed

    def fluid_sum(self, arr: np.ndarray) -> None:
        return None

    def fluid_gather(self, vec) -> np.ndarray:
        return np.asarray(vec, dtype=float).reshape(1, -1)

    def from_structure(self, obj):
        return obj


class MpiTransport:
    """COMM_WORLD split into fluid ranks [0, size - 1) and the structure rank size - 1. Needs
    size >= 2. (The structure is always the last rank: the runner records the series on rank
    0, a fluid rank; an option to put the structure elsewhere left rank 0's CSVs empty.)"""

    def __init__(self, comm=None):
        from mpi4py import MPI
        self.MPI = MPI
        self.comm = comm or MPI.COMM_WORLD
        size = self.comm.Get_size()
        if size < 2:
            raise ValueError("MpiTransport needs >= 2 ranks (fluid and structure); "
                             "run with one process for the in-memory transport")
        self.rank = self.comm.Get_rank()
        self.srank = size - 1
        self.is_structure = self.rank == self.srank
        self.is_fluid = not self.is_structure
        self.fluid_comm = self.comm.Split(0 if self.is_fluid else 1, self.rank)
        self.n_fluid = size - 1
        self.fluid_rank = self.fluid_comm.Get_rank() if self.is_fluid else -1
        self.ranks = size
        self.is_root = self.rank == 0
        self.bytes_sent = 0
        self._dt = None

    def setup(self, buf: np.ndarray, sender: bool = False) -> None:
        self.comm.Bcast(buf, root=self.srank)

    def motion(self, buf: np.ndarray, sender: bool = False) -> None:
        self.comm.Bcast(buf, root=self.srank)
        if sender:
            self.bytes_sent += buf.nbytes

    def forces(self, buf: np.ndarray, sender: bool = False):
        """Fluid ranks send their parts (sender=True); the structure receives the sum (Reduce;
        it contributes zeros). The fluid ranks get the total too (their monitors), summed
        among themselves, so that they never wait for the structure's next read."""
        if self.is_structure:
            part = np.zeros_like(buf)
            out = np.zeros_like(buf)
            self.comm.Reduce(part, out, op=self.MPI.SUM, root=self.srank)
            return out
        part = np.ascontiguousarray(buf)
        self.comm.Reduce(part, None, op=self.MPI.SUM, root=self.srank)
        self.bytes_sent += buf.nbytes
        if self.n_fluid == 1:
            return part.copy()
        total = np.empty_like(part)
        self.fluid_comm.Allreduce(part, total, op=self.MPI.SUM)
        return total

    def propose_dt(self, dt: float) -> None:
        self._dt = float(dt)

    def min_dt(self) -> float:
        dt = self.comm.allreduce(self._dt, op=self.MPI.MIN)
        self._dt = None
        return dt

    def fluid_sum(self, arr: np.ndarray) -> None:
        if self.is_fluid and self.n_fluid > 1:
            self.fluid_comm.Allreduce(self.MPI.IN_PLACE, arr, op=self.MPI.SUM)

    def fluid_gather(self, vec) -> np.ndarray:
        """(n_fluid, len) array of every fluid rank's vec (collective over the fluid ranks)."""
        v = np.ascontiguousarray(vec, dtype=float).ravel()
        if not (self.is_fluid and self.n_fluid > 1):
            return v.reshape(1, -1)
        out = np.empty((self.n_fluid, v.shape[0]))
        self.fluid_comm.Allgather(v, out)
        return out

    def from_structure(self, obj):
        """The structure rank's obj on every rank (collective over every rank; obj is ignored
        on the others)."""
        return self.comm.bcast(obj if self.is_structure else None, root=self.srank)


def make_transport():
    """MpiTransport when started by mpiexec with >= 2 ranks, else InMemoryTransport."""
    try:
        from mpi4py import MPI
        if MPI.COMM_WORLD.Get_size() >= 2:
            return MpiTransport()
    except ImportError:  # pragma: no cover
        pass
    return InMemoryTransport()
