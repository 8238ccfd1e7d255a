"""The weakly compressible SPH solver: composes the kernels of this package into time steps.

Physics in the step (see integrator.py for the stages): neighbour lists (neighbours.py),
EOS (eos.py), interactions (symmetric.py over half lists, or forces.py row by row: eqs. 1-4
and delta-SPH), walls (boundaries.py),
optional Shepard re-initialisation, the time-step controller and the stability guard.
"""
from __future__ import annotations

import math
import numbers
import os
from dataclasses import asdict, dataclass, field

import numba
import numpy as np

from . import eos, forces, integrator, symmetric
from .boundaries import Walls
from .kernels import KERNELS, SUPPORT, sigma
from .neighbours import NeighbourSearch
from .particles import CONSTANT_FIELDS, Kind, Particles


class StabilityError(RuntimeError):
    """The run became unstable; the message names step, time, particle and quantity."""


def memory_estimate(cfg: "FluidConfig", n: int) -> float:
    """Bytes a solver of n rows needs, about: 200 per row for the particle arrays and scratch,
    and 16 per entry of the Verlet lists (full and half lists, compacted pairs), at
    (4/3 pi or pi) (r_c/dx)^dim entries per row inside the fluid, r_c = (2 + skin) h
    (measured: 1.9 kB per row in the 3D dam break of fluid.bench, 1.2 kB in 2D, the
    numba compilation included; this gives 2.2 and 0.7 kB)."""
    rc = (SUPPORT + cfg.skin) * cfg.h_factor
    entries = (4.0 / 3.0 * math.pi * rc ** 3) if cfg.dim == 3 else math.pi * rc ** 2
    return n * (200.0 + 16.0 * entries)


def check_memory(cfg: "FluidConfig", n: int) -> None:
    """MemoryError (naming the count, the spacing and the memory) when n rows would not fit in
    this machine's physical memory: a too fine spacing stops here, not in the kernel's
    out-of-memory killer hours later."""
    try:
        total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):  # not a POSIX system: no check
        return
    per = memory_estimate(cfg, 1)
    try:
        need = float(n) * per
    except OverflowError:  # a count beyond any float (a tank of 1e300 m)
        need = math.inf
    if need > total:
        count = f"{n}" if need < 1e300 else "more than 1e300"
        raise MemoryError(
            f"fluid: {count} particles at dx = {float(cfg.dx):.6g} m need about {need / 2**30:.3g} GiB, more "
            f"than this machine's {total / 2**30:.1f} GiB; allowed: about {int(total / per)} "
            f"particles here (a larger dx), or more ranks on more machines")


