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
    gid = int(P.gid[k])
    P.v[k, 0] = np.nan
    # the NaN reaches the neighbours' density and velocity within the step; only the row it
    # started in has a bad position, and the guard names that one (it named the first bad row,
    # a wall row's density: review helper)
    with pytest.raises(StabilityError, match=rf"step 2, t = .*particle gid {gid} \(fluid\).*non-finite position"):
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


def test_guard_dt_floor_holds_for_a_step_given_by_the_caller():
    """A caller may lower solver.dt (a coupling's agreed step): below the floor it stops (a
    step shrunk by 0.7 each time reached 7e-10 x the first with no stop; review helper)."""
    cfg, P = tank(dt_floor=0.01)
    S = FluidSolver(cfg, P)
    dt0 = S.dt
    with pytest.raises(StabilityError, match=r"the time step given, .* is below dt_floor = 0\.01"):
        for i in range(60):
            S.dt = dt0 * 0.7 ** i
            S.step()
    assert S.steps == 13  # 0.7^13 = 0.0097


def test_guard_leaves_a_periodic_axis_to_the_period():
    """A domain equal to the period on a periodic axis: water crossing the period's face is
    wrapped at the next list build, not 'left the domain' (it stopped at x = 0.4001 of 0.4)."""
    dx, L = 0.02, 0.4
    P = new_particles(lattice((0, 0), (L, L), dx, 2), np.zeros((0, 3)))
    n = P.n_local
    P.rho[:n], P.m[:n], P.v[:n, 0] = 1000.0, 1000.0 * dx * dx, 0.5
    cfg = FluidConfig(dim=2, dx=dx, c0=10.0, g=0.0, alpha=0.05, periodic=[(0, 0.0, L), (1, 0.0, L)],
                      domain=((0.0, 0.0, -1.0), (L, L, 1.0)))
    S = FluidSolver(cfg, P)
    while S.t < 0.2:
        S.step()
    assert S.steps > 20 and np.all(np.isfinite(S.P.x[:n]))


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


@pytest.mark.parametrize("name, value", [
    ("shepard_every", -1), ("shepard_every", 2.5), ("shepard_every", math.nan),  # every step / every 5 / never
    ("domain", ((math.nan, -1.0, -1.0), (2.0, 2.0, 2.0))),  # a NaN bound guards nothing
    ("domain", ((0.0, 0.0, 0.0), (-1.0, 1.0, 1.0))),         # every particle outside at once
    ("domain", ((0.0, 0.0), (1.0, 1.0))),                    # the guard reads z past the end
    ("periodic", [(0.7, 0.0, 1.0)]),                         # taken as axis 0
    ("periodic", [(0, 0.0, math.inf)])])                     # positions wrapped by mod inf
def test_bad_shepard_domain_and_periodic_refused(name, value):
    with pytest.raises(ValueError, match=f"'{name}'"):
        FluidConfig(**{name: value}).check()


def test_unbounded_domain_axes_and_integer_options_pass():
    FluidConfig(shepard_every=np.int64(3), periodic=[(np.int64(0), 0, 1.0)],
                domain=((-1.0, -np.inf, -1), (2, np.inf, 1))).check()


def test_numpy_scalars_are_numbers_too():
    FluidConfig(dx=np.float32(0.01), c0=np.int64(20), alpha=np.float64(0.02)).check()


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


def xsph_periodic_solver():
    P = random_block(dim=2, n_side=16, xsph=True)
    cfg = FluidConfig(dim=2, dx=0.01, c0=20.0, g=0.0, alpha=0.1, xsph=0.5, periodic=[(0, 0.0, 0.16)])
    return FluidSolver(cfg, P)


def test_last_good_state_is_the_whole_state_the_step_started_from():
    """With XSPH the drift reads dx_xsph of the step before: the last good state must hold
    that one too (it held the failed step's), so that it continues as the state itself."""
    S = xsph_periodic_solver()
    for _ in range(5):
        S.step()
    start = S.P.state()
    builds = S.search.builds
    S.step()
    assert S.search.builds == builds  # the same rows in the same order
    good = S.last_good_state()
    assert sorted(k for k in good if k.startswith("p_")) == sorted(start)
    for k in ["p_dx_xsph"] + list(start):  # the one the restarted drift reads first
        assert np.array_equal(good[k], start[k]), k


