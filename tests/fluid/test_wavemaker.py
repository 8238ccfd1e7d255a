"""The wave maker (fluid/wavemaker.py): ramp, boundary orbit, periodic wrap, developed start,
and the floor following its orbit inside the solver."""
import math

import numpy as np
import pytest
from scipy.integrate import quad

from fluid import eos
from fluid.boundaries import Walls
from fluid.geometry import box_walls, lattice
from fluid.hydrostatic import initialise
from fluid.particles import Kind, Particles
from fluid.solver import FluidConfig, FluidSolver
from fluid.stokes import StokesError, StokesWave
from fluid.wavemaker import WaveMaker, developed_start, ramp, twin_ramp_times


def labels_2d(xs, ys):
    X, Y = np.meshgrid(xs, ys)
    out = np.zeros((X.size, 3))
    out[:, 0], out[:, 1] = X.ravel(), Y.ravel()
    return out


def test_ramp_shape_and_integral():
    Tr = 3.0
    assert ramp(0.0, Tr) == (0.0, 0.0, 0.0)
    r, rd, R2 = ramp(Tr, Tr)
    assert (r, rd) == (1.0, 0.0) and R2 == pytest.approx(0.375 * Tr, rel=1e-14)
    for t in (0.3, 1.1, 1.5, 2.9, 4.0, 7.5):
        r, rd, R2 = ramp(t, Tr)
        e = 1e-6
        assert rd == pytest.approx((ramp(t + e, Tr)[0] - ramp(t - e, Tr)[0]) / (2 * e), abs=1e-7)
        assert R2 == pytest.approx(quad(lambda s: ramp(s, Tr)[0] ** 2, 0.0, t, limit=200)[0], rel=1e-9)
        assert 0.0 <= r <= 1.0
    assert ramp(1.5, Tr)[0] == pytest.approx(0.5)
    assert ramp(5.0, 0.0) == (1.0, 0.0, 5.0)  # no ramp: full wave, drift from t = 0


def test_full_amplitude_after_ramp_is_the_wave_with_a_drift_lag():
    """After the ramp the maker moves labels like the undisturbed wave, except that the drift
    has lost int_0^Tr (1 - r^2) dt = 5 Tr/8 of time."""
    w = StokesWave(4.0, L=73.5, deep=True)
    Tr = 2 * w.T
    wm = WaveMaker(w, dim=2, t_ramp=Tr)
    x0 = labels_2d(np.linspace(0, 73.5, 7), [-6.0625, -6.1875, -6.3125])
    t = 3.3 * w.T
    X = np.empty_like(x0)
    V = np.empty_like(x0)
    wm.evaluate(t, x0, X, V)
    Xw, Vw = w.lagrangian(x0, t, ramp_sq_integral=t - 0.625 * Tr, dim=2)
    assert np.allclose(X, Xw, atol=1e-12) and np.allclose(V, Vw, atol=1e-12)
    # floor orbit amplitude ~ a e^{k z0}: the floor really moves (tank shallower than L/2)
    Z = np.array([wm.lagrangian(x0[:1], ti)[0][0, 1] for ti in np.linspace(t, t + w.T, 200)])
    assert 0.5 * np.ptp(Z) == pytest.approx(w.a * math.exp(w.k * x0[0, 1]), rel=2e-3)


@pytest.mark.parametrize("t", [0.05, 4.0, 13.0, 30.0])
def test_velocity_is_time_derivative_of_position(t):
    w = StokesWave(4.0, L=73.5, deep=True)
    wm = WaveMaker(w, dim=2, t_ramp=2 * w.T)
    x0 = labels_2d(np.linspace(0, 73.5, 9), [-6.0625, -3.0])
    e = 1e-5
    Xp, _ = wm.lagrangian(x0, t + e)
    Xm, _ = wm.lagrangian(x0, t - e)
    _, V = wm.lagrangian(x0, t)
    assert np.allclose((Xp - Xm) / (2 * e), V, atol=1e-6)
    assert np.all(V[:, 2] == 0.0) and np.all(wm.lagrangian(x0, t)[0][:, 2] == x0[:, 2])


