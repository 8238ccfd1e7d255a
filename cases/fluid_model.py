"""Glue between the fluid solver and the runner: the scene parameters every fluid scene has,
and a Model that wraps a FluidSolver (step, samples, ParaView frames, restart state)."""
from __future__ import annotations

import contextlib
import functools

import numpy as np

from fluid.particles import Kind
from fluid.solver import FluidConfig, FluidSolver

from .scene import ConfigError, Frame, Param


def fluid_params(**defaults) -> tuple[Param, ...]:
    """Fluid parameters with scene-specific defaults (keyword = parameter name)."""
    d = dict(dx=0.01, h_factor=1.3, c0=20.0, alpha=0.02, beta=0.0, xsph=0.0, delta=0.1,
             shepard_every=0, cfl=0.7, eos="tait", kernel="cubic", p_min=-1.0e30, layers=3)
    d.update(defaults)
    return (
        Param("dx", d["dx"], "particle spacing [m]", lo=1e-6),
        Param("h_factor", d["h_factor"], "smoothing length / spacing", lo=1.0, hi=2.5),
        Param("c0", d["c0"], "reference speed of sound [m/s] (>= 10 x the fastest flow)", lo=1e-3,
              hi=1e5),
        Param("alpha", d["alpha"], "artificial viscosity alpha (eq. 3)", lo=0.0, hi=10.0),
        Param("beta", d["beta"], "artificial viscosity beta (eq. 3)", lo=0.0, hi=10.0),
        Param("xsph", d["xsph"], "XSPH epsilon (eq. 4); 0 off", lo=0.0, hi=1.0),
        Param("delta", d["delta"], "delta-SPH density diffusion; 0 off", lo=0.0, hi=1.0),
        Param("shepard_every", d["shepard_every"], "Shepard density filter every N steps; 0 off", lo=0, hi=10**9),
        Param("cfl", d["cfl"], "time step factor on the CFL and force limits", lo=1e-3, hi=1.0),
        Param("eos", d["eos"], "equation of state", choices=("tait", "linear")),
        Param("kernel", d["kernel"], "smoothing kernel", choices=("cubic", "wendland")),
        Param("p_min", d["p_min"], "cut-off (minimum) pressure [Pa]"),
        Param("layers", d["layers"], "layers of wall particles", lo=1, hi=8),
    )


def check_sound_speed(c0: float, u: float, flow: str) -> None:
    """ConfigError unless c0 >= 5 u, u the scene's fastest flow (``flow`` says which): weak
    compressibility asks c0 >= 10 x it, and every fluid scene refuses below half that."""
    if c0 < 5.0 * u:
        raise ConfigError(f"parameter 'c0': value {c0!r} m/s is below 5 x {flow} {u:.3g} m/s (weak "
                          f"compressibility asks c0 >= 10 x the fastest flow); allowed: c0 >= {5.0 * u:.3g}")


def fluid_config(cfg: dict, dim: int, **extra) -> FluidConfig:
    keys = ("dx", "h_factor", "c0", "alpha", "beta", "xsph", "delta", "shepard_every", "cfl",
            "eos", "kernel", "p_min")
    return FluidConfig(dim=dim, **{k: cfg[k] for k in keys}, **extra)