def test_last_good_state_after_the_rows_were_reordered():
    """The last-good copy leaves the arrays no step changes (gid, kind, group, x0, m) alone
    while the rows keep their order; after a list build reordered them it must take them
    again, and after a migration or load_state too (Particles.layout)."""
    S = xsph_periodic_solver()
    P = S.P
    for _ in range(3):
        S.step()
    for force_build in (True, False, False):
        if force_build:
            S.search.x_build = np.zeros((0, 3))  # this step rebuilds and sorts the rows by cell
        layout = P.layout
        S.step()
        assert (P.layout != layout) == force_build
        start = P.state()
        S.step()
        good = S.last_good_state()
        for k in start:
            assert np.array_equal(good[k], start[k]), k
    st = S.state()
    order = np.roll(np.arange(P.n_local), 7)
    for k in list(st):
        if k.startswith("p_"):
            st[k] = st[k][order]
    S.load_state(st)
    start = P.state()
    S.step()
    good = S.last_good_state()
    for k in start:
        assert np.array_equal(good[k], start[k]), k


def test_last_good_state_of_a_step_stopped_in_its_list_build():
    """A step stopped (Ctrl-C, an error) in its list build, after the rows were reordered:
    the last good state must still be one state, row by row (it mixed the rows' gid, mass and
    kind in the new order with positions and velocities in the old one)."""
    S = xsph_periodic_solver()
    for _ in range(3):
        S.step()
    start = S.P.state()
    clock = (S.t, S.steps, S.dt)

    def stop(P):
        raise KeyboardInterrupt

    S.search.x_build = np.zeros((0, 3))  # this step rebuilds (as after a restart file)
    S.walls.reindex = stop                # called after the rows were sorted by cell
    with pytest.raises(KeyboardInterrupt):
        S.step()
    assert not np.array_equal(S.P.gid[: S.P.n_local], start["p_gid"])  # rows were reordered
    good = S.last_good_state()
    for k in start:
        assert np.array_equal(good[k], start[k]), k
    assert (float(good["t"]), int(good["steps"]), float(good["dt"])) == clock


def test_a_larger_state_loaded_is_read_from_its_own_arrays():
    """load_state of more rows than the solver holds grows the particle arrays: the first
    step's motion bound read dx_xsph from the old, shorter array (past its end)."""
    big = xsph_periodic_solver()
    st = big.state()
    n = len(st["p_gid"])
    st["p_dx_xsph"][:] = 0.0
    st["p_dx_xsph"][n - 1] = (0.0, 123.0, 0.0)  # a row past the small solver's capacity
    P = random_block(dim=2, n_side=12, xsph=True)
    small = FluidSolver(FluidConfig(dim=2, dx=0.01, c0=20.0, g=0.0, alpha=0.1, xsph=0.5,
                                    periodic=[(0, 0.0, 0.16)]), P)
    assert P.capacity < n
    small.load_state(st)
    assert small._max_motion()[2] == 123.0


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


def test_periodic_uniform_flow_stays_uniform():
    """A fully periodic box moving at U: particles wrap, count and mass kept, flow unchanged."""
    dx, L = 0.02, 0.4
    P = new_particles(lattice((0, 0), (L, L), dx, 2), np.zeros((0, 3)))
    n = P.n_local
    P.rho[:n] = 1000.0
    P.m[:n] = 1000.0 * dx * dx
    P.v[:n, 0] = 0.5
    cfg = FluidConfig(dim=2, dx=dx, c0=10.0, g=0.0, alpha=0.05, delta=0.1,
                      periodic=[(0, 0.0, L), (1, 0.0, L)])
    S = FluidSolver(cfg, P)
    m0 = P.m[:n].sum()
    while S.t < 1.0:  # more than one crossing of the box
        S.step()
    assert P.n_local == n and abs(P.m[:n].sum() - m0) < 1e-12 * m0
    assert np.allclose(P.v[:n, 0], 0.5, atol=1e-9) and np.allclose(P.v[:n, 1], 0.0, atol=1e-9)
    assert np.allclose(P.rho[:n], 1000.0, rtol=1e-9)
    S.search.build(P)  # wrapped back into the box at each build
    assert P.x[:n, 0].min() >= 0.0 and P.x[:n, 0].max() < L