def test_periodic_wrap_and_checks():
    w = StokesWave(4.0, L=73.5, deep=True)
    wm = WaveMaker(w, dim=2, t_ramp=0.0, periodic=[(0, 0.0, 73.5)])
    x0 = labels_2d(np.linspace(0.01, 73.49, 50), [-6.0625])
    X = np.empty_like(x0)
    V = np.empty_like(x0)
    for t in (0.0, 1.7, 40.0, 400.0):  # 400 s: the floor has drifted ~45 m
        wm.evaluate(t, x0, X, V)
        assert np.all((X[:, 0] >= 0.0) & (X[:, 0] < 73.5))
        Xu, _ = wm.lagrangian(x0, t)
        assert np.allclose(np.mod(Xu[:, 0], 73.5), X[:, 0], atol=1e-9)
    with pytest.raises(StokesError, match="wave lengths"):
        WaveMaker(w, dim=2, periodic=[(0, 0.0, 70.0)])
    with pytest.raises(StokesError, match="vertical"):
        WaveMaker(w, dim=2, periodic=[(1, 0.0, 73.5)])
    with pytest.raises(StokesError, match="heading"):
        WaveMaker(StokesWave(4.0, L=73.5, deep=True, direction=(1, 1)), dim=2)
    fin = StokesWave(0.1, T=1.2, depth=0.4)
    with pytest.raises(StokesError, match="deeper"):
        WaveMaker(fin, dim=2, tank_depth=0.5)
    WaveMaker(fin, dim=2, tank_depth=0.3)


def test_three_d_heading_45_degrees():
    w = StokesWave(2.5, L=147.0, deep=True, direction=(1.0, 1.0))
    Lx = w.periodic_length(0)
    wm = WaveMaker(w, dim=3, t_ramp=0.0, periodic=[(0, 0.0, Lx), (1, 0.0, Lx)])
    x0 = np.array([[10.0, 20.0, -15.0], [100.0, 3.0, -15.0]])
    X = np.empty_like(x0)
    V = np.empty_like(x0)
    wm.evaluate(7.0, x0, X, V)
    # the horizontal displacement is along the heading, and periodic images move alike
    dxy = X[:, :2] - x0[:, :2]
    dxy -= Lx * np.round(dxy / Lx)
    assert np.allclose(dxy[:, 0], dxy[:, 1])
    x1 = x0 + np.array([Lx, 0.0, 0.0])
    X1 = np.empty_like(x1)
    wm.evaluate(7.0, x1, X1, V)
    assert np.allclose(X1, X, atol=1e-9)


def fluid_at(x0):
    """Fluid particles standing at their labels x0."""
    P = Particles(len(x0))
    P.x0[:] = x0
    P.x[:] = x0
    P.kind[:] = Kind.FLUID
    return P


def tait_density(p):
    return eos.density(p, eos.TAIT, 1000.0, 40.0, 7.0, 0.0)


def test_developed_start_state():
    """Positions and velocities from the labels, density from the second-order pressure."""
    w = StokesWave(4.0, L=73.5, deep=True)
    x0 = labels_2d(np.arange(0.25, 73.5, 0.5), np.arange(-5.75, 0.0, 0.5))
    P = fluid_at(x0)
    developed_start(P, w, 2, tait_density, periodic=[(0, 0.0, 73.5)])
    Xu, V = w.lagrangian(x0, 0.0, dim=2)
    assert np.allclose(P.v, V)
    assert np.allclose(P.x[:, 1], Xu[:, 1]) and np.allclose(P.x[:, 0], np.mod(Xu[:, 0], 73.5))
    pr = np.empty(len(x0))
    c = np.empty(len(x0))
    eos.pressure(P.rho, pr, c, len(x0), eos.TAIT, 1000.0, 40.0, 7.0, 0.0, -1e30)
    assert np.allclose(pr, w.pressure(P.x[:, 0], P.x[:, 1], 0.0), rtol=1e-9, atol=1e-6)
    # under the crest (x = 0) the top particle rises above the SWL by about the crest height
    top = np.argmin(np.abs(x0[:, 0] - 0.25) + np.abs(x0[:, 1] + 0.25))
    assert P.x[top, 1] > 1.5


