"""Second-order Stokes theory (fluid/stokes.py) against validation.md section 1.

Residual orders: a second-order solution leaves O(a^3) residuals in the free-surface conditions,
i.e. (ka)^2 relative to the first-order terms; the fitted log-log slope against a is asserted
>= 2.8 (the first-order field alone gives 2, checked as a control).
"""
import math

import numpy as np
import pytest

from fluid.stokes import MICHE, StokesError, StokesWave, solve_dispersion

# amplitudes for the order fits: ka from 0.01 to 0.04 (well inside the asymptotic range)
KA = np.array([0.01, 0.02, 0.04])
CASES = [dict(depth=0.4, T=1.2), dict(depth=1.0, L=6.0), dict(deep=True, L=10.0)]


def slope(a, r):
    return np.polyfit(np.log(a), np.log(r), 1)[0]


def assert_second_order(ka, rel, const):
    """Relative residual ~ (ka)^2: fitted slope in [1.8, 2.4] and rel < const (ka)^2,
    or exact to round-off (all < 1e-12)."""
    rel = np.asarray(rel)
    if np.all(rel < 1e-12):
        return
    assert 1.8 < slope(ka, rel) < 2.4, (slope(ka, rel), rel)
    assert np.all(rel < const * ka ** 2), rel / ka ** 2


def wave_at(ka, depth=None, L=None, T=None, deep=False):
    ref = StokesWave(1e-3, L=L, T=T, depth=depth, deep=deep)
    return StokesWave(2.0 * ka / ref.k, L=ref.L, depth=depth, deep=deep)


def test_worked_numbers():
    """validation.md 1: h = 0.4 m, H = 0.1 m, T = 1.2 s."""
    w = StokesWave(0.1, T=1.2, depth=0.4)
    assert w.L == pytest.approx(1.9362, abs=1e-4)
    assert w.kh == pytest.approx(1.2980, abs=1e-4)
    assert w.crest == pytest.approx(0.05717, abs=1e-5)
    assert w.trough == pytest.approx(-0.04283, abs=1e-5)
    assert w.u(0.0, 0.0, 0.0) == pytest.approx(0.33005, abs=1e-5)
    assert w.u(w.L / 2, 0.0, 0.0) == pytest.approx(-0.27793, abs=1e-5)
    assert w.stokes_drift(0.0) == pytest.approx(0.04987, abs=1e-5)
    assert w.stokes_drift(-0.4) == pytest.approx(0.00740, abs=1e-5)
    assert float(w.eta(0.0, 0.0)) == pytest.approx(w.crest, rel=1e-14)


@pytest.mark.parametrize("kh", [0.1, 0.5, 1.3, 3.0, 30.0])
def test_dispersion(kh):
    k = kh / 2.0
    sigma = math.sqrt(9.81 * k * math.tanh(kh))
    assert solve_dispersion(sigma, 2.0) == pytest.approx(k, rel=1e-12)


def _kinematic(w):
    s = np.linspace(0.0, w.L, 721)
    t = 0.3 * w.T
    eta = w.eta(s, t)
    u, ww = w.velocity(s, eta, t)
    r = w.eta_t(s, t) + u * w.eta_s(s, t) - ww
    return np.max(np.abs(r)) / (w.a * w.sigma)


def _kinematic_linear(w):
    s = np.linspace(0.0, w.L, 721)
    th = w.theta(s, 0.3 * w.T)
    eta = w.a * np.cos(th)
    u = w.a * w.sigma * w._ch(eta) * np.cos(th)
    ww = w.a * w.sigma * w._sh(eta) * np.sin(th)
    r = w.a * w.sigma * np.sin(th) - u * w.a * w.k * np.sin(th) - ww
    return np.max(np.abs(r)) / (w.a * w.sigma)


@pytest.mark.parametrize("case", CASES)
def test_kinematic_free_surface_order(case):
    """d eta/dt + u d eta/dx - w = 0 on z = eta: residual/(a sigma) ~ (ka)^2."""
    waves = [wave_at(ka, **case) for ka in KA]
    r2 = np.array([_kinematic(w) for w in waves])
    r1 = np.array([_kinematic_linear(w) for w in waves])
    assert_second_order(KA, r2, 8.0)  # measured 1.5-5.9 (ka)^2
    assert 0.8 < slope(KA, r1) < 1.2  # control: first order alone leaves (ka)^1 relative
    assert np.all(r2 < r1)