def test_moving_wall_follows_its_path():
    from fluid.boundaries import Translation, Walls
    cfg, P = tank(dx=0.05)
    n = P.n_local
    wall = P.kind[:n] == Kind.BOUNDARY
    P.group[:n][wall] = 0
    A, w = 0.01, 2.0
    walls = Walls()
    walls.add(0, Translation(lambda t: (A * np.sin(w * t), 0, 0), lambda t: (A * w * np.cos(w * t), 0, 0)))
    S = FluidSolver(cfg, P, walls=walls)
    for _ in range(50):
        S.step()
    n = P.n_local
    wall = P.kind[:n] == Kind.BOUNDARY
    assert np.allclose(P.x[:n][wall, 0] - P.x0[:n][wall, 0], A * np.sin(w * S.t), atol=1e-14)
    assert np.allclose(P.v[:n][wall, 0], A * w * np.cos(w * S.t), atol=1e-14)


def test_shepard_filter_keeps_uniform_density_and_smooths_noise():
    dx, L = 0.02, 0.4
    P = new_particles(lattice((0, 0), (L, L), dx, 2), np.zeros((0, 3)))
    n = P.n_local
    rng = np.random.default_rng(4)
    P.m[:n] = 1000.0 * dx * dx
    P.rho[:n] = 1000.0 * (1 + 0.01 * rng.standard_normal(n))
    cfg = FluidConfig(dim=2, dx=dx, c0=10.0, g=0.0, alpha=0.0, shepard_every=1,
                      periodic=[(0, 0.0, L), (1, 0.0, L)])
    S = FluidSolver(cfg, P)
    s0 = np.std(P.rho[:n])
    S.step()
    assert np.std(P.rho[:n]) < 0.5 * s0
    assert abs(np.mean(P.rho[:n]) - 1000.0) < 1.0


def test_density_diffusion_conserves_volume_and_smooths():
    """delta-SPH (Molteni & Colagrossi 2009): sum_i V_i D_i = 0 (pairwise antisymmetric), and it
    lowers a density bump; with g = 0 its hydrostatic correction vanishes."""
    P = random_block(dim=2, n_side=20)
    n = P.n_local
    P.v[:n] = 0.0  # only the diffusion term is left in D rho / Dt
    x_c = P.x[:n, :2].mean(axis=0)
    bump = np.exp(-np.sum((P.x[:n, :2] - x_c) ** 2, axis=1) / (0.03**2))
    P.rho[:n] = 1000.0 * (1 + 0.01 * bump)
    cfg = FluidConfig(dim=2, dx=0.01, c0=20.0, g=0.0, delta=0.1)
    FluidSolver(cfg, P)  # the first rates are computed on construction
    V = P.m[:n] / P.rho[:n]
    assert abs(np.sum(V * P.drho[:n])) < 1e-12 * np.sum(np.abs(V * P.drho[:n]))
    peak = int(np.argmax(bump))
    assert P.drho[peak] < 0.0  # the peak comes down
    # without diffusion and at rest there is no rate at all
    cfg0 = FluidConfig(dim=2, dx=0.01, c0=20.0, g=0.0, delta=0.0)
    FluidSolver(cfg0, P)
    assert np.all(P.drho[:n] == 0.0)


