"""Solver-level checks: momentum conservation, a quiet tank, the stability guards."""
import math

import numpy as np
import pytest

from cases.fluid_model import new_particles
from fluid.geometry import box_walls, lattice
from fluid.particles import Kind
from fluid.solver import FluidConfig, FluidSolver, StabilityError


def random_block(dim=2, n_side=12, dx=0.01, seed=0, xsph=False):
    rng = np.random.default_rng(seed)
    pts = lattice((0,) * dim, (n_side * dx,) * dim, dx, dim)
    pts[:, :dim] += 0.2 * dx * rng.uniform(-1, 1, size=(len(pts), dim))
    P = new_particles(pts, np.zeros((0, 3)), xsph=xsph)
    n = P.n_local
    P.rho[:n] = 1000.0 * (1 + 0.01 * rng.uniform(-1, 1, n))
    P.m[:n] = 1000.0 * dx**dim * (1 + 0.1 * rng.uniform(-1, 1, n))
    P.v[:n, :dim] = 0.1 * rng.standard_normal((n, dim))
    return P


@pytest.mark.parametrize("dim", [2, 3])
def test_pair_forces_conserve_momentum(dim):
    """Without walls and gravity, sum_i m_i a_i = 0 and sum_i m_i Drho... to round-off."""
    P = random_block(dim=dim, n_side=10 if dim == 3 else 20, xsph=True)
    cfg = FluidConfig(dim=dim, dx=0.01, c0=20.0, g=0.0, alpha=0.1, beta=0.2, xsph=0.5, delta=0.1)
    S = FluidSolver(cfg, P)
    n = P.n_local
    F = (P.m[:n, None] * P.a[:n]).sum(axis=0)
    scale = np.abs(P.m[:n, None] * P.a[:n]).sum()
    assert np.all(np.abs(F) < 1e-13 * scale)
    mom0 = S.momentum()
    for _ in range(20):
        S.step()
    assert np.allclose(S.momentum(), mom0, rtol=0, atol=1e-13 * np.abs(P.m[:n, None] * P.v[:n]).sum())


def tank(dx=0.05, H=0.5, W=1.0, **kw):
    from fluid.eos import TAIT
    from fluid.hydrostatic import initialise
    water = lattice((0, 0), (W, H), dx, 2)
    walls = box_walls((0, 0), (W, 1.5 * H), dx, 2, 3)
    P = new_particles(water, walls)
    cfg = FluidConfig(dim=2, dx=dx, c0=25.0, alpha=0.1, delta=0.1, **kw)
    initialise(P, dx, 1, cfg.g, TAIT, cfg.rho0, cfg.c0, cfg.gamma, 2)
    return cfg, P


def test_quiescent_tank_stays_quiet():
    cfg, P = tank()
    S = FluidSolver(cfg, P)
    while S.t < 0.5:
        S.step()
    n = P.n_local
    f = P.kind[:n] == Kind.FLUID
    vmax = np.sqrt(np.max(np.einsum("ij,ij->i", P.v[:n][f], P.v[:n][f])))
    assert vmax < 0.01 * math.sqrt(9.81 * 0.5)


def test_guard_non_finite():
    cfg, P = tank()
    S = FluidSolver(cfg, P)
    S.step()
    k = int(np.nonzero(P.kind[: P.n_local] == Kind.FLUID)[0][5])
    P.v[k, 0] = np.nan
    # the NaN reaches the neighbours within the step: the guard names the first bad row
    with pytest.raises(StabilityError, match=r"step 2, t = .*particle gid \d+ \((fluid|boundary)\).*non-finite"):
        S.step()
    good = S.last_good_state()
    assert np.all(np.isfinite(good["p_x"]))


def test_guard_leaving_domain():
    cfg, P = tank(domain=((-0.5, -0.5, -1), (1.5, 1.0, 1)))
    S = FluidSolver(cfg, P)
    k = int(np.nonzero(P.kind[: P.n_local] == Kind.FLUID)[0][0])
    P.x[k, 1] = 5.0
    with pytest.raises(StabilityError, match="left the domain"):
        S.step()


def test_guard_dt_floor():
    cfg, P = tank()
    S = FluidSolver(cfg, P)
    k = int(np.nonzero(P.kind[: P.n_local] == Kind.FLUID)[0][0])
    P.v[k, 0] = 1e6  # dt collapses
    with pytest.raises(StabilityError, match="fell below dt_floor"):
        S.step()
        S.step()


def test_bad_option_named():
    with pytest.raises(ValueError, match="'cfl' = 2.0"):
        FluidConfig(cfl=2.0).check()


@pytest.mark.parametrize("name, value", [("alpha", math.nan), ("delta", math.nan), ("skin", -0.1),
                                         ("h_factor", 0.0), ("gamma", 1.0), ("dt_floor", math.nan),
                                         ("varphi", -1.0), ("c0", math.inf), ("p0", math.nan),
                                         ("periodic", [(3, 0.0, 1.0)])])
def test_bad_option_refused_with_its_name_nan_included(name, value):
    # NaN fails every comparison: an option tested for its forbidden range would let it through
    with pytest.raises(ValueError, match=f"'{name}'"):
        FluidConfig(**{name: value}).check()


def test_failed_step_keeps_the_clock_of_its_last_good_state():
    cfg, P = tank()
    S = FluidSolver(cfg, P)
    S.step()
    t1, dt1 = S.t, S.dt
    k = int(np.nonzero(P.kind[: P.n_local] == Kind.FLUID)[0][5])
    P.v[k, 0] = np.nan
    with pytest.raises(StabilityError):
        S.step()
    good = S.last_good_state()
    assert int(good["steps"]) == 1 and float(good["t"]) == t1 and float(good["dt"]) == dt1


def test_hook_accelerations_enter_the_force_limit():
    """A force hook (a coupling's contact force) adds accelerations after the momentum stage:
    the next time step must see them."""
    cfg, P = tank()
    S = FluidSolver(cfg, P)
    dt_free = S.dt
    k = int(np.nonzero(P.kind[: P.n_local] == Kind.FLUID)[0][0])
    a_hook = 1e4 * 9.81

    def hook(solver):
        solver.P.a[k, 1] += a_hook

    S.add_force_hook(hook)
    expect = cfg.cfl * math.sqrt(S.h / a_hook)
    assert S.dt < dt_free and S.dt == pytest.approx(expect, rel=0.01)
    S.step()
    assert S.dt == pytest.approx(cfg.cfl * math.sqrt(S.h / a_hook), rel=0.01)


def test_rebuild_margin_counts_the_acceleration():
    """A row at rest under a strong acceleration, already 0.15 h from where the lists were
    built: this step moves it dt^2 a/2 more, past skin/2 = 0.2 h, so the step must rebuild
    first (a margin of the velocity alone is zero here)."""
    cfg, P = tank()
    S = FluidSolver(cfg, P)
    fl = np.nonzero(P.kind[: P.n_local] == Kind.FLUID)[0]
    k = int(fl[len(fl) // 2])
    a_hook = 300.0 * 9.81

    def hook(solver):
        solver.P.a[k, 0] += a_hook

    S.add_force_hook(hook)
    P.v[: P.n_local] = 0.0
    P.x[k, 0] += 0.15 * S.h
    assert 0.5 * S.dt**2 * a_hook > 0.05 * S.h  # the step takes the row past skin/2
    builds = S.search.builds
    S.step()
    assert S.search.builds == builds + 1