def test_developed_start_keeps_the_eos_column_density():
    """With p_hydro = the EOS column's hydrostatic pressure, a particle starts with the density
    the still-water initialisation gave its label depth (masses set from it), to O(ka)^2:
    the column neither expands nor contracts at t = 0. The incompressible rho g depth of the
    default start is short of that column by about rho0 g d (g d/2 c0^2) at depth d."""
    from cases.scenes.stokes import eos_hydrostatic_pressure
    cfg = FluidConfig(dim=2, dx=0.5, c0=40.0)
    w = StokesWave(4.0, L=73.5, deep=True)
    x0 = labels_2d(np.arange(0.25, 73.5, 0.5), np.arange(-23.75, 0.0, 0.5))
    P = fluid_at(x0)
    rho_still = eos.hydrostatic_density(-x0[:, 1], cfg.g, eos.TAIT, 1000.0, 40.0, 7.0)
    developed_start(P, w, 2, tait_density, periodic=[(0, 0.0, 73.5)],
                    p_hydro=lambda depth: eos_hydrostatic_pressure(depth, cfg))
    ka2 = (w.k * w.a) ** 2
    # along a particle path the pressure is the label's still-water pressure to O((ka)^2 rho g/k)
    assert np.max(np.abs(P.rho / rho_still - 1.0)) < ka2 * 1000.0 * 9.81 / w.k / (1000.0 * 40.0 ** 2)
    d = 23.75
    deep = x0[:, 1] == -d
    P2 = fluid_at(x0)
    developed_start(P2, w, 2, tait_density, periodic=[(0, 0.0, 73.5)])
    short = 1.0 - P2.rho[deep] / rho_still[deep]  # default start: lighter at depth
    expected = 1.0 - tait_density(1000.0 * 9.81 * d) / rho_still[deep][0]
    assert expected > 4e-3 and np.allclose(short, expected, rtol=1e-3)


def test_developed_start_pressure_follows_the_particle_to_first_order():
    """In a barotropic column the linear pressure perturbation is -rho_b phi_t with the
    column's own density rho_b(z): it cancels the hydrostatic change of a lifted particle, so
    a particle's pressure differs from its label's still-water pressure only at O(ka)^2 (a
    first harmonic in k x0 along a label row would be a first-order error; with wave.rho
    instead of rho_b it is (rho_b/rho - 1) rho g zeta, 14 % at 24 m depth with c0 = 40 m/s)."""
    from cases.scenes.stokes import eos_hydrostatic_pressure
    cfg = FluidConfig(dim=2, dx=0.5, c0=40.0)
    w = StokesWave(4.0, L=73.5, deep=True)
    x0 = labels_2d(np.arange(0.25, 73.5, 0.5), np.arange(-23.75, 0.0, 0.5))
    P = fluid_at(x0)
    developed_start(P, w, 2, tait_density, periodic=[(0, 0.0, 73.5)],
                    p_hydro=lambda depth: eos_hydrostatic_pressure(depth, cfg))
    pr = np.empty(len(x0))
    c = np.empty(len(x0))
    eos.pressure(P.rho, pr, c, len(x0), eos.TAIT, 1000.0, 40.0, 7.0, 0.0, -1e30)
    dp = pr - eos_hydrostatic_pressure(-x0[:, 1], cfg)
    for z0 in (-23.75, -12.25, -4.25):
        row = x0[:, 1] == z0
        kx = w.k * x0[row, 0]
        A = np.column_stack([np.ones_like(kx), np.cos(kx), np.sin(kx)])
        coef = np.linalg.lstsq(A, dp[row], rcond=None)[0]
        first = np.hypot(coef[1], coef[2]) / (1000.0 * 9.81 * w.a * np.exp(w.k * z0))
        assert first < 0.005, (z0, first)