def test_xsph_correction_conserves_momentum_and_smooths_velocity():
    """XSPH (eq. 4): sum_i m_i dx_i = 0 and the correction points towards the neighbours' mean."""
    P = random_block(dim=2, n_side=20, xsph=True)
    n = P.n_local
    cfg = FluidConfig(dim=2, dx=0.01, c0=20.0, g=0.0, xsph=0.5)
    FluidSolver(cfg, P)
    d = P.dx_xsph[:n]
    assert np.all(np.abs((P.m[:n, None] * d).sum(axis=0)) < 1e-13 * np.abs(P.m[:n, None] * d).sum())
    # a particle faster than its neighbours is slowed down: dx . (v_i - <v>) < 0 for most
    vbar = P.v[:n].mean(axis=0)
    assert np.mean(np.einsum("ij,ij->i", d, P.v[:n] - vbar) < 0) > 0.9


@pytest.mark.parametrize("approach", [True, False])
def test_artificial_viscosity_acts_on_approaching_pairs_only(approach):
    """eq. 3: Pi_ij > 0 only when v_ij . x_ij < 0; it then pushes the pair apart symmetrically."""
    dx = 0.01
    pts = np.array([[0.0, 0.0, 0.0], [0.8 * dx, 0.0, 0.0]])
    accs = []
    for alpha in (0.0, 1.0):
        P = new_particles(pts, np.zeros((0, 3)))
        P.rho[:2] = 1000.0
        P.m[:2] = 1000.0 * dx * dx
        s = 1.0 if approach else -1.0
        P.v[0, 0], P.v[1, 0] = 0.5 * s, -0.5 * s
        FluidSolver(FluidConfig(dim=2, dx=dx, c0=20.0, g=0.0, alpha=alpha, beta=2.0 * alpha), P)
        order = np.argsort(P.gid[:2])
        accs.append(P.a[:2][order].copy())
    extra = accs[1] - accs[0]
    if approach:
        assert extra[0, 0] < 0 and extra[1, 0] > 0           # pushed apart
        assert abs(extra[0, 0] + extra[1, 0]) < 1e-12 * abs(extra[0, 0])  # equal masses: symmetric
    else:
        assert np.all(extra == 0.0)


def test_wall_density_follows_the_fluid_only():
    """Dynamic boundary particles (Crespo et al. 2007): a wall row's D rho/Dt sums over its fluid
    neighbours only. Walls that deform among themselves (the wave floor, whose rows follow the
    orbits of their own labels) would otherwise change their density with the truncated
    kernel's divergence of their prescribed motion: the floor of stokes-73.5 reached 1175 kg/m^3
    (480 kPa, hydrostatic 60 kPa) within 3 periods and set the time step."""
    dx = 0.01
    fluid = lattice((0, 0), (0.2, 0.1), dx, 2)
    wall = lattice((0, -0.06), (0.2, 0.0), dx, 2)
    P = new_particles(fluid, wall)
    n = P.n_local
    P.rho[:n] = 1000.0
    P.m[:n] = 1000.0 * dx * dx
    cfg = FluidConfig(dim=2, dx=dx, c0=20.0, g=0.0, delta=0.0)
    S = FluidSolver(cfg, P)  # sorts the rows
    w = np.nonzero(P.kind[:n] == Kind.BOUNDARY)[0]
    f = np.nonzero(P.kind[:n] == Kind.FLUID)[0]
    P.v[w, 0] = 0.5 * P.x[w, 1]  # the wall rows shear and stretch among themselves
    P.v[w, 1] = 0.3 * P.x[w, 0]
    S._continuity()
    # wall rows far from the fluid (beyond the support 2h) have no rate at all ...
    far = w[P.x[w, 1] < -2 * S.h - 1e-12]
    assert len(far) > 0 and np.all(P.drho[far] == 0.0)
    # ... the rows within reach of the fluid see the fluid's part of the field only
    P.v[f, 0] = 0.5 * P.x[f, 1]
    P.v[f, 1] = 0.3 * P.x[f, 0]
    S._continuity()
    near = np.setdiff1d(w, far)
    assert np.max(np.abs(P.drho[near])) > 0.0  # the field has a divergence that the sums see
    assert np.all(P.drho[far] == 0.0)
    P.v[w] = 0.0
    P.v[f] = 0.0
    P.v[f, 1] = -0.1  # fluid moving down onto a fixed wall compresses the wall rows it reaches
    S._continuity()
    top = w[P.x[w, 1] > -dx]
    assert np.all(P.drho[top] > 0.0) and np.all(P.drho[far] == 0.0)


