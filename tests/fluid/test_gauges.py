"""Gauges on a block of still water: level at the surface, pressure rho g depth."""
import math

import numpy as np
import pytest

from cases.fluid_model import new_particles
from fluid.eos import TAIT
from fluid.gauges import Gauges, LevelGauge, PressureGauge
from fluid.geometry import box_walls, lattice
from fluid.hydrostatic import initialise
from fluid.solver import FluidConfig, FluidSolver


def test_level_and_pressure_gauges_at_rest():
    dx, H, W = 0.02, 0.4, 0.6
    P = new_particles(lattice((0, 0), (W, H), dx, 2), box_walls((0, 0), (W, 0.6), dx, 2, 3))
    cfg = FluidConfig(dim=2, dx=dx, c0=25.0)
    initialise(P, dx, 1, cfg.g, TAIT, cfg.rho0, cfg.c0, cfg.gamma, 2)
    gauges = Gauges(pressure=[PressureGauge("p_mid", (W / 2, H / 2, 0.0), radius=2 * cfg.h),
                              PressureGauge("p_moving", (0, 0, 0), radius=2 * cfg.h,
                                            path=lambda t: (W / 4, H / 4, 0.0))],
                    level=[LevelGauge("level", (W / 2, 0.0, 0.0), (0, 1, 0), 0.6),
                           LevelGauge("dry", (W / 2, 0.5, 0.0), (0, 1, 0), 0.05)],
                    h=cfg.h, dim=2)
    S = FluidSolver(cfg, P, gauges=gauges)
    g = S.sample_gauges()
    assert abs(g["level"] - H) < 0.5 * dx
    rho_g = cfg.rho0 * cfg.g
    assert abs(g["p_mid"] - rho_g * H / 2) < 0.01 * rho_g * H / 2
    assert abs(g["p_moving"] - rho_g * 3 * H / 4) < 0.01 * rho_g * 3 * H / 4
    assert np.isnan(g["dry"])  # no liquid on the line: no level


def test_gauges_take_no_part_in_sums():
    """Adding gauges changes nothing in the particle state."""
    dx = 0.05
    mk = lambda: new_particles(lattice((0, 0), (0.5, 0.3), dx, 2), box_walls((0, 0), (0.5, 0.5), dx, 2, 3))
    cfg = FluidConfig(dim=2, dx=dx, c0=20.0)
    A, B = mk(), mk()
    for P in (A, B):
        initialise(P, dx, 1, cfg.g, TAIT, cfg.rho0, cfg.c0, cfg.gamma, 2)
    s1 = FluidSolver(cfg, A)
    s2 = FluidSolver(cfg, B, gauges=Gauges(pressure=[PressureGauge("p", (0.25, 0.1, 0), 0.1)], h=cfg.h))
    for _ in range(20):
        s1.step()
        s2.step()
        s2.sample_gauges()
    assert np.array_equal(A.x[: A.n_local], B.x[: B.n_local])


def test_gauges_at_a_periodic_face_same_in_a_distributed_solver():
    """A distributed solver sums owned rows only (no periodic images): its gauges at and near
    the periodic face x = 0 must still read what the serial solver's do."""
    pytest.importorskip("mpi4py")
    from mpi4py import MPI

    from fluid.parallel import ParallelSolver

    dx, H, L = 0.05, 0.4, 1.0

    def solver(cls, **kw):
        P = new_particles(lattice((0, 0), (L, H), dx, 2), box_walls((0, 0), (L, 0.6), dx, 2, 3,
                                                                     sides=[(1, 0)]))
        cfg = FluidConfig(dim=2, dx=dx, c0=20.0, periodic=[(0, 0.0, L)])
        initialise(P, dx, 1, cfg.g, TAIT, cfg.rho0, cfg.c0, cfg.gamma, 2)
        gauges = Gauges(pressure=[PressureGauge(f"p{i}", (xg, 0.1, 0.0), radius=2 * cfg.h)
                                  for i, xg in enumerate((0.0, 0.02, 0.5, 0.99))],
                        level=[LevelGauge(f"level{i}", (xg, 0.0, 0.0), (0, 1, 0), 0.6)
                               for i, xg in enumerate((0.0, 0.02, 0.5, 0.99))],
                        h=cfg.h, dim=2)
        return cls(cfg, P, gauges=gauges, **kw)

    ser = solver(FluidSolver)
    par = solver(ParallelSolver, comm=MPI.COMM_SELF)
    for S in (ser, par):
        for _ in range(3):
            S.step()
    gs, gp = ser.sample_gauges(), par.sample_gauges()
    assert abs(gs["level0"] - H) < 0.5 * dx and abs(gs["level2"] - H) < 0.5 * dx
    for k in gs:
        assert gp[k] == pytest.approx(gs[k], rel=1e-9, abs=1e-9), k


