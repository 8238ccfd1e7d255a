"""The fluid solver spread over MPI ranks: decomposition, halos, migration, global reductions.

:class:`ParallelSolver` is a :class:`FluidSolver` whose neighbour search
(:class:`ParallelSearch`) also

1. migrates rows to the rank whose box holds them (decomposition.py), and rebalances the boxes
   by particle count when the imbalance passes the threshold (default 10 %);
2. makes ghost rows of the rows of neighbouring ranks within r_c = 2h + skin of this rank's
   box (halo.py), next to the periodic self images, so that the kernels of forces.py run
   unchanged over local + ghost rows;
3. refreshes every ghost row in each stage of the step (non-blocking point-to-point), and
   computes the interior rows (whose lists hold local rows only: ``n_interior``, first in
   row order) while the messages travel, the rows next to the halo after the wait;
4. runs the symmetric half-list pair loops of symmetric.py, as a serial FluidSolver does: each
   pair of local rows once, a pair with a ghost row from the local side; results agree with
   any other rank count to round-off. With ``canonical`` (``python -m cases run --canonical``,
   or FLUID_CANONICAL=1 in the environment) it sorts each full Verlet list by the global id of
   the neighbours instead and runs the row-by-row loops of forces.py: every sum then adds the
   same terms in the same order whatever the rank count or row order, so 1, 2 or N ranks give
   the same trajectories bit for bit (about 1.5 x the time per step);
5. handles a rank that owns no row (empty lists; it still joins every collective).

Everything global is reduced: the time step (min), the list rebuild decision (or, with the
largest speed), the stability guard (a failure on any rank stops every rank with the message
of the lowest failing rank), the kinetic energy, momentum, mass and particle count (sum), and
the gauges (numerator and denominator of the pressure average, and the level gauge's fill,
summed over the local rows of every rank).

Restart states are gathered on rank 0 in global-id order (the same keys as a serial state),
so a state saved with N ranks loads with any other rank count; :meth:`ParallelSolver.load_state`
takes the full state on every rank and keeps a share, the next list build migrates the rows.

Per step: 2 halo refreshes (one message per neighbour rank each) and 4 small allreduces
(speed, rebuild flag, time step, guard); a list build adds two all-to-alls (the migration's
counts and rows) and an allgather for the halo plan. See docs/parallel.md for the scaling model.
"""
from __future__ import annotations

import contextlib
import sys
import time
import traceback

import numpy as np
from numba import njit, prange

from .decomposition import Decomposition
from .halo import Halo, migrate
from .kernels import SUPPORT
from .neighbours import NeighbourSearch
from .particles import Kind, Particles
from .solver import FluidSolver, StabilityError

FLUID = int(Kind.FLUID)


def canonical_default() -> bool:
    """True when FLUID_CANONICAL=1 asks every distributed solver for rank-count independent
    bits (``python -m cases run --canonical`` sets it)."""
    import os
    return os.environ.get("FLUID_CANONICAL", "0").strip() == "1"


@contextlib.contextmanager
def canonical_sums():
    """Within: canonical_default() is True (a continuation of a canonical run builds its
    solvers canonical, as the saved run's); the environment as it was afterwards."""
    import os
    old = os.environ.get("FLUID_CANONICAL")
    os.environ["FLUID_CANONICAL"] = "1"
    try:
        yield
    finally:
        if old is None:
            del os.environ["FLUID_CANONICAL"]
        else:
            os.environ["FLUID_CANONICAL"] = old


def default_comm():
    """COMM_WORLD when this process runs under mpiexec with more than one rank, else None."""
    import os
    launched = any(int(os.environ.get(k, "1") or 1) > 1
                   for k in ("PMI_SIZE", "OMPI_COMM_WORLD_SIZE", "MPI_LOCALNRANKS", "SLURM_NTASKS"))
    if "mpi4py.MPI" not in sys.modules and not launched:
        return None  # a plain serial run: do not start MPI for nothing
    try:
        from mpi4py import MPI
    except ImportError:  # pragma: no cover
        return None
    return MPI.COMM_WORLD if MPI.COMM_WORLD.size > 1 else None