@dataclass
class FluidConfig:
    """Every fluid option, with its default. Units SI."""

    dim: int = 2                 #: 2 (x, y; y up) or 3 (x, y, z; z up)
    dx: float = 0.01             #: particle spacing [m]
    h_factor: float = 1.3        #: smoothing length h = h_factor * dx
    kernel: str = "cubic"        #: "cubic" spline or "wendland" C2
    rho0: float = 1000.0         #: reference density [kg/m^3]
    c0: float = 20.0             #: reference speed of sound [m/s]
    eos: str = "tait"            #: "tait" (eq. 5) or "linear"
    gamma: float = 7.0           #: Tait exponent
    p0: float = 0.0              #: background pressure of the EOS [Pa]
    p_min: float = -math.inf     #: cut-off (minimum) pressure [Pa]
    alpha: float = 0.02          #: artificial viscosity, linear term (eq. 3)
    beta: float = 0.0            #: artificial viscosity, quadratic term (eq. 3)
    varphi: float = 0.1          #: eq. 3 singularity guard, in units of h
    xsph: float = 0.0            #: XSPH epsilon (eq. 4); 0: off, nothing allocated
    delta: float = 0.0           #: delta-SPH density diffusion coefficient; 0: off
    shepard_every: int = 0       #: Shepard density re-initialisation every N steps; 0: off
    g: float = 9.81              #: gravity magnitude, along -up [m/s^2]
    cfl: float = 0.7             #: dt = cfl * min(acoustic, force) limits (the paper: about 0.7)
    skin: float = 0.4            #: Verlet skin in units of h
    periodic: list = field(default_factory=list)  #: [(axis, lo, hi), ...]
    domain: tuple | None = None  #: ((lo x,y,z), (hi x,y,z)) a particle may not leave [m]
    dt_floor: float = 1e-3       #: stop when dt falls below this fraction of the first dt

    def check(self) -> None:
        def bad(name, allowed):
            raise ValueError(f"fluid option '{name}' = {getattr(self, name)!r}: allowed {allowed}")
        def finite(name):
            v = getattr(self, name)
            return isinstance(v, numbers.Real) and not isinstance(v, bool) and math.isfinite(v)

        if self.dim not in (2, 3):
            bad("dim", "2 or 3")
        for name in ("dx", "h_factor", "rho0", "c0", "gamma", "cfl", "dt_floor"):
            if not (finite(name) and getattr(self, name) > 0):
                bad(name, "a finite number > 0")
        # NaN fails every comparison: test for the allowed range, not for the forbidden one
        for name in ("g", "alpha", "beta", "varphi", "xsph", "delta", "skin"):
            if not (finite(name) and getattr(self, name) >= 0):
                bad(name, "a finite number >= 0")
        if not finite("p0"):
            bad("p0", "a finite number")
        if math.isnan(self.p_min):
            bad("p_min", "a number or -inf")
        if self.kernel not in KERNELS:
            bad("kernel", " or ".join(KERNELS))
        if self.eos not in eos.EOS:
            bad("eos", " or ".join(eos.EOS))
        if self.eos == "tait" and not self.gamma > 1.0:
            bad("gamma", "> 1 with the Tait EOS")
        if not self.cfl <= 1.0:
            bad("cfl", "in (0, 1]")
        if not self.xsph <= 1.0:
            bad("xsph", "in [0, 1]")
        if not self.dt_floor < 1.0:
            bad("dt_floor", "in (0, 1): a fraction of the first time step")
        # an int or a float would pass 'steps % N == 0' in other ways: -1 every step, 2.5 every
        # 5 steps, NaN never
        if not (isinstance(self.shepard_every, numbers.Integral) and not isinstance(self.shepard_every, bool)
                and self.shepard_every >= 0):
            bad("shepard_every", "an integer >= 0 (0: off)")
        axes = [entry[0] for entry in self.periodic if len(entry) == 3]
        if len(set(axes)) != len(axes):  # the images were made twice: forces tripled
            raise ValueError(f"fluid option 'periodic' = {list(self.periodic)!r}: an axis listed twice; "
                             f"allowed: one (axis, lo, hi) entry per axis")
        for entry in self.periodic:
            ok = len(entry) == 3 and isinstance(entry[0], numbers.Integral) and entry[0] in range(self.dim)
            if not (ok and all(isinstance(v, numbers.Real) and math.isfinite(v) for v in entry[1:])
                    and entry[2] > entry[1]):
                raise ValueError(f"fluid option 'periodic' entry {entry!r}: allowed (axis, lo, hi) "
                                 f"with the integer axis in 0..{self.dim - 1} and finite hi > lo")
        if self.domain is not None:
            # three bounds per side (the guard reads x, y and z), +-inf for none; a NaN bound
            # would fail no comparison and so guard nothing
            try:
                lo, hi = (np.asarray(b, dtype=float) for b in self.domain)
            except (TypeError, ValueError):
                lo = hi = np.zeros(0)
            if not (lo.shape == hi.shape == (3,) and not np.isnan(lo).any()
                    and not np.isnan(hi).any() and np.all(lo < hi)):
                bad("domain", "((lo x, y, z), (hi x, y, z)) with lo < hi, no NaN (-inf/inf: unbounded)")

    @property
    def h(self) -> float:
        return self.h_factor * self.dx

    @property
    def up(self) -> int:
        return self.dim - 1

    @property
    def gvec(self) -> np.ndarray:
        g = np.zeros(3)
        g[self.up] = -self.g
        return g