def test_wide_gauges_and_gauges_outside_a_periodic_box():
    """Serial gauges summed the periodic images (ghost rows), which hold only the rows within
    r_c of a face: a gauge wider than r_c at the face missed rows across it (2536 Pa instead
    of 2475 Pa here), and a point outside the box found nothing (0 Pa, no level). Both must
    read the brute-force sum over every periodic image, as the distributed solver does."""
    from fluid.kernels import sigma, w

    dx, H, L = 0.05, 0.4, 1.0
    cfg = FluidConfig(dim=2, dx=dx, c0=20.0, periodic=[(0, 0.0, L)])
    pts = {"wide_face": ((0.0, 0.15, 0.0), 4 * cfg.h), "wide_in": ((0.3, 0.15, 0.0), 4 * cfg.h),
           "beyond_hi": ((1.3, 0.15, 0.0), 2 * cfg.h), "below_lo": ((-0.7, 0.15, 0.0), 2 * cfg.h)}

    def solver(cls, **kw):
        P = new_particles(lattice((0, 0), (L, H), dx, 2),
                          box_walls((0, 0), (L, 0.6), dx, 2, 3, sides=[(1, 0)]))
        initialise(P, dx, 1, cfg.g, TAIT, cfg.rho0, cfg.c0, cfg.gamma, 2)
        n = P.n_local
        P.rho[:n] *= 1 + 0.01 * np.sin(2 * np.pi * P.x[:n, 0] / L)  # p varies along the period
        gauges = Gauges(pressure=[PressureGauge(k, p, radius=r) for k, (p, r) in pts.items()],
                        level=[LevelGauge("level_out", (L + 0.3, 0.0, 0.0), (0, 1, 0), 0.6),
                               LevelGauge("level_in", (0.3, 0.0, 0.0), (0, 1, 0), 0.6)],
                        h=cfg.h, dim=2)
        return cls(cfg, P, gauges=gauges, **kw)

    ser = solver(FluidSolver)
    gs = ser.sample_gauges()
    P = ser.P
    n = P.n_local
    for name, (p, r) in pts.items():  # brute force over the rows and their images x +- L
        hg = 0.5 * r
        s = sigma(0, 2, hg)
        num = den = 0.0
        for j in range(n):
            for shift in (-L, 0.0, L):
                d = np.hypot(p[0] - P.x[j, 0] - shift, p[1] - P.x[j, 1])
                wj = w(0, d / hg, s) * P.m[j] / P.rho[j]
                num += P.p[j] * wj
                den += wj
        assert gs[name] == pytest.approx(num / den, rel=1e-12), name
    assert gs["beyond_hi"] == pytest.approx(gs["below_lo"], rel=1e-12) and gs["beyond_hi"] > 0
    assert gs["level_out"] == pytest.approx(gs["level_in"], rel=1e-12)
    assert abs(gs["level_out"] - H) < 0.5 * dx

    pytest.importorskip("mpi4py")
    from mpi4py import MPI

    from fluid.parallel import ParallelSolver

    gp = solver(ParallelSolver, comm=MPI.COMM_SELF).sample_gauges()
    for k in gs:
        assert gp[k] == pytest.approx(gs[k], rel=1e-9), k


@pytest.mark.parametrize("gauge", [
    PressureGauge("nan_point", (np.nan, 0.1, 0.0), 0.05),   # read 0 Pa
    PressureGauge("inf_radius", (0.5, 0.1, 0.0), np.inf),   # OverflowError in the search
    PressureGauge("xy_only", (0.5, 0.1), 0.05),
    LevelGauge("nan_base", (np.nan, 0.0, 0.0), (0, 1, 0), 0.5),
    LevelGauge("inf_length", (0.5, 0.0, 0.0), (0, 1, 0), np.inf)])
def test_non_finite_gauges_refused_with_their_name(gauge):
    with pytest.raises(ValueError, match=gauge.name):
        Gauges(pressure=[gauge] if isinstance(gauge, PressureGauge) else [],
               level=[gauge] if isinstance(gauge, LevelGauge) else [], h=0.01, dim=2)