@contextlib.contextmanager
def abort_on_error(comm=None):
    """Any exception on this rank: print it with the rank, then MPI_Abort every rank (no hang).

    SystemExit passes (a clean exit code of the command line, taken by every rank alike)."""
    if comm is None:
        from mpi4py import MPI
        comm = MPI.COMM_WORLD
    try:
        yield
    except SystemExit:
        raise
    except BaseException as exc:  # noqa: BLE001 - every error must end every rank
        tb = "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))
        sys.stderr.write(f"rank {comm.rank} of {comm.size} failed: {type(exc).__name__}: {exc}\n{tb}"
                         f"rank {comm.rank}: aborting all {comm.size} ranks\n")
        sys.stderr.flush()
        comm.Abort(1)


@njit(cache=True, parallel=True)
def sort_lists_by_gid(nbr_start, nbr, gid, n):
    """Order each Verlet list nbr[nbr_start[i]:nbr_start[i+1]] by the neighbours' global ids."""
    for i in prange(n):
        a = nbr_start[i]
        b = nbr_start[i + 1]
        if b - a < 2:
            continue
        seg = nbr[a:b].copy()
        keys = np.empty(b - a, dtype=np.int64)
        for k in range(b - a):
            keys[k] = gid[seg[k]]
        order = np.argsort(keys)
        for k in range(b - a):
            nbr[a + k] = seg[order[k]]


@njit(cache=True)
def _interior_flags(x, n, lo, hi, rc, dim, out):
    """out[i]: row i lies farther than rc from every face of the box [lo, hi] (infinite
    faces never count); returns the number of such rows."""
    k = 0
    for i in range(n):
        ok = True
        for d in range(dim):
            if x[i, d] - lo[d] <= rc or hi[d] - x[i, d] <= rc:
                ok = False
                break
        out[i] = ok
        k += ok
    return k


def take_share(P: Particles, rank: int, size: int) -> Particles:
    """A new Particles with the local rows i of P where i % size == rank (a first, unbalanced
    share; the first list build migrates rows to their owners)."""
    rows = np.arange(rank, P.n_local, size)
    Q = Particles(rows.shape[0], xsph="dx_xsph" in P.names)
    for name in Q.names:
        getattr(Q, name)[: rows.shape[0]] = getattr(P, name)[rows]
    return Q


#: load of a wall row relative to a fluid row in the balance: a wall row has no momentum
#: stage and lists its fluid neighbours only (3D dam break: 6 list entries against 117 of a
#: fluid row; 80 % of the wall rows list none). 3D dam break, 311,664 particles, 2 ranks: the
#: busier rank's compute time over the other's, weight 0.4 / 0.2 / 0.1: 1.24-1.25 / 1.14-1.15 /
#: 1.04 (0.03-0.1 give the same cut); docs/parallel.md. (0.4 was right while wall rows listed
#: their wall neighbours too.)
BOUNDARY_WEIGHT = 0.1