def test_a_spacing_too_fine_for_the_memory_stops_before_allocating():
    """check_memory: a solver of 1e11 rows needs far more than any machine here; refused with
    the count, the spacing and the allowed count (the runner turns it into a parameter error:
    tests/cases/test_run_edges.py). The estimate itself: 2.2 kB per row in 3D at h = 1.3 dx."""
    from fluid.solver import check_memory, memory_estimate
    cfg = FluidConfig(dim=3, dx=1e-4)
    assert memory_estimate(cfg, 1000) / 1000 == pytest.approx(200 + 16 * 4 / 3 * math.pi * 3.12 ** 3)
    with pytest.raises(MemoryError, match=r"fluid: 100000000000 particles at dx = 0.0001 m need about .* GiB, "
                                          r"more than this machine's .* GiB; allowed: about \d+ particles"):
        check_memory(cfg, 10 ** 11)
    check_memory(cfg, 10 ** 5)  # the bench's size passes


@pytest.mark.parametrize("field, row, value, words", [
    ("x", 3, (np.nan, 0.1, 0.0), r"gid 3 .* has x = \[nan, 0.1, 0.0\]; allowed: finite"),
    ("v", 3, (np.inf, 0.0, 0.0), r"gid 3 .* has v = \[inf"),
    ("m", 3, np.nan, r"gid 3 .* has m = nan; allowed: a finite number > 0"),
    ("m", 3, -1.0, r"has m = -1.0"),
    ("rho", 3, 0.0, r"has rho = 0.0"),
    ("kind", 3, 7, r"has kind = 7; allowed: 0 \(fluid\), 1 \(boundary\) or 2 \(gauge\)"),
])
def test_a_start_the_solver_cannot_take_is_refused_by_particle(field, row, value, words):
    """A NaN position failed in the neighbour search asking for a bug report; a NaN mass or a
    zero density at step 1 as an instability of another particle at t = nan; a negative mass
    or an unknown kind ran."""
    cfg, P = tank()
    getattr(P, field)[row] = value
    with pytest.raises(ValueError, match=words):
        FluidSolver(cfg, P)


def test_no_rows_a_start_outside_the_domain_and_a_doubled_periodic_axis_are_refused():
    from fluid.particles import Particles
    with pytest.raises(ValueError, match="no particles"):
        FluidSolver(FluidConfig(dim=2, dx=0.05), Particles(0))
    cfg, P = tank()
    cfg.domain = ((0.0, 0.0, -1.0), (0.1, 0.1, 1.0))
    with pytest.raises(ValueError, match="inside the domain .* at the start"):
        FluidSolver(cfg, P)
    cfg, P = tank()
    cfg.periodic = [(0, 0.0, 1.0), (0, 0.0, 1.0)]
    with pytest.raises(ValueError, match="an axis listed twice"):
        FluidSolver(cfg, P)


def test_gauges_take_the_solvers_kernel_or_refuse_another():
    """Gauges(...) averaged with the cubic spline at h = 1 m in 2D unless told otherwise: NaN
    levels in a 5 cm tank. Left None, the solver sets its own; given, they must match."""
    from fluid.gauges import Gauges, LevelGauge
    cfg, P = tank()
    g = Gauges(level=[LevelGauge("lv", (0.5, 0.0, 0.0), (0, 1, 0), 1.0)])
    S = FluidSolver(cfg, P, gauges=g)
    assert (g.h, g.dim) == (cfg.h, 2)
    level = S.sample_gauges()["lv"]
    assert abs(level - 0.5) < 0.5 * cfg.dx
    cfg, P = tank()
    with pytest.raises(ValueError, match=r"gauges: field 'h' = 1.0 differs from the solver's"):
        FluidSolver(cfg, P, gauges=Gauges(level=[LevelGauge("lv", (0.5, 0.0, 0.0), (0, 1, 0), 1.0)], h=1.0))