def test_a_path_leaving_the_reals_is_refused_when_sampled():
    dx = 0.05
    P = new_particles(lattice((0, 0), (0.5, 0.3), dx, 2), box_walls((0, 0), (0.5, 0.5), dx, 2, 3))
    P.rho[:P.n_local] = 1000.0  # a state the solver takes (density and mass > 0)
    P.m[:P.n_local] = 1000.0 * dx * dx
    cfg = FluidConfig(dim=2, dx=dx, c0=20.0)
    g = Gauges(pressure=[PressureGauge("p", (0, 0, 0), 0.1, path=lambda t: (0.25, np.nan, 0.0))], h=cfg.h)
    S = FluidSolver(cfg, P, gauges=g)
    with pytest.raises(ValueError, match="'p'"):
        S.sample_gauges()


def test_level_search_finds_the_end_of_the_first_wet_run_in_four_calls():
    """level_of on analytic fills along a vertical line: the crossing of 1/2 to 1e-9 m with
    four calls of ``fill`` (one on the h/4 grid, three splits of the crossing's interval), the
    first of two crossings (a wet layer above the water is a splash, not the level: the largest
    was taken before), NaN for a dry line and the gauge's length for a line under water.
    A bisection to the same interval made 31 calls, each a neighbour query (a collective
    under MPI)."""
    g = Gauges(level=[LevelGauge("lv", (0.3, -1.0, 0.0), (0, 1, 0), 2.0)], h=0.05, dim=2)
    gauge = g.level[0]
    calls = []

    def front(y0, width=0.03):
        def fill(pts):
            calls.append(len(pts))
            return 0.5 * (1.0 - np.tanh((pts[:, 1] - y0) / width))
        return fill

    for y0 in (-0.731234, 0.0, 0.40001, 0.987):
        calls.clear()
        assert g.level_of(gauge, front(y0)) == pytest.approx(y0 + 1.0, abs=1e-9)
        assert len(calls) == 4 and calls[0] == int(2.0 / (0.25 * 0.05)) + 1
    two = lambda pts: np.maximum(front(-0.5)(pts), front(0.6)(pts) * (pts[:, 1] > 0.2))  # noqa: E731
    assert g.level_of(gauge, two) == pytest.approx(0.5, abs=1e-9)
    # the line starting in the air above the water: the end of the first wet run still
    air = Gauges(level=[LevelGauge("lv", (0.3, -0.2, 0.0), (0, 1, 0), 2.0)], h=0.05, dim=2)
    drop = lambda pts: np.where(pts[:, 1] < 0.2, 0.0, front(0.6)(pts))  # noqa: E731
    assert air.level_of(air.level[0], drop) == pytest.approx(0.8, abs=1e-9)
    assert math.isnan(g.level_of(gauge, lambda pts: np.full(len(pts), 0.2)))
    assert g.level_of(gauge, lambda pts: np.full(len(pts), 0.9)) == 2.0


def test_a_dry_pressure_gauge_reads_zero_and_a_droplet_is_not_the_level():
    """Review helper's cases. A pressure gauge with wall rows only in range (here at 2 kPa, as
    rows the water left behind keep them) read their pressure; now 0. A level gauge under a
    2 x 2 droplet 0.1 m above still water read the droplet's top (0.537 m for 0.4 m); now the
    water's surface."""
    dx, H, W = 0.02, 0.4, 0.6
    cfg = FluidConfig(dim=2, dx=dx, c0=25.0)
    drop = lattice((W / 2 - dx, H + 0.1), (W / 2 + dx, H + 0.1 + 2 * dx), dx, 2)
    P = new_particles(np.vstack([lattice((0, 0), (W, H), dx, 2), drop]), box_walls((0, 0), (W, 0.8), dx, 2, 3))
    initialise(P, dx, 1, cfg.g, TAIT, cfg.rho0, cfg.c0, cfg.gamma, 2, surface=H)
    n = P.n_local
    up = (P.kind[:n] == 0) & (P.x[:n, 1] > H)
    P.rho[:n][up], P.m[:n][up] = cfg.rho0, cfg.rho0 * dx * dx
    high = (P.kind[:n] != 0) & (P.x[:n, 1] > 0.6)
    P.rho[:n][high] = cfg.rho0 * 1.0032  # ~2 kPa left in the wall above the water
    gauges = Gauges(pressure=[PressureGauge("dry", (W, 0.7, 0.0), 2 * cfg.h)],
                    level=[LevelGauge("L", (0.1, 0.0, 0.0), (0, 1, 0), 0.7),
                           LevelGauge("under_drop", (W / 2, 0.0, 0.0), (0, 1, 0), 0.7)], h=cfg.h, dim=2)
    S = FluidSolver(cfg, P, gauges=gauges)
    assert S.P.p[:n][high].max() > 1500.0
    g = S.sample_gauges()
    assert g["dry"] == 0.0
    assert g["L"] == pytest.approx(H, abs=0.2 * dx)
    assert g["under_drop"] == pytest.approx(H, abs=0.2 * dx)