def test_floor_follows_its_orbit_in_the_solver():
    """A small periodic tank: after some steps every floor particle sits where the maker says."""
    L, d, dx = 73.5 / 8, 1.5, 0.25  # a short wave so that the tank is small
    w = StokesWave(0.4, L=L, deep=True)
    water = lattice((0.0, -d), (L, 0.0), dx, 2)
    floor = box_walls((0.0, -d), (L, 0.0), dx, 2, 2, sides=[(1, 0)])
    nf, nw = len(water), len(floor)
    P = Particles(nf + nw)
    P.x[:nf], P.x[nf:] = water, floor
    P.x0[:] = P.x[: nf + nw]
    P.kind[:nf], P.kind[nf:] = Kind.FLUID, Kind.BOUNDARY
    P.group[nf:] = 0
    P.gid[:] = np.arange(nf + nw)
    cfg = FluidConfig(dim=2, dx=dx, c0=30.0, alpha=0.02, delta=0.1, cfl=0.4,
                      periodic=[(0, 0.0, L)])
    initialise(P, dx, 1, cfg.g, eos.TAIT, cfg.rho0, cfg.c0, cfg.gamma, 2)
    wm = WaveMaker(w, dim=2, t_ramp=0.5 * w.T, periodic=cfg.periodic, tank_depth=d)
    walls = Walls()
    walls.add(0, wm)
    S = FluidSolver(cfg, P, walls=walls)
    while S.t < 0.8 * w.T:
        S.step()
    n = P.n_local
    order = np.argsort(P.gid[:n])
    rows = order[nf:]
    X, V = wm.lagrangian(P.x0[rows], S.t, wrap=True)
    assert np.allclose(P.x[rows], X, atol=1e-9)
    assert np.allclose(P.v[rows], V, atol=1e-9)
    assert np.max(np.abs(V[:, 1])) > 0.3 * w.a * w.sigma * math.exp(-w.k * d)  # it really moves


def test_quiet_ramp_leaves_no_free_wave_in_the_oscillator_model():
    """q'' + sigma_d^2 q = r(t) cos(sigma t): after a 2-period ramp the free oscillation is
    comparable to the forced one (kd = 0.513, the paper scenes); after quiet_ramp_time it is not."""
    from scipy.integrate import solve_ivp
    from fluid.wavemaker import quiet_ramp_time
    w = StokesWave(4.0, L=73.5, deep=True)
    sd = math.sqrt(w.g * w.k * math.tanh(w.k * 6.0))
    forced = 1.0 / abs(sd ** 2 - w.sigma ** 2)
    res = {}
    for name, Tr in (("two", 2 * w.T), ("quiet", quiet_ramp_time(w, 6.0))):
        f = lambda t, y: [y[1], -sd ** 2 * y[0] + ramp(t, Tr)[0] * math.cos(w.sigma * t)]
        sol = solve_ivp(f, [0, Tr + 8 * w.T], [0.0, 0.0], rtol=1e-10, atol=1e-12, dense_output=True)
        t = np.linspace(Tr + w.T, Tr + 8 * w.T, 2000)
        free = sol.sol(t)[0] - np.cos(w.sigma * t) / (sd ** 2 - w.sigma ** 2)
        res[name] = np.max(np.abs(free)) / forced
    assert quiet_ramp_time(w, 6.0) / w.T == pytest.approx(4.795, abs=1e-3)
    assert res["two"] > 0.5 and res["quiet"] < 0.01, res


def test_twin_ramp_shape_integral_and_no_free_wave():
    """Two half-amplitude ramps pi/(sigma - sigma_d) apart, 2 T in all at k d = 0.513: r, r'
    and int r^2 consistent, and in the oscillator model q'' + sigma_d^2 q = r cos(sigma t)
    the free oscillation left is 0.08 of the forced one (the single 2 T half-cosine leaves
    0.5-0.8): the halves cancel the free wave travelling with the forced one; what is left is the
    counter-rotating part (the free wave travelling against it, (sigma - sigma_d)/(sigma +
    sigma_d) smaller) that a pair delayed by pi/(sigma - sigma_d) does not cancel."""
    from scipy.integrate import solve_ivp
    w = StokesWave(4.0, L=73.5, deep=True)
    Tr, tau = twin_ramp_times(w, 6.0)
    assert Tr / w.T == pytest.approx(2.0) and tau / w.T == pytest.approx(1.598, abs=1e-3)
    for t in (0.0, 0.5, 2.0, 5.0, 11.0, 12.5, Tr, 20.0):
        r, rd, R2 = ramp(t, Tr, tau)
        e = 1e-6
        assert rd == pytest.approx((ramp(t + e, Tr, tau)[0] - ramp(t - e, Tr, tau)[0]) / (2 * e), abs=1e-6)
        pts = [Tr - tau, tau, Tr]
        ref = quad(lambda s: ramp(s, Tr, tau)[0] ** 2, 0.0, t, limit=200, points=pts)[0] if t > 0 else 0.0
        assert R2 == pytest.approx(ref, rel=1e-9, abs=1e-12)
    assert ramp(0.5 * (tau + Tr - tau), Tr, tau)[0] == pytest.approx(0.5)  # the plateau
    assert ramp(Tr, Tr, tau)[:2] == (1.0, 0.0)
    sd = math.sqrt(w.g * w.k * math.tanh(w.k * 6.0))
    forced = 1.0 / abs(sd ** 2 - w.sigma ** 2)
    f = lambda t, y: [y[1], -sd ** 2 * y[0] + ramp(t, Tr, tau)[0] * math.cos(w.sigma * t)]
    sol = solve_ivp(f, [0, Tr + 8 * w.T], [0.0, 0.0], rtol=1e-10, atol=1e-12, dense_output=True,
                    max_step=w.T / 50)
    t = np.linspace(Tr + w.T, Tr + 8 * w.T, 2000)
    free = sol.sol(t)[0] - np.cos(w.sigma * t) / (sd ** 2 - w.sigma ** 2)
    assert np.max(np.abs(free)) / forced < 0.1
    with pytest.raises(ValueError, match="ramp_delay"):
        WaveMaker(w, t_ramp=2 * w.T, ramp_delay=0.2 * w.T)