def test_gauge_and_wall_motion_inputs_are_refused_by_name():
    """A None radius raised TypeError; a 2D gauge at z = 0.5 read 0 Pa; a level gauge looking
    down from the air returned its whole length; a path of 2 values failed in a reshape with
    no name; a wall motion returning NaN stopped as an instability of a particle at t = nan,
    one returning a scalar moved a 2D scene's walls off the plane."""
    from fluid.boundaries import Translation, Walls
    from fluid.gauges import Gauges, LevelGauge, PressureGauge
    with pytest.raises(ValueError, match="pressure gauge 'p': radius None"):
        Gauges(pressure=[PressureGauge("p", (0.5, 0.1, 0.0), None)])
    with pytest.raises(ValueError, match="level gauge 'l': needs a finite length"):
        Gauges(level=[LevelGauge("l", (0.5, 0.0, 0.0), "up", 1.0)])
    for gauges, words in [
        (Gauges(pressure=[PressureGauge("p", (0.5, 0.1, 0.5), 0.1)]), "off the plane"),
        (Gauges(level=[LevelGauge("l", (0.5, 0.6, 0.0), (0, -1, 0), 0.5)]), "points down"),
        (Gauges(level=[LevelGauge("l", (0.5, 0.0, 0.0), (0, 1, 0), 1e9)]), "at most 1e7"),
    ]:
        cfg, P = tank()
        with pytest.raises(ValueError, match=words):
            FluidSolver(cfg, P, gauges=gauges)
    cfg, P = tank()
    S = FluidSolver(cfg, P, gauges=Gauges(pressure=[PressureGauge("p", (0, 0, 0), 0.1,
                                                                  path=lambda t: (0.5, 0.1))]))
    with pytest.raises(ValueError, match="gauge 'p': point"):
        S.sample_gauges()
    for d, words in [(lambda t: (np.nan, 0.0, 0.0), "non-finite"), (lambda t: (0.0, 0.0, 1e-3), "off the plane"),
                     (lambda t: 0.01, "3-vectors")]:
        cfg, P = tank()
        n = P.n_local
        walls = Walls()
        P.group[:n][P.kind[:n] == Kind.BOUNDARY] = 1
        walls.add(1, Translation(d, lambda t: np.zeros(3)))
        with pytest.raises(ValueError, match=words):
            S = FluidSolver(cfg, P, walls=walls)
            S.step()


def test_a_row_on_the_domain_bound_and_a_massless_gauge_row_are_taken():
    """The start check takes the bounds as the guard does (a 2D domain from z = 0 held every
    row on its bound), and a gauge row may carry no mass."""
    cfg, P = tank()
    cfg.domain = ((-0.5, -0.5, 0.0), (1.5, 1.0, 1.0))
    FluidSolver(cfg, P)
    cfg, P = tank()
    P.kind[3], P.m[3] = Kind.GAUGE, 0.0
    FluidSolver(cfg, P)


def test_moving_walls_allocate_nothing_per_step():
    """Walls.move with a Translation: the broadcast add and the fancy-index scatter allocated
    about 24 bytes a wall row every step (10.8 kB for 446 rows; review helper)."""
    import tracemalloc
    from fluid.boundaries import Translation, Walls
    cfg, P = tank(dx=0.02)
    n = P.n_local
    P.group[:n][P.kind[:n] == Kind.BOUNDARY] = 0
    walls = Walls()
    walls.add(0, Translation(lambda t: (0.01 * math.sin(t), 0.0, 0.0), lambda t: (0.01 * math.cos(t), 0.0, 0.0)))
    S = FluidSolver(cfg, P, walls=walls)
    S.walls.move(S.P, 0.1)  # compiled
    tracemalloc.start()
    base = tracemalloc.get_traced_memory()[0]
    for k in range(5):
        S.walls.move(S.P, 0.1 + 0.01 * k)
    peak = tracemalloc.get_traced_memory()[1] - base
    tracemalloc.stop()
    rows = int((P.kind[:n] == Kind.BOUNDARY).sum())
    assert peak < 2 * 8 * rows, (peak, rows)  # well under one float per row