@pytest.mark.parametrize("case", CASES)
def test_dynamic_free_surface_order(case):
    """p(eta) = p_atm: |p - p_atm| on z = eta over rho g a ~ (ka)^2."""
    out = []
    for ka in KA:
        w = wave_at(ka, **case)
        s = np.linspace(0.0, w.L, 721)
        eta = w.eta(s, 0.1 * w.T)
        out.append(np.max(np.abs(w.pressure(s, eta, 0.1 * w.T) - w.p_atm)) / (w.rho * w.g * w.a))
    assert_second_order(KA, out, 4.0)  # measured 0.58-2.5 (ka)^2


@pytest.mark.parametrize("case", CASES)
def test_pressure_is_bernoulli(case):
    """Inside: p = C - rho (phi_t + |u|^2/2 + g z), C = rho sigma^2 a^2/(4 sinh^2 kh), to O(a^3)."""
    out = []
    for ka in KA:
        w = wave_at(ka, **case)
        S, Z = np.meshgrid(np.linspace(0.0, w.L, 61), np.linspace(-min(w.depth, w.L), 0.0, 41))
        u, ww = w.velocity(S, Z, 0.0)
        C = w.rho * w.sigma ** 2 * w.a ** 2 * w._inv_sh2() / 4.0
        pb = C - w.rho * (w.potential_t(S, Z, 0.0) + 0.5 * (u * u + ww * ww) + w.g * Z)
        out.append(np.max(np.abs(w.pressure(S, Z, 0.0) - pb)) / (w.rho * w.g * w.a))
    assert_second_order(KA, out, 4.0)


def test_velocity_is_potential_flow():
    """Finite differences: u = d phi/ds, w = d phi/dz, div u = 0 (to FD accuracy)."""
    w = StokesWave(0.1, T=1.2, depth=0.4)
    S, Z = np.meshgrid(np.linspace(0.0, w.L, 13), np.linspace(-0.4, 0.0, 9))
    e = 1e-5
    u, ww = w.velocity(S, Z, 0.2)
    assert np.allclose((w.potential(S + e, Z, 0.2) - w.potential(S - e, Z, 0.2)) / (2 * e), u, atol=1e-8)
    assert np.allclose((w.potential(S, Z + e, 0.2) - w.potential(S, Z - e, 0.2)) / (2 * e), ww, atol=1e-8)
    div = (w.u(S + e, Z, 0.2) - w.u(S - e, Z, 0.2) + w.w(S, Z + e, 0.2) - w.w(S, Z - e, 0.2)) / (2 * e)
    assert np.max(np.abs(div)) < 1e-7
    # the floor is a streamline: w(-h) = 0
    assert np.max(np.abs(w.w(S[0], -0.4, 0.3))) < 1e-14


@pytest.mark.parametrize("case", CASES)
def test_lagrangian_velocity_matches_eulerian_over_20_periods(case):
    """V_L(label, t) = u_E(X(label, t), t) to O(a^3), also after 20 periods (Doppler phase)."""
    out = []
    for ka in KA[1:]:
        w = wave_at(ka, **case)
        h = min(w.depth, w.L)
        x0, z0 = np.meshgrid(np.linspace(0.0, w.L, 9), np.linspace(-h, 0.0, 7))
        lab = np.column_stack([x0.ravel(), z0.ravel()])
        worst = 0.0
        for t in np.linspace(0.0, 20 * w.T, 41):
            X, V = w.lagrangian(lab, t)
            u, ww = w.velocity(X[:, 0], X[:, 1], t)
            worst = max(worst, np.max(np.hypot(V[:, 0] - u, V[:, 1] - ww)) / (w.a * w.sigma))
        out.append(worst)
    # (ka)^2 relative with a modest constant even at 20 periods (measured 2.0-6.4); without the
    # Doppler-shifted orbit phase the slip k U_s t gives 127-215 (ka)^2 here.
    assert_second_order(KA[1:], out, 10.0)