class ParallelSearch(NeighbourSearch):
    """NeighbourSearch with migration, rebalancing and halo ghost rows (module docstring)."""

    #: refreshes are collective: every rank calls them, ghosts or not
    collective = True

    def __init__(self, support, skin, periodic, comm, decomp: Decomposition, dim: int,
                 canonical: bool = True, boundary_weight: float = BOUNDARY_WEIGHT):
        super().__init__(support, skin, periodic)
        self.boundary_weight = float(boundary_weight)
        self.comm, self.decomp, self.dim = comm, decomp, dim
        self.halo = Halo(comm, dim, self.periodic)
        self.canonical = canonical
        self.decomposed = False  # cuts made from the particles at the first build
        self.rebalances = 0
        self.migrated = 0        # rows sent away, all builds (the first: from the initial share)
        self.migrated_later = 0  # rows sent away after the first build
        self.imbalance = 0.0
        self.t_build = 0.0
        self.split_interior = False  # interior rows first (the solver overlaps the exchange)
        self.n_interior = 0

    def needs_rebuild(self, P, margin: float = 0.0) -> bool:
        from mpi4py import MPI
        local = super().needs_rebuild(P, margin)
        return bool(self.comm.allreduce(local, op=MPI.LOR))

    def _wrapped(self, P) -> np.ndarray:
        """Local positions wrapped into the periodic axes as build() will wrap them."""
        x = P.x[: P.n_local].copy()
        for a, lo, hi in self.periodic:
            xa = x[:, a]
            np.subtract(xa, lo, out=xa)
            np.mod(xa, hi - lo, out=xa)
            np.add(xa, lo, out=xa)
            x[:, a] = xa
        return x

    def build(self, P, sort: bool = True) -> None:
        t0 = time.perf_counter()
        comm = self.comm
        if comm.size > 1:
            xw = self._wrapped(P)
            if not self.decomposed:
                self.decomp.compute_mpi(comm, xw, self._weights(P))
                self.decomposed = True
            moved = migrate(comm, P, self.decomp, self.decomp.owner(xw))
            self.migrated += moved
            if self.builds > 0:
                self.migrated_later += moved
            loads = comm.allgather(float(self._weights(P).sum()))
            self.imbalance = Decomposition.imbalance(loads)
            if self.decomp.needs_rebalance(loads):
                xw = self._wrapped(P)
                self.decomp.compute_mpi(comm, xw, self._weights(P))
                self.migrated += migrate(comm, P, self.decomp, self.decomp.owner(xw))
                self.rebalances += 1
                self.imbalance = Decomposition.imbalance(comm.allgather(float(self._weights(P).sum())))
        if P.n_local == 0:
            self._build_empty(P)
        else:
            super().build(P, sort)   # wrap, sort by cell, _make_ghosts (below), lists
        if self.canonical:
            sort_lists_by_gid(self.nbr_start, self.nbr, P.gid, P.n_local)
        self._gid = P.gid
        self.t_build += time.perf_counter() - t0

    def query_points(self, q, radius, x, xs=None):
        """NeighbourSearch.query_points with each point's rows in global-id order when
        canonical: a gauge's sum then adds the same terms in the same order on any rank count
        (the cell order of the rows depends on each rank's grid)."""
        start, rows = super().query_points(q, radius, x, xs)
        if self.canonical and rows.shape[0]:
            sort_lists_by_gid(start, rows, self._gid, start.shape[0] - 1)
        return start, rows

    def _build_empty(self, P) -> None:
        """A rank that owns no row (a subdomain with no water yet): it still takes part in the
        halo plan (collective; it may receive copies), with empty lists and a one-cell grid
        that holds no row (the gauges' point queries then find nothing here)."""
        self._make_ghosts(P)
        self.nbr_start = np.zeros(1, dtype=np.int64)
        self.nbr = np.zeros(0, dtype=np.int32)
        self.half_start = np.zeros(1, dtype=np.int64)
        self.half_nbr = np.zeros(0, dtype=np.int32)
        cell = max(self.rc, 1e-12)
        self.grid = (np.zeros(3), 1.0 / cell, np.ones(3, dtype=np.int64), cell,
                     np.zeros(2, dtype=np.int64), np.zeros(0, dtype=np.int64))
        self.x_build = np.zeros((0, 3))
        self.n_interior = 0
        self.builds += 1

    def _weights(self, P) -> np.ndarray:
        """Load of each local row: 1 for fluid, boundary_weight for walls (BOUNDARY_WEIGHT)."""
        return np.where(P.kind[: P.n_local] == FLUID, 1.0, self.boundary_weight)

    def _make_ghosts(self, P) -> None:
        if self.split_interior:
            self._interior_first(P)
        else:
            self.n_interior = 0
        self.halo.build(P, self.decomp, self.rc)

    def _interior_first(self, P) -> None:
        """Reorder the local rows (cell order kept within each part): first the rows farther
        than r_c from every finite face of this rank's box, then the others. The first
        ``n_interior`` rows have only local rows in their lists until the next build (a halo
        or periodic copy lies outside the box), so they can be computed while the halo
        messages travel. Row order does not change any sum (lists sorted by gid)."""
        n = P.n_local
        flag = np.empty(n, dtype=np.bool_)
        box = self.decomp.boxes[self.comm.rank]
        k = _interior_flags(P.x, n, box[0], box[1], self.rc, self.dim, flag)
        if 0 < k < n:
            P.permute_local(np.concatenate([np.nonzero(flag)[0], np.nonzero(~flag)[0]]))
        self.n_interior = k

    def refresh(self, P, positions: bool = True, arrays=None) -> None:
        self.halo.refresh(P, positions=positions, arrays=arrays)

    def refresh_start(self, P, positions: bool = True, arrays=None):
        """Post the halo refresh (Halo.start); rows [0, n_interior) need nothing of it."""
        return self.halo.start(P, positions, arrays)

    def refresh_finish(self, handle) -> None:
        self.halo.finish(handle)