@pytest.mark.parametrize("kernel", ["cubic", "wendland"])
def test_artificial_viscosity_of_a_pair_is_eq_3(kernel):
    """The size of Pi_ij, not only its sign: two approaching rows (rho, c different), the extra
    acceleration of each is -m_j Pi_ij grad_i W_ij with Pi_ij = (-alpha c_ij phi_ij + beta
    phi_ij^2) / rho_ij, phi_ij = h v_ij.x_ij / (|x_ij|^2 + (varphi h)^2), c_ij and rho_ij the
    means (paper eq. 3), computed here from the kernel's dW/dq. A factor 2 on the alpha term
    (review mutation) passed every other fluid test but one time-step comparison."""
    from fluid.kernels import KERNELS, dw_dq, sigma
    dx = 0.01
    pts = np.array([[0.0, 0.0, 0.0], [0.9 * dx, 0.4 * dx, 0.0]])
    alpha, beta = 0.3, 1.7
    accs = []
    for a_, b_ in ((0.0, 0.0), (alpha, beta)):
        P = new_particles(pts, np.zeros((0, 3)))
        P.rho[:2] = (1000.0, 1010.0)
        P.m[:2] = (0.1, 0.13)
        P.v[0, :2], P.v[1, :2] = (0.4, 0.1), (-0.3, -0.2)
        cfg = FluidConfig(dim=2, dx=dx, c0=20.0, g=0.0, alpha=a_, beta=b_, kernel=kernel)
        FluidSolver(cfg, P)  # its constructor computes the accelerations
        order = np.argsort(P.gid[:2])
        accs.append(P.a[:2][order].copy())
        c = P.c[:2][order].copy()
    extra = accs[1] - accs[0]
    h = cfg.h_factor * dx
    xij = pts[0, :2] - pts[1, :2]
    vij = np.array([0.4, 0.1]) - np.array([-0.3, -0.2])
    r = np.linalg.norm(xij)
    assert vij @ xij < 0.0 and r < 2 * h
    phi = h * (vij @ xij) / (r * r + (cfg.varphi * h) ** 2)
    c_ij = 0.5 * (c[0] + c[1])
    assert c[1] > c[0] > 0.0  # the Tait sound speeds differ: the mean is used
    Pi = (-alpha * c_ij * phi + beta * phi * phi) / (0.5 * (1000.0 + 1010.0))
    s = sigma(KERNELS[kernel], 2, h)
    gradW = dw_dq(KERNELS[kernel], r / h, s) / h * xij / r  # grad_i W_ij
    assert extra[0, :2] == pytest.approx(-0.13 * Pi * gradW, rel=1e-9)
    assert extra[1, :2] == pytest.approx(+0.1 * Pi * gradW, rel=1e-9)
    assert np.all(extra[:, 2] == 0.0)