class FluidModel:
    """A Model (cases.scene) around one FluidSolver.

    Under ``mpiexec -n N`` (N > 1) the solver is replaced by its distributed twin over all N
    ranks (fluid/parallel.py; ``comm`` picks other ranks, ``comm=False`` keeps it serial).
    A scene's own ``sample`` (written for one process) then runs on rank 0 over a gathered
    copy of every particle; frames are gathered on rank 0.
    """

    n_elements = 0
    ranks = 1

    def __init__(self, solver: FluidSolver, comm=None):
        self.solver = _distribute(solver, comm)
        self.ranks = getattr(self.solver, "ranks", 1)

    def __init_subclass__(cls, **kw):
        super().__init_subclass__(**kw)
        if "sample" in cls.__dict__:
            cls.sample = _on_rank0(cls.__dict__["sample"])

    @contextlib.contextmanager
    def root_view(self):
        """Collective: yields True where scene code may read the whole model (serial: always;
        distributed: rank 0, with ``self.solver`` a serial view of the gathered particles)."""
        S = self.solver
        if not getattr(S, "distributed", False) or getattr(self, "_in_view", False):
            yield True
            return
        with S.serial_view() as shadow:
            if shadow is None:
                yield False
                return
            self.solver, self._in_view = shadow, True
            try:
                yield True
            finally:
                self.solver, self._in_view = S, False

    t = property(lambda self: self.solver.t)
    steps = property(lambda self: self.solver.steps)
    dt = property(lambda self: self.solver.dt)
    n_particles = property(lambda self: self.solver.n_particles)

    def step(self) -> None:
        self.solver.step()

    def sample(self) -> dict[str, dict[str, float]]:
        g = self.solver.sample_gauges()
        return {"gauges.csv": g} if g else {}

    def frames(self) -> list[Frame]:
        S = self.solver
        S.update_pressure()
        if getattr(S, "distributed", False):  # gathered on rank 0, gid order
            G = S.gather_fields(PARTICLE_FIELDS)
            if G is None:
                return []
            out = [particles_frame(G)]
        else:
            out = [particles_frame(S.P)]
        if S.gauges is not None and S.gauges.pressure:
            q = S.gauges.points(S.t)
            out.append(Frame("gauges", q, {"kind": np.full(len(q), int(Kind.GAUGE), np.int32)}))
        return out

    def state(self):
        return self.solver.state()

    def load_state(self, st):
        self.solver.load_state(st)

    def last_good_state(self):
        return self.solver.last_good_state()


#: the particle fields of a "particles" frame (gathered by name from a distributed solver)
PARTICLE_FIELDS = ("x", "v", "p", "rho", "kind", "gid")


def particles_frame(src) -> Frame:
    """The "particles" frame of every scene with a fluid (velocity, pressure, density, kind,
    gid at the positions): ``src`` is a serial Particles (its local rows; pressure up to date)
    or the dict of PARTICLE_FIELDS a distributed solver's gather_fields gives."""
    if isinstance(src, dict):
        x, v, p, rho, kind, gid = (src[k] for k in PARTICLE_FIELDS)
    else:
        n = src.n_local
        x, v, p, rho, kind, gid = (getattr(src, k)[:n] for k in PARTICLE_FIELDS)
    data = {"velocity": np.array(v, copy=True), "pressure": np.array(p, copy=True),
            "density": np.array(rho, copy=True), "kind": np.asarray(kind).astype(np.int32),
            "gid": np.asarray(gid).astype(np.int64)}
    return Frame("particles", np.array(x, copy=True), data)


def _distribute(solver, comm):
    """The solver itself, or its distributed twin over comm (default: all ranks of mpiexec)."""
    if comm is False or getattr(solver, "distributed", False):
        return solver
    if comm is None:
        from fluid.parallel import canonical_default, default_comm
        comm = default_comm()
        if comm is None and canonical_default():
            # --canonical in one process: the distributed solver on one rank, whose sums are
            # the same bits as on any other rank count (the serial one's agree to round-off)
            from mpi4py import MPI
            comm = MPI.COMM_WORLD
        if comm is None:
            return solver
    from fluid.parallel import ParallelSolver
    return ParallelSolver.from_serial(solver, comm)


def _on_rank0(sample):
    """A scene's sample() for one process, run on rank 0 over the gathered particles."""
    @functools.wraps(sample)
    def wrapper(self):
        if not getattr(self.solver, "distributed", False) or getattr(self, "_in_view", False):
            return sample(self)
        with self.root_view() as root:
            return sample(self) if root else {}
    return wrapper


def new_particles(fluid_pts: np.ndarray, wall_pts: np.ndarray, xsph: bool = False, wall_groups=None):
    """Particles with fluid rows first, then wall rows; gids in that order."""
    from fluid.particles import Particles
    nf, nw = len(fluid_pts), len(wall_pts)
    P = Particles(nf + nw, xsph=xsph)
    P.x[:nf] = fluid_pts
    P.x[nf:nf + nw] = wall_pts
    P.x0[: nf + nw] = P.x[: nf + nw]
    P.kind[:nf] = Kind.FLUID
    P.kind[nf:nf + nw] = Kind.BOUNDARY
    if wall_groups is not None:
        P.group[nf:nf + nw] = wall_groups
    P.gid[: nf + nw] = np.arange(nf + nw)
    return P