@pytest.mark.parametrize("case", CASES)
def test_surface_particle_stays_on_surface(case):
    """The particle labelled z0 = 0 rides on eta (to O(a^3)) and has the mean level
    (k a^2/2) coth kh; over one orbit its displacement is the drift."""
    out = []
    for ka in KA:
        w = wave_at(ka, **case)
        t = np.linspace(0.0, 10 * w.T, 401)
        X = np.array([w.lagrangian(np.array([[0.3 * w.L, 0.0]]), ti)[0][0] for ti in t])
        out.append(np.max(np.abs(X[:, 1] - w.eta(X[:, 0], t))) / w.a)
        assert w.mean_level_rise(0.0) == pytest.approx(0.5 * w.k * w.a ** 2 / w.tanh_kh, rel=1e-12)
    assert_second_order(KA, out, 4.0)  # measured 0.58-2.6 (ka)^2


def test_deep_water_surface_orbit_is_a_circle_plus_drift():
    w = StokesWave(2.0, L=73.5, deep=True)
    TL = 2 * math.pi / (w.sigma - w.k * w.stokes_drift(0.0))  # Lagrangian period
    t = np.linspace(0.0, TL, 801)
    X = np.array([w.lagrangian(np.array([[0.0, 0.0]]), ti)[0][0] for ti in t])
    drift = w.stokes_drift(0.0) * t
    cx, cz = X[:, 0] - drift, X[:, 1] - w.mean_level_rise(0.0)
    assert np.allclose(np.hypot(cx, cz), w.a, rtol=1e-12)
    assert X[-1, 0] - X[0, 0] == pytest.approx(w.stokes_drift(0.0) * TL, rel=1e-9)
    assert X[-1, 1] == pytest.approx(X[0, 1], abs=1e-9)
    # crest of the orbit at the top: particle under the crest (t = 0) is highest, moves forward
    _, V = w.lagrangian(np.array([[0.0, 0.0]]), 0.0)
    assert V[0, 0] > 0 and abs(V[0, 1]) < 1e-12


@pytest.mark.parametrize("case", CASES)
def test_label_map_preserves_area(case):
    """det d(x, z)/d(x0, z0) - 1 = O(a^3): equal-mass particles keep the density (needs zbar)."""
    out = []
    for ka in KA:
        w = wave_at(ka, **case)
        h = min(w.depth, w.L)
        x0, z0 = np.meshgrid(np.linspace(0.0, w.L, 17), np.linspace(-h, 0.0, 9))
        lab = np.column_stack([x0.ravel(), z0.ravel()])
        e = 1e-4 * w.L
        t = 0.37 * w.T
        J = np.empty((lab.shape[0], 2, 2))
        for j in range(2):
            d = np.zeros(2)
            d[j] = e
            Xp, _ = w.lagrangian(lab + d, t)
            Xm, _ = w.lagrangian(lab - d, t)
            J[:, :, j] = (Xp - Xm) / (2 * e)
        out.append(np.max(np.abs(np.linalg.det(J) - 1.0)))
    assert slope(KA, np.array(out)) > 2.7
    assert out[-1] < KA[-1] ** 2