@pytest.mark.parametrize("kernel", ["cubic", "wendland"])
def test_density_diffusion_is_the_delta_sph_term_and_spares_the_hydrostatic_field(kernel):
    """The size of the delta-SPH term, not only its sign (Molteni & Colagrossi 2009 with the
    dynamic density of Fourtakas et al. 2019, forces.py docstring): at rest, D_i = delta h c0
    sum_j 2 (rho_ji - rho^H_ji) (x_ji.grad_i W_ij) / (|x_ij|^2 + eta^2) V_j, rho^H_ji =
    rho0 g.x_ji / c0^2, eta^2 = 0.01 h^2, computed here from the kernel's dW/dq; and a density
    that grows linearly with depth at rho0 g / c0^2 is not diffused at all. Halving the
    coefficient or dropping rho^H (review mutations) passed every fluid test before."""
    from fluid.kernels import KERNELS, dw_dq, sigma
    dx, c0, delta, rho0, g = 0.01, 20.0, 0.1, 1000.0, 9.81
    rng = np.random.default_rng(11)
    pts = lattice((0, 0), (8 * dx, 8 * dx), dx, 2)
    pts[:, :2] += 0.25 * dx * rng.uniform(-1, 1, (len(pts), 2))
    m = 1000.0 * dx * dx * (1 + 0.1 * rng.uniform(-1, 1, len(pts)))
    y = pts[:, 1]
    fields = {"random": rho0 * (1 + 0.01 * rng.uniform(-1, 1, len(pts))),
              "hydrostatic": rho0 * (1 + g * (1.0 - y) / c0 ** 2)}
    cfg = FluidConfig(dim=2, dx=dx, c0=c0, g=g, delta=delta, alpha=0.0, kernel=kernel)
    h = cfg.h_factor * dx
    s = sigma(KERNELS[kernel], 2, h)
    gvec = np.array([0.0, -g])
    for name, rho in fields.items():
        rates = {}
        for dl in (0.0, delta):
            P = new_particles(pts, np.zeros((0, 3)))
            P.rho[:len(pts)] = rho
            P.m[:len(pts)] = m
            FluidSolver(FluidConfig(**{**cfg.__dict__, "delta": dl}), P)
            order = np.argsort(P.gid[:len(pts)])
            rates[dl] = P.drho[:len(pts)][order].copy()
        assert np.all(rates[0.0] == 0.0)  # at rest without diffusion: no rate
        D = rates[delta]
        xij = pts[:, None, :2] - pts[None, :, :2]
        r = np.linalg.norm(xij, axis=2)
        near = (r > 0) & (r < 2 * h)
        q = np.where(near, r / h, 0.0)
        dWdr = np.array([[dw_dq(KERNELS[kernel], qq, s) for qq in row] for row in q]) / h
        gradW = np.where(near[..., None], dWdr[..., None] * xij / np.where(near, r, 1.0)[..., None], 0.0)
        x_ji_gradW = np.einsum("ijk,ijk->ij", -xij, gradW)
        rho_ji = rho[None, :] - rho[:, None]
        rho_H_ji = rho0 * np.einsum("k,ijk->ij", gvec, -xij) / c0 ** 2
        V = m / rho
        ref = delta * h * c0 * np.sum(2 * (rho_ji - rho_H_ji) * x_ji_gradW / (r ** 2 + 0.01 * h * h)
                                      * V[None, :] * near, axis=1)
        if name == "random":
            scale = np.abs(ref).max()
            assert scale > 0 and np.abs(D - ref).max() < 1e-9 * scale
        else:
            # rho_ji - rho^H_ji = 0 for every pair: the term vanishes to round-off
            assert np.abs(ref).max() < 1e-9 and np.abs(D).max() < 1e-9


def test_a_step_is_kick_drift_kick_with_the_xsph_drift():
    """One step against integrator.py's stages written out: x^{n+1} = x^n + dt (v^n + dt/2 a^n
    + dx_xsph^n) and v^{n+1} = v^n + dt/2 (a^n + a^{n+1}) on every fluid row. An XSPH
    correction added without its dt (x += dt v + dx_xsph, a velocity taken as a displacement)
    was caught only by chance, through a list build it caused elsewhere."""
    S = xsph_periodic_solver()
    for _ in range(3):
        S.step()
    P = S.P

    def fluid_rows():  # by gid: a list build in the step may reorder the rows
        n = P.n_local
        rows = np.nonzero(P.kind[:n] == Kind.FLUID)[0]
        return rows[np.argsort(P.gid[rows])]
    r = fluid_rows()
    x, v, a, d = P.x[r].copy(), P.v[r].copy(), P.a[r].copy(), P.dx_xsph[r].copy()
    assert np.max(np.abs(d)) > 1e-3 * np.max(np.abs(v))  # the correction is there to miss
    dt = S.dt
    S.step()
    r = fluid_rows()
    e = P.x[r] - (x + dt * (v + 0.5 * dt * a + d))
    e[:, 0] -= 0.16 * np.round(e[:, 0] / 0.16)  # a build wraps rows by the period
    assert np.max(np.abs(e)) < 1e-15
    assert np.allclose(P.v[r], v + 0.5 * dt * (a + P.a[r]), rtol=0, atol=1e-13)