class ParallelSolver(FluidSolver):
    """FluidSolver over the ranks of ``comm`` (module docstring).

    Parameters (besides FluidSolver's)
    ----------
    comm : the fluid ranks' communicator (default COMM_WORLD)
    method : "rcb" (recursive coordinate bisection, default) or "slabs" (longest axis)
    threshold : rebalance when max/mean particle count - 1 passes it (default 0.1)
    decomposition : a ready Decomposition (e.g. given cuts) instead of cuts from the particles
    replicated : P holds every particle on every rank (a scene built on each rank); each rank
        keeps a share and the first list build migrates rows to their owners
    canonical : sort full Verlet lists by global id and sum row by row (forces.py): results
        independent of the rank count bit for bit; default False (symmetric.py's half lists,
        about 1.5 x faster), or True when the environment sets FLUID_CANONICAL=1
    boundary_weight : load of a wall row relative to a fluid row in the balance
    overlap : compute the interior rows (ParallelSearch.n_interior: lists of local rows only)
        while the halo messages travel, the other rows after the wait (needs the row-range
        kernels of forces.py; off otherwise). Results are the same bits either way.
    """

    distributed = True

    def __init__(self, cfg, P, walls=None, gauges=None, comm=None, method: str = "rcb",
                 threshold: float = 0.1, decomposition: Decomposition | None = None,
                 replicated: bool = False, canonical: bool | None = None, overlap: bool = True,
                 boundary_weight: float = BOUNDARY_WEIGHT):
        from mpi4py import MPI
        self.boundary_weight = float(boundary_weight)
        self.comm = comm if comm is not None else MPI.COMM_WORLD
        self._MPI = MPI
        self.ranks = self.comm.size
        self.rank = self.comm.rank
        self.canonical = canonical_default() if canonical is None else bool(canonical)
        self.symmetric = not self.canonical  # half lists sum in visiting order (symmetric.py)
        self.overlap = bool(overlap)
        self.decomp = decomposition or Decomposition(self.ranks, cfg.dim, method, cfg.periodic, threshold)
        if self.decomp.nranks != self.ranks:
            raise ValueError(f"decomposition for {self.decomp.nranks} ranks on {self.ranks} ranks")
        self._decomp_given = decomposition is not None
        self.t_reduce = 0.0
        if replicated:
            P = take_share(P, self.rank, self.ranks)
        super().__init__(cfg, P, walls, gauges, allreduce_min=self._allreduce_min)

    @classmethod
    def from_serial(cls, solver: FluidSolver, comm=None, **kw) -> "ParallelSolver":
        """The distributed twin of a serial solver built (identically) on every rank."""
        new = cls(solver.cfg, solver.P, solver.walls, solver.gauges, comm=comm, replicated=True, **kw)
        for hook in solver.force_hooks:
            new.add_force_hook(hook)
        return new

    def _make_search(self):
        s = ParallelSearch(SUPPORT * self.h, self.cfg.skin * self.h, self.cfg.periodic, self.comm,
                           self.decomp, self.cfg.dim, self.canonical, self.boundary_weight)
        s.decomposed = self._decomp_given
        s.split_interior = self.overlap
        s.half = self.symmetric
        return s

    # -- stages with the halo exchange overlapped (FluidSolver's row-range pieces) ------------
    def _continuity(self) -> None:
        """Stage 3: post the (x, v, rho) refresh, the rates of the interior rows, wait, the
        rates of the rows next to the halo (docs/parallel.md, "Overlap")."""
        if not self.overlap:
            return super()._continuity()
        P, S = self.P, self.search
        n, k = P.n_local, S.n_interior
        handle = S.refresh_start(P, positions=True, arrays=("v", "rho"))
        self._start_rates()
        self._volumes(0, n)
        self._rates(0, k)
        S.refresh_finish(handle)
        self._volumes(n, P.n)
        self._rates(k, n)
        self._finish_rates()
        self._xsph()

    def _momentum(self) -> None:
        """Stage 4: post the rho refresh; EOS of the local rows and Dv/Dt of the interior rows;
        wait; EOS of the ghost rows and Dv/Dt of the rows next to the halo."""
        if not self.overlap:
            return super()._momentum()
        P, S = self.P, self.search
        n, k = P.n_local, S.n_interior
        handle = S.refresh_start(P, positions=False, arrays=("rho",))
        self._start_accelerations()
        self._pressures(0, n)
        self._accelerations(0, k)
        S.refresh_finish(handle)
        self._pressures(n, P.n)
        self._accelerations(k, n)
        self._finish_accelerations()

    # -- reductions -----------------------------------------------------------------------
    def _reduce(self, value, op):
        t0 = time.perf_counter()
        out = self.comm.allreduce(value, op=op)
        self.t_reduce += time.perf_counter() - t0
        return out

    def _allreduce_min(self, value):
        return self._reduce(value, self._MPI.MIN)

    def allreduce_sum(self, value):
        return self._reduce(value, self._MPI.SUM)

    def _max_v2(self) -> float:
        return self._reduce(super()._max_v2(), self._MPI.MAX)

    def _max_motion(self) -> np.ndarray:
        t0 = time.perf_counter()
        out = np.empty(3)
        self.comm.Allreduce(super()._max_motion(), out, op=self._MPI.MAX)
        self.t_reduce += time.perf_counter() - t0
        return out

    def _guard(self) -> None:
        msg = None
        try:
            super()._guard()
        except StabilityError as exc:
            msg = str(exc)
        first = self._reduce(self.rank if msg is not None else self.ranks, self._MPI.MIN)
        if first < self.ranks:
            msg = self.comm.bcast(msg, root=first)
            raise StabilityError(msg + (f" (rank {first})" if self.ranks > 1 else ""))

    def kinetic_energy(self) -> float:
        return float(self._reduce(super().kinetic_energy(), self._MPI.SUM))

    def momentum(self) -> np.ndarray:
        return np.asarray(self._reduce(super().momentum(), self._MPI.SUM))

    def fluid_volume(self) -> float:
        return float(self._reduce(super().fluid_volume(), self._MPI.SUM))

    def mass(self) -> float:
        """Total mass of the fluid rows [kg] (per metre in 2D)."""
        P = self.P
        n = P.n_local
        return float(self._reduce(float(P.m[:n][P.kind[:n] == Kind.FLUID].sum()), self._MPI.SUM))

    @property
    def n_particles(self) -> int:
        return int(self._reduce(self.P.n_local, self._MPI.SUM))

    def stats(self) -> dict:
        """This rank's counters: rows, halo copies, messages, seconds in communication."""
        H = self.search.halo
        return {"rank": self.rank, "n_local": self.P.n_local, "n_halo": H.n_halo, "n_self_images": H.n_self,
                "neighbour_ranks": len(H.neighbours), "halo_messages": H.messages,
                "halo_bytes": H.bytes_sent, "t_halo_s": H.comm_time, "t_reduce_s": self.t_reduce,
                "t_build_s": self.search.t_build, "rebalances": self.search.rebalances,
                "migrated": self.search.migrated,
                "migrated_later": self.search.migrated_later, "imbalance": self.search.imbalance,
                "n_interior": self.search.n_interior, "overlap": self.overlap}

    # -- gauges -----------------------------------------------------------------------------
    def _root_sum(self, a: np.ndarray) -> np.ndarray:
        """Sum over ranks, the same bits on every rank (reduce on rank 0, then broadcast)."""
        t0 = time.perf_counter()
        tot = np.empty_like(a)
        self.comm.Reduce(np.ascontiguousarray(a), tot, op=self._MPI.SUM, root=0)
        self.comm.Bcast(tot, root=0)
        self.t_reduce += time.perf_counter() - t0
        return tot

    def sample_gauges(self) -> dict[str, float]:
        """gauges.py's gauges with the kernel sums taken over the local rows of every rank."""
        if self.gauges is None:
            return {}
        self.update_pressure()
        return self.gauges.sample(self.P, self.search, self.t, reduce=self._root_sum,
                                  n_rows=self.P.n_local)

    # -- gathering (output, restart, scene samples) ------------------------------------------
    def _gather_by_gid(self, st: dict) -> dict | None:
        """Per-row arrays of every rank, concatenated on rank 0 in global-id order."""
        parts = self.comm.gather(st, root=0)
        if self.rank != 0:
            return None
        out = {k: np.concatenate([p[k] for p in parts]) for k in st}
        gid_key = next(k for k in st if k.endswith("gid"))
        order = np.argsort(out[gid_key], kind="stable")
        return {k: v[order] for k, v in out.items()}

    def gather_fields(self, names) -> dict | None:
        """{name: array} of the local rows of every rank on rank 0 (None elsewhere), gid order."""
        n = self.P.n_local
        return self._gather_by_gid({k: getattr(self.P, k)[:n].copy() for k in set(names) | {"gid"}})

    def _scalars(self) -> dict:
        return dict(t=np.array(self.t), steps=np.array(self.steps), dt=np.array(self.dt),
                    dt_first=np.array(self.dt_first))

    def state(self) -> dict[str, np.ndarray]:
        """The full state on rank 0 (rows in gid order, the keys of a serial state); rank > 0
        gets the scalars only. Collective."""
        self.search.x_build = np.zeros((0, 3))
        rows = self._gather_by_gid(self.P.state())
        st = self._scalars()
        if rows is not None:
            st.update(rows)
        return st

    def last_good_state(self) -> dict:
        st = FluidSolver.last_good_state(self)
        rows = self._gather_by_gid({k: v for k, v in st.items() if k.startswith("p_")})
        out = {k: v for k, v in st.items() if not k.startswith("p_")}
        if rows is not None:
            out.update(rows)
        return out

    def load_state(self, st: dict[str, np.ndarray]) -> None:
        """Restore a full state (of any rank count, or serial) given on every rank."""
        n = len(st["p_gid"])
        rows = np.arange(self.rank, n, self.ranks)
        sub = {k: (v[rows] if k.startswith("p_") else v) for k, v in st.items()}
        super().load_state(sub)
        # new cuts from the loaded positions, unless the caller gave them, and the halo lists
        # built now: a refresh before the first step (the sample or frame a continuation writes
        # at once) used the lists of the old distribution and wrote halo copies over the last
        # local rows (8 wall rows 66 m off in the first frame of a 2 -> 3 rank continuation)
        self.search.decomposed = self._decomp_given
        self._rebuild()
        self.search.x_build = np.zeros((0, 3))  # the next step rebuilds, as an uninterrupted run's does

    def gathered_particles(self) -> Particles | None:
        """Every particle in one serial Particles object on rank 0 (None elsewhere). Collective."""
        rows = self._gather_by_gid(self.P.state())
        if rows is None:
            return None
        Q = Particles(len(rows["p_gid"]), xsph="dx_xsph" in self.P.names)
        Q.load_state(rows)
        return Q

    @contextlib.contextmanager
    def serial_view(self):
        """Collective. On rank 0: a serial FluidSolver over a gathered copy of every particle
        (for scene code written for one process); None on the other ranks."""
        Q = self.gathered_particles()
        if Q is None:
            yield None
            return
        shadow = FluidSolver.__new__(FluidSolver)
        shadow.__dict__.update(self.__dict__)
        shadow.P = Q
        shadow.search = NeighbourSearch(self.search.support, self.search.skin, self.cfg.periodic)
        shadow.search.build(Q)
        shadow._alloc_scratch()
        shadow.update_pressure()
        yield shadow