def test_deep_water_limit():
    """Finite-depth formulas at kh = 14 equal the deep-water ones (differences ~ e^{-2kh})."""
    L = 10.0
    fin = StokesWave(0.5, L=L, depth=14 * L / (2 * math.pi))
    deep = StokesWave(0.5, L=L, deep=True)
    assert fin.sigma == pytest.approx(deep.sigma, rel=1e-12)
    assert deep.T == pytest.approx(math.sqrt(2 * math.pi * L / 9.81), rel=1e-14)
    assert fin.crest == pytest.approx(deep.crest, rel=1e-10)
    assert deep.eta2_coef == pytest.approx(0.5 * deep.k * deep.a ** 2, rel=1e-14)
    S, Z = np.meshgrid(np.linspace(0.0, L, 11), np.linspace(-L, 0.3, 11))
    for f in ("eta",):
        assert np.allclose(getattr(fin, f)(S[0], 0.4), getattr(deep, f)(S[0], 0.4), atol=1e-10)
    for f in ("u", "w", "pressure", "potential"):
        a, b = getattr(fin, f)(S, Z, 0.4), getattr(deep, f)(S, Z, 0.4)
        assert np.allclose(a, b, rtol=1e-9, atol=1e-9 * np.max(np.abs(b))), f
    assert np.allclose(fin.stokes_drift(Z), deep.a ** 2 * deep.sigma * deep.k * np.exp(2 * deep.k * Z), rtol=1e-9)
    lab = np.column_stack([S.ravel(), Z.ravel()])
    Xf, Vf = fin.lagrangian(lab, 3.3)
    Xd, Vd = deep.lagrangian(lab, 3.3)
    assert np.allclose(Xf, Xd, atol=1e-10) and np.allclose(Vf, Vd, atol=1e-10)
    # deep-water Eulerian closed forms (validation.md table)
    th = deep.theta(S, 0.4)
    assert np.allclose(deep.u(S, Z, 0.4), deep.a * deep.sigma * np.exp(deep.k * Z) * np.cos(th), atol=1e-14)
    p = -deep.rho * 9.81 * Z + deep.rho * 9.81 * deep.a * np.exp(deep.k * Z) * np.cos(th) \
        - 0.5 * deep.rho * deep.sigma ** 2 * deep.a ** 2 * np.exp(2 * deep.k * Z)
    assert np.allclose(deep.pressure(S, Z, 0.4), p, rtol=1e-12, atol=1e-9)


def test_large_kh_is_stable():
    w = StokesWave(0.1, L=1.0, depth=500.0)  # kh = 3142: cosh would overflow
    v = w.velocity(np.array([0.0]), np.array([-1.0]), 0.0)
    assert np.all(np.isfinite(v)) and np.isfinite(w.crest) and np.isfinite(w.stokes_drift(-500.0))


def test_three_d_heading():
    """A 45-degree heading: phase along the heading, horizontal velocity along it, labels in 3D."""
    w2 = StokesWave(2.5, L=147.0, deep=True)
    w3 = StokesWave(2.5, L=147.0, deep=True, direction=(1.0, 1.0))
    x, y, z = np.array([10.0, 40.0]), np.array([5.0, -7.0]), np.array([-3.0, -10.0])
    s = (x + y) / math.sqrt(2.0)
    ux, uy, ww = w3.velocity_xyz(x, y, z, 2.0)
    u2, w2v = w2.velocity(s, z, 2.0)
    assert np.allclose(ux, u2 / math.sqrt(2)) and np.allclose(uy, u2 / math.sqrt(2)) and np.allclose(ww, w2v)
    X3, V3 = w3.lagrangian(np.column_stack([x, y, z]), 5.0)
    X2, V2 = w2.lagrangian(np.column_stack([s, z]), 5.0)
    xi = X2[:, 0] - s
    assert np.allclose(X3[:, 0], x + xi / math.sqrt(2)) and np.allclose(X3[:, 1], y + xi / math.sqrt(2))
    assert np.allclose(X3[:, 2], X2[:, 1]) and np.allclose(V3[:, 2], V2[:, 1])
    assert w3.periodic_length(0) == pytest.approx(147.0 * math.sqrt(2))


def test_reverse_heading_2d():
    w = StokesWave(0.1, T=1.2, depth=0.4, direction=(-1.0, 0.0))
    _, V = w.lagrangian(np.array([[0.0, 0.0]]), 0.0)
    assert V[0, 0] < 0  # under the crest the surface particle moves with the wave, towards -x