class FluidSolver:
    """State and time stepping of the fluid on this process."""

    #: pair loops over half lists, each pair once (symmetric.py); False: every row sums its own
    #: full list in list order (forces.py), what a distributed run needs for results that do
    #: not depend on the rank count (parallel.py, ``canonical``)
    symmetric = True

    def __init__(self, cfg: FluidConfig, P: Particles, walls: Walls | None = None,
                 gauges=None, allreduce_min=None):
        cfg.check()
        check_memory(cfg, P.n_local)
        self._check_state(cfg, P)
        if cfg.dim == 2:  # the 2D pair loops leave the third component out (symmetric.py)
            for name in ("x", "v"):
                z = getattr(P, name)[: P.n_local, 2]
                if np.any(z != 0.0):
                    i = int(np.flatnonzero(z != 0.0)[0])
                    raise ValueError(f"a 2D scene keeps z = 0: particle gid {int(P.gid[i])} has "
                                     f"{name}[2] = {float(z[i])!r}; allowed: 0 (the plane is x-y, "
                                     "y up)")
        self.cfg, self.P = cfg, P
        self.walls = walls or Walls()
        self.walls.periodic = tuple(cfg.periodic)
        self.walls.planar = cfg.dim == 2
        self.gauges = gauges
        self.kernel_id = KERNELS[cfg.kernel]
        if gauges is not None:
            gauges.attach(self.kernel_id, cfg.h, cfg.dim)
        self.eos_id = eos.EOS[cfg.eos]
        self.h = cfg.h
        self.s = sigma(self.kernel_id, cfg.dim, self.h)
        self.g = cfg.gvec
        self.search = self._make_search()
        self.allreduce_min = allreduce_min or (lambda value: value)
        #: callables hook(solver) run after every momentum stage (stage 4): they may add
        #: accelerations to P.a[:n_local] at the new positions (contact forces of a coupling)
        self.force_hooks: list = []
        self.t = 0.0
        self.steps = 0
        if cfg.xsph > 0:
            P.add_field("dx_xsph")  # only a scene that asks for XSPH gets the array
        self._dx_xsph = P.dx_xsph if cfg.xsph > 0 else np.zeros((1, 3))
        if cfg.domain is not None:
            self.lo = np.array(cfg.domain[0], dtype=float)  # (a copy: periodic axes are opened below)
            self.hi = np.array(cfg.domain[1], dtype=float)
        else:
            self.lo = np.full(3, -np.inf)
            self.hi = np.full(3, np.inf)
        for axis, *_ in cfg.periodic:
            # a row is wrapped into the period at a list build, up to skin/2 past it before:
            # the period bounds it there, not the domain (a domain equal to the period stopped a
            # run whose water crossed it: 'left the domain' at x = 0.4001 of 0.4)
            self.lo[axis], self.hi[axis] = -np.inf, np.inf
        self._last_good = None
        self._acc = None
        self._pair_F = np.zeros((0, 2))
        self._pair_j = np.zeros(0, dtype=np.int32)
        self._n_int = np.zeros(0, dtype=np.int64)
        self._rebuild()
        self.walls.move(self.P, self.t)
        self._continuity()  # the XSPH correction of the first drift
        self._momentum()
        self.dt = self._next_dt()
        self.dt_first = self.dt  # the first step's dt once it is taken (step: a caller's, or ours)

    def _check_state(self, cfg: FluidConfig, P: Particles) -> None:
        """ValueError naming the particle, the field and its value for a start the solver cannot
        take: no rows (one process), a non-finite position, velocity, density or mass, a density
        or mass <= 0, an unknown kind, a row outside ``domain``. (Each used to pass the
        constructor: a NaN position then failed in the neighbour search with a request to report
        a bug, a NaN mass at step 1 as an instability of another particle at t = nan; a negative
        mass ran.)"""
        n = P.n_local
        if n == 0 and not getattr(self, "distributed", False):  # a rank's share may be empty
            raise ValueError("fluid: no particles; allowed: at least one row (fluid.geometry.lattice)")

        def refuse(i, what, value, allowed):
            raise ValueError(f"fluid: particle gid {int(P.gid[i])} (row {int(i)}) has {what} = {value}; "
                             f"allowed: {allowed}")
        for name, allowed in (("x", "finite coordinates [m]"), ("v", "finite components [m/s]")):
            a = getattr(P, name)[:n]
            bad = ~np.isfinite(a).all(axis=1)
            if bad.any():
                i = int(np.flatnonzero(bad)[0])
                refuse(i, name, a[i].tolist(), allowed)
        for name in ("rho", "m"):
            a = getattr(P, name)[:n]
            bad = ~(np.isfinite(a) & (a > 0))
            if name == "m":  # a gauge row may carry no mass (it takes part in no sum)
                bad &= ~((P.kind[:n] == 2) & (a == 0.0))
            if bad.any():
                i = int(np.flatnonzero(bad)[0])
                refuse(i, name, float(a[i]), "a finite number > 0 (a gauge row's mass: 0 too)")
        bad = ~np.isin(P.kind[:n], (0, 1, 2))
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            refuse(i, "kind", int(P.kind[i]), "0 (fluid), 1 (boundary) or 2 (gauge)")
        if cfg.domain is not None:
            lo, hi = (np.asarray(b, dtype=float) for b in cfg.domain)
            bad = ~((P.x[:n] >= lo) & (P.x[:n] <= hi)).all(axis=1)  # as the guard's first_outside
            if bad.any():
                i = int(np.flatnonzero(bad)[0])
                refuse(i, "x", P.x[i].tolist(), f"inside the domain {lo.tolist()} .. {hi.tolist()} at the start")

    def _make_search(self) -> NeighbourSearch:
        """The neighbour search (a distributed solver returns one that also exchanges halos)."""
        s = NeighbourSearch(SUPPORT * self.h, self.cfg.skin * self.h, self.cfg.periodic)
        s.half = self.symmetric
        return s

    # -- pieces of a step -------------------------------------------------------------------
    def _alloc_scratch(self) -> None:
        cap = self.P.capacity
        if getattr(self, "_limits", None) is None or self._limits.shape[0] < cap:
            self._limits = np.zeros((cap, 3))
            self._tmp = np.zeros(cap)  # p/rho^2 (momentum) or V = m/rho (continuity)
            self._phimax = np.zeros(cap)  # max_j |phi_ij| of each row (symmetric loops)

    def _rebuild(self) -> None:
        self.search.build(self.P)
        self.walls.reindex(self.P)
        if self.cfg.xsph > 0:
            self._dx_xsph = self.P.dx_xsph  # the arrays may have grown (ghost rows)
        self._alloc_scratch()
        if self._pair_F.shape[0] < self.search.nbr.shape[0]:
            self._pair_F = np.zeros((int(1.2 * self.search.nbr.shape[0]) + 16, 2))
            self._pair_j = np.zeros(self._pair_F.shape[0], dtype=np.int32)
        if self._n_int.shape[0] < self.P.capacity:
            self._n_int = np.zeros(self.P.capacity, dtype=np.int64)

    def _continuity(self) -> None:
        """Stage 3's rates: D rho/Dt (and XSPH) at the current positions and velocities."""
        P, S = self.P, self.search
        if P.n_ghost or getattr(S, "collective", False):
            S.refresh(P, positions=True, arrays=("v", "rho"))
        self._start_rates()
        self._volumes(0, P.n)
        self._rates(0, P.n_local)
        self._finish_rates()
        self._xsph()

    def _momentum(self) -> None:
        """Stage 4: EOS on every row, then Dv/Dt of the fluid rows."""
        P, S = self.P, self.search
        if P.n_ghost or getattr(S, "collective", False):
            S.refresh(P, positions=False, arrays=("rho",))
        self._start_accelerations()
        self._pressures(0, P.n)
        self._accelerations(0, P.n_local)
        self._finish_accelerations()

    def _chunks(self, out: np.ndarray) -> np.ndarray:
        """The scatter buffer of a symmetric loop writing ``out`` (symmetric.py): ``out`` itself
        as one chunk on one thread, else one zeroed buffer per numba thread (kept)."""
        T = numba.get_num_threads()
        if T == 1:
            return out[None]
        if self._acc is None or self._acc[0].shape[1] < out.shape[0] or self._acc[0].shape[0] != T:
            cap = self.P.capacity
            self._acc = (np.zeros((T, cap)), np.zeros((T, cap, 3)))
        buf = self._acc[0] if out.ndim == 1 else self._acc[1]
        return buf[:, : out.shape[0]]

    def _start_rates(self) -> None:
        if self.symmetric:
            self.P.drho[: self.P.n_local] = 0.0

    def _finish_rates(self) -> None:
        if self.symmetric:
            symmetric.merge(self._chunks(self.P.drho), self.P.drho, self.P.n_local)

    def _start_accelerations(self) -> None:
        if self.symmetric:
            n = self.P.n_local
            self.P.a[:n] = 0.0
            self._phimax[:n] = 0.0

    def _finish_accelerations(self) -> None:
        if self.symmetric:
            P = self.P
            symmetric.finish_momentum(P.v, P.c, P.kind, P.n_local, self.g, P.a, self._phimax,
                                      self._chunks(P.a), self._chunks(self._phimax), self._limits)

    # the stages' kernels over row ranges (a distributed solver splits them around its halo
    # exchange: fluid/parallel.py)
    def _volumes(self, r0: int, r1: int) -> None:
        """V = m/rho of rows [r0, r1) (continuity's delta-SPH term)."""
        forces.volumes(self.P.m, self.P.rho, self._tmp, r0, r1)

    def _rates(self, i0: int, i1: int) -> None:
        """D rho/Dt of local rows [i0, i1); compacts their pairs for the momentum stage."""
        cfg, P, S = self.cfg, self.P, self.search
        if self.symmetric:
            symmetric.continuity(P.x, P.v, P.rho, P.m, self._tmp, P.kind, i0, i1, P.n_local,
                                 S.half_start, S.half_nbr, self.kernel_id, self.h, self.s,
                                 cfg.delta, cfg.c0, cfg.rho0, self.g, P.drho,
                                 self._chunks(P.drho), self._pair_F, self._pair_j, self._n_int,
                                 cfg.dim)
            return
        forces.continuity(P.x, P.v, P.rho, P.m, self._tmp, P.kind, i0, i1, S.nbr_start,
                          S.nbr, self.kernel_id, self.h, self.s, cfg.delta, cfg.c0,
                          cfg.rho0, self.g, P.drho, self._pair_F, self._pair_j, self._n_int)

    def _xsph(self) -> None:
        """The XSPH correction of every local row (only when the scene asks for it)."""
        cfg, P, S = self.cfg, self.P, self.search
        if cfg.xsph > 0 and self.symmetric:
            symmetric.xsph(P.x, P.v, P.rho, P.m, P.kind, P.n_local, S.half_start, self._pair_j,
                           self._n_int, self.kernel_id, self.h, self.s, cfg.xsph,
                           self._dx_xsph, self._chunks(self._dx_xsph), cfg.dim)
        elif cfg.xsph > 0:
            forces.xsph(P.x, P.v, P.rho, P.m, P.kind, 0, P.n_local, S.nbr_start, self._pair_j,
                        self._n_int, self.kernel_id, self.h, self.s, cfg.xsph, self._dx_xsph)

    def _pressures(self, r0: int, r1: int) -> None:
        """EOS (p, c) and p/rho^2 of rows [r0, r1)."""
        cfg, P = self.cfg, self.P
        if r1 > r0:
            eos.pressure(P.rho[r0:r1], P.p[r0:r1], P.c[r0:r1], r1 - r0, self.eos_id, cfg.rho0,
                         cfg.c0, cfg.gamma, cfg.p0, cfg.p_min)
        forces.pressure_terms(P.p, P.rho, self._tmp, r0, r1)

    def _accelerations(self, i0: int, i1: int) -> None:
        """Dv/Dt of the fluid rows among local rows [i0, i1)."""
        cfg, P, S = self.cfg, self.P, self.search
        if self.symmetric:
            symmetric.momentum(P.x, P.v, P.rho, self._tmp, P.c, P.m, P.kind, i0, i1, P.n_local,
                               S.half_start, self._pair_j, self._n_int, self._pair_F, self.h,
                               cfg.alpha, cfg.beta, (cfg.varphi * self.h) ** 2, P.a,
                               self._phimax, self._chunks(P.a), self._chunks(self._phimax),
                               cfg.dim)
            return
        forces.momentum(P.x, P.v, P.rho, self._tmp, P.c, P.m, P.kind, i0, i1, S.nbr_start,
                        self._pair_j, self._n_int, self._pair_F, self.h, cfg.alpha, cfg.beta,
                        (cfg.varphi * self.h) ** 2, self.g, P.a, self._limits)

    def add_force_hook(self, hook) -> None:
        """Register hook(solver); it runs now (for the first step's accelerations) and after
        every momentum stage. A caller may also lower ``solver.dt`` before a step."""
        self.force_hooks.append(hook)
        hook(self)
        integrator.force_limits(self.P.a, self.P.kind, self.P.n_local, self._limits)
        self.dt = min(self.dt, self._next_dt())

    def allreduce_sum(self, value):
        """``value`` summed over every rank (one process: itself; fluid/parallel.py)."""
        return value

    def _next_dt(self) -> float:
        n = self.P.n_local
        dt_a, dt_f = integrator.step_limit(self._limits, n, self.h, self.cfg.alpha, self.cfg.beta)
        self.dt_acoustic, self.dt_force = dt_a, dt_f
        return self.allreduce_min(self.cfg.cfl * min(dt_a, dt_f))

    def step(self) -> None:
        """One leap-frog step (integrator.py, stages 1-5) and the stability checks."""
        cfg, P = self.cfg, self.P
        dt = self.dt
        if self.steps == 0:
            self.dt_first = dt
        if not dt >= cfg.dt_floor * self.dt_first:
            # a caller may lower dt (the coupling's agreed step): the floor holds for it too,
            # relative to the first step taken (a coupled run's first step may be far below the
            # fluid's own when a light structure's contact sets it: that is no collapse)
            raise StabilityError(
                f"unstable at step {self.steps}, t = {self.t:.6g} s: the time step given, {dt:.3e} s "
                f"(set on the solver, e.g. a coupling's agreed step), is below dt_floor = {cfg.dt_floor} x "
                f"the first step taken, {self.dt_first:.3e} s")
        half = 0.5 * dt
        # first, so that a step stopped anywhere (in the list build too, which reorders and
        # migrates rows) leaves the state it started from
        self._keep_good()
        # a row moves dt (v + dt a/2 + dx_xsph) in this step; the lists must still hold then
        vmax, amax, xmax = self._max_motion()
        if self.search.needs_rebuild(P, margin=dt * (2.0 * vmax + 0.5 * dt * amax + xmax)):
            self._rebuild()
        n = P.n_local
        integrator.kick(P.v, P.a, P.kind, n, half)                                 # 1
        integrator.drift(P.x, P.v, self._dx_xsph, P.kind, n, dt, cfg.xsph > 0)      # 2
        self.walls.move(P, self.t + dt)
        self._continuity()                                                         # 3
        integrator.update_density(P.rho, P.drho, n, dt)
        self._momentum()                                                           # 4
        for hook in self.force_hooks:
            hook(self)
        if self.force_hooks:  # the hooks' accelerations enter the force limit of the next dt
            integrator.force_limits(P.a, P.kind, n, self._limits)
        integrator.kick(P.v, P.a, P.kind, n, half)                                 # 5
        self.t += dt
        self.steps += 1
        if cfg.shepard_every and self.steps % cfg.shepard_every == 0:
            self.search.refresh(P, positions=False, arrays=("rho", "m", "kind"))
            forces.shepard_density(P.x, P.rho, P.m, P.kind, n, self.search.nbr_start,
                                   self.search.nbr, self.kernel_id, self.h, self.s, self._tmp)
        self.dt = self._next_dt()
        self._guard()

    def _max_v2(self) -> float:
        return float(integrator.max_speed2(self.P.v, self.P.n_local))

    def _max_motion(self) -> np.ndarray:
        """(max |v|, max |a|, max |dx_xsph|) over the local rows (over every rank: parallel.py)."""
        n = self.P.n_local
        x2 = integrator.max_speed2(self._dx_xsph, n) if self.cfg.xsph > 0 else 0.0
        return np.sqrt(np.array([integrator.max_speed2(self.P.v, n),
                                 integrator.max_speed2(self.P.a, n), x2]))

    # -- stability guard --------------------------------------------------------------------
    def _keep_good(self) -> None:
        """Copy every array of the local rows (a list build in the step reorders rows; the
        drift reads dx_xsph): the state the step starts from, whole. The arrays no step
        changes (particles.CONSTANT_FIELDS, 29 % of the bytes) are copied only when the rows'
        layout changed since the last copy (bench states, best of 15: 2D 0.88 -> 0.50 ms, 3D
        2.44 -> 1.57 ms)."""
        P = self.P
        n = P.n_local
        lg = self._last_good
        if lg is None or lg["gid"].shape[0] != n or len(lg) != len(P.names):
            self._last_good = {k: getattr(P, k)[:n].copy() for k in P.names}
        else:
            same = self._last_good_layout[0] is P and self._last_good_layout[1] == P.layout
            for k, arr in lg.items():
                if not (same and k in CONSTANT_FIELDS):
                    np.copyto(arr, getattr(P, k)[:n])
        self._last_good_layout = (P, P.layout)
        self._last_good_t, self._last_good_steps, self._last_good_dt = self.t, self.steps, self.dt

    def last_good_state(self) -> dict:
        """The state at the start of the last step (what a failed step started from)."""
        if self._last_good is None:  # no step since the start or a load_state
            st = self.P.state()
            st.update(t=np.array(self.t), steps=np.array(self.steps), dt=np.array(self.dt))
        else:
            st = {"p_" + k: arr.copy() for k, arr in self._last_good.items()}
            # the clock of the same moment (the failed step may have advanced steps and dt)
            st.update(t=np.array(self._last_good_t), steps=np.array(self._last_good_steps),
                      dt=np.array(self._last_good_dt))
        st["dt_first"] = np.array(self.dt_first)
        return st

    def _fail(self, i: int, what: str) -> None:
        P = self.P
        kind = Kind(int(P.kind[i])).name.lower()
        raise StabilityError(
            f"unstable at step {self.steps}, t = {self.t:.6g} s: particle gid {int(P.gid[i])} "
            f"({kind}) at x = {np.array2string(P.x[i], precision=4)} m: {what}")

    def _guard(self) -> None:
        P = self.P
        n = P.n_local
        i, what = integrator.first_bad(P.x, P.v, P.rho, n)
        if i >= 0:
            self._fail(i, ("non-finite position", "non-finite velocity",
                           "non-finite or non-positive density")[what]
                       + "; reduce 'cfl' or raise 'alpha'")
        if np.isfinite(self.lo).any() or np.isfinite(self.hi).any():
            j = integrator.first_outside(P.x, n, self.lo, self.hi)
            if j >= 0:
                self._fail(j, f"left the domain [{self.lo}, {self.hi}] m")
        if not math.isfinite(self.dt) or self.dt < self.cfg.dt_floor * self.dt_first:
            raise StabilityError(
                f"unstable at step {self.steps}, t = {self.t:.6g} s: time step {self.dt:.3e} s fell "
                f"below dt_floor = {self.cfg.dt_floor} x the first step {self.dt_first:.3e} s "
                f"(acoustic limit {self.dt_acoustic:.3e} s, force limit {self.dt_force:.3e} s)")

    # -- outputs ----------------------------------------------------------------------------
    def update_pressure(self) -> None:
        """p, c from the current rho (for sampling and output), ghosts refreshed."""
        cfg, P = self.cfg, self.P
        if P.n_ghost or getattr(self.search, "collective", False):
            self.search.refresh(P, positions=True, arrays=("rho", "v"))
        eos.pressure(P.rho, P.p, P.c, P.n, self.eos_id, cfg.rho0, cfg.c0, cfg.gamma, cfg.p0, cfg.p_min)

    def sample_gauges(self) -> dict[str, float]:
        if self.gauges is None:
            return {}
        self.update_pressure()
        return self.gauges.sample(self.P, self.search, self.t)

    def kinetic_energy(self) -> float:
        P = self.P
        n = P.n_local
        f = P.kind[:n] == Kind.FLUID
        return float(0.5 * np.sum(P.m[:n][f] * np.einsum("ij,ij->i", P.v[:n][f], P.v[:n][f])))

    def momentum(self) -> np.ndarray:
        P = self.P
        n = P.n_local
        return (P.m[:n, None] * P.v[:n]).sum(axis=0)

    def fluid_volume(self) -> float:
        """Volume of the fluid rows, sum of m / rho [m^3; m^2, per metre, in 2D]: the mass of a
        row never changes, so this is what the density's drift changes."""
        return self.P.fluid_volume()

    @property
    def n_particles(self) -> int:
        return self.P.n_local

    # -- restart ----------------------------------------------------------------------------
    def state(self) -> dict[str, np.ndarray]:
        """The full state. Taking it makes the next step rebuild its lists (as a continued run
        does after load_state), so a run stopped and continued repeats an uninterrupted run
        bit for bit."""
        self.search.x_build = np.zeros((0, 3))
        st = self.P.state()
        st.update(t=np.array(self.t), steps=np.array(self.steps), dt=np.array(self.dt),
                  dt_first=np.array(self.dt_first))
        return st

    def load_state(self, st: dict[str, np.ndarray]) -> None:
        """Restore a state; the next step rebuilds the lists from the saved row order."""
        self.P.load_state(st)
        self.t = float(st["t"])
        self.steps = int(st["steps"])
        self.dt = float(st["dt"])
        self.dt_first = float(st["dt_first"])
        self.search.x_build = np.zeros((0, 3))  # forces a rebuild before the next step
        if self.cfg.xsph > 0:
            self._dx_xsph = self.P.dx_xsph  # a larger state grew the arrays (the next step reads it first)
        self._alloc_scratch()
        self._last_good = None

    def config_dict(self) -> dict:
        return asdict(self.cfg)