def test_lagrangian_into_given_arrays():
    """lagrangian(..., out=(X, V)) writes the same motion as the new-array form into X, V."""
    w = StokesWave(4.0, L=73.5, deep=True)
    maker = WaveMaker(w, dim=2, t_ramp=2 * w.T, periodic=[(0, 0.0, 73.5)])
    x0 = np.column_stack([np.linspace(-73.5, 147.0, 50), np.full(50, -6.0), np.zeros(50)])
    X, V = maker.lagrangian(x0, 1.3 * w.T)
    out = (np.empty_like(x0), np.empty_like(x0))
    got = maker.lagrangian(x0, 1.3 * w.T, out=out)
    assert got[0] is out[0] and got[1] is out[1]
    assert np.array_equal(out[0], X) and np.array_equal(out[1], V)
    assert X[:, 0].min() < 0.0  # unwrapped: the labels left of the box stay there


def test_twin_ramp_floor_moves_on_the_twin_ramp():
    """The floor (WaveMaker.evaluate, what the solver moves the walls with) must move on the
    twin ramp it was given, r = [R_w(t) + R_w(t - tau)]/2: evaluating the single half-cosine
    over t_ramp instead (the delay dropped) left lagrangian() and every ramp test right while
    the scene's floor ran another ramp. Reference: r, r' and int r^2 written out here (the
    half-cosine halves, int r^2 by quadrature) into the wave's own full-amplitude motion."""
    w = StokesWave(4.0, L=73.5, deep=True)
    Tr, tau = twin_ramp_times(w, 6.0)
    wm = WaveMaker(w, dim=2, t_ramp=Tr, tank_depth=6.0, ramp_delay=tau)
    hw = Tr - tau  # each half's duration
    half = lambda t: 0.0 if t <= 0 else 1.0 if t >= hw else 0.5 * (1.0 - math.cos(math.pi * t / hw))
    half_dot = lambda t: 0.5 * math.pi / hw * math.sin(math.pi * t / hw) if 0 < t < hw else 0.0
    r_ref = lambda t: 0.5 * (half(t) + half(t - tau))
    x0 = labels_2d(np.linspace(0, 73.5, 7), [-6.0, -5.75])
    X = np.empty_like(x0)
    V = np.empty_like(x0)
    for t in (0.3 * w.T, 0.9 * w.T, 1.7 * w.T, 1.9 * w.T, 2.5 * w.T):
        r = r_ref(t)
        rd = 0.5 * (half_dot(t) + half_dot(t - tau))
        R2 = quad(lambda s: r_ref(s) ** 2, 0.0, t, limit=200, points=[hw, tau, Tr])[0]
        Xw, Vw = w.lagrangian(x0, t, ramp=r, ramp_rate=rd, ramp_sq_integral=R2, dim=2)
        wm.evaluate(t, x0, X, V)
        assert np.allclose(X, Xw, atol=1e-9, rtol=0) and np.allclose(V, Vw, atol=1e-9, rtol=0), t
        assert np.max(np.abs(X - x0)) > 0.1 * w.a * math.exp(-w.k * 6.0)  # it really moves