@pytest.mark.parametrize("kwargs, words", [
    (dict(H=0.3, L=1.9362, depth=0.4), ["H/L", "Miche", "allowed"]),
    (dict(H=16.0, L=100.0, deep=True), ["H/L", "0.142"]),
    (dict(H=0.1, T=1.2, depth=0.0), ["depth", "allowed"]),
    (dict(H=0.1, T=1.2, depth=-1.0), ["depth", "-1.0"]),
    (dict(H=-0.1, T=1.2, depth=0.4), ["H", "allowed"]),
    (dict(H=float("nan"), T=1.2, depth=0.4), ["H", "nan"]),
    (dict(H=0.1, T=0.0, depth=0.4), ["T (period)"]),
    (dict(H=0.1, L=2.0, T=1.2, depth=0.4), ["exactly one"]),
    (dict(H=0.1, depth=0.4), ["exactly one"]),
    (dict(H=0.1, T=1.2), ["depth", "deep"]),
    (dict(H=16.0, L=294.0, depth=24.0), ["secondary-crest", "deep = True"]),
    (dict(H=0.1, T=1.2, depth=0.4, direction=(0.0, 0.0)), ["direction"]),
])
def test_bad_parameters_refused(kwargs, words):
    with pytest.raises(StokesError) as e:
        StokesWave(**kwargs)
    for word in words:
        assert word in str(e.value)


def test_tank_deeper_than_the_wave_depth_refused():
    w = StokesWave(0.1, T=1.2, depth=0.4)
    w.check_tank(0.4)
    w.check_tank(0.3)
    with pytest.raises(StokesError, match=r"tank depth = 0.5 m is deeper.*h = 0.4 m"):
        w.check_tank(0.5)
    StokesWave(16.0, L=294.0, deep=True).check_tank(24.0)


def test_miche_limit_edge():
    w = StokesWave(1.0, L=1.0 / 0.139, deep=True)  # just under 0.142
    assert w.H / w.L < MICHE


def test_amplitude_dispersion_third_order_frequency():
    """Deep water, amplitude_dispersion: sigma = sqrt(g k)(1 + (ka)^2/2) (Stokes' third-order
    frequency); from L or from T the same wave; fields otherwise unchanged; finite depth refused."""
    lin = StokesWave(4.0, L=73.5, deep=True)
    w = StokesWave(4.0, L=73.5, deep=True, amplitude_dispersion=True)
    ka = w.k * w.a
    assert w.sigma == pytest.approx(math.sqrt(9.81 * w.k) * (1 + 0.5 * ka ** 2), rel=1e-14)
    assert w.T / lin.T == pytest.approx(1.0 / (1 + 0.5 * ka ** 2), rel=1e-14)  # 1.5 % shorter
    assert w.eta(3.0, 0.0) == lin.eta(3.0, 0.0) and w.crest == lin.crest
    back = StokesWave(4.0, T=w.T, deep=True, amplitude_dispersion=True)
    assert back.L == pytest.approx(73.5, rel=1e-12)
    assert w.describe()["amplitude_dispersion"] is True
    with pytest.raises(StokesError, match="deep = True only"):
        StokesWave(0.5, L=73.5, depth=30.0, amplitude_dispersion=True)


def test_a_period_beyond_reach_nan_phase_and_a_foreign_periodic_axis_are_refused():
    """T = 1e300 s divided by zero in the dispersion solve; phase and p_atm NaN gave NaN fields;
    a periodic axis 5 raised IndexError."""
    from fluid.stokes import StokesError, StokesWave
    from fluid.wavemaker import WaveMaker
    with pytest.raises(StokesError, match=r"T \(period\) = 1e\+300 s; allowed: 0 < T < 1e6 s"):
        StokesWave(0.1, T=1e300, depth=1.0)
    for name in ("phase", "p_atm"):
        with pytest.raises(StokesError, match=f"{name} = nan"):
            StokesWave(0.1, L=10.0, depth=1.0, **{name: float("nan")})
    w = StokesWave(0.1, L=10.0, depth=1.0)
    with pytest.raises(StokesError, match="periodic axis 5 is not an axis of a 2D scene"):
        WaveMaker(w, periodic=[(5, 0.0, 10.0)])


def test_orbit_of_a_label_deeper_than_exp_underflow():
    """A label 130 wave lengths down (e^{k z0} underflows to 0): the orbit is still, not a
    ZeroDivisionError (review helper; the Eulerian velocity there was already 0)."""
    for w, z0 in ((StokesWave(0.01, L=1.0, deep=True), -130.0), (StokesWave(0.01, L=1.0, depth=130.0), -129.0)):
        c = w.orbit_coefficients(z0)
        assert np.all(np.isfinite(c)) and np.all(np.abs(c[:4]) < 1e-300)
