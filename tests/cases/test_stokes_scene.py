"""Scenes stokes-294 and stokes-73.5 (cases/scenes/stokes.py): numbers, refusals, metric
helpers on analytic signals, short coarse wave runs, and a steep breaking wave that must stay
bounded."""
import math

import numpy as np
import pytest

from cases.runner import run
from cases.scene import ConfigError
from cases.scenes import get
from cases.scenes.stokes import free_waves, mean_drift_speed, unwrap_periodic, zero_upcrossing_waves
from fluid.particles import Kind
from fluid.stokes import StokesWave


def test_scene_numbers_from_cases_md():
    a = get("stokes-294").resolve()
    assert (a["H"], a["L"], a["depth"], a["dx"], a["deep"]) == (16.0, 294.0, 24.0, 0.5, True)
    b = get("stokes-73.5").resolve()
    assert (b["H"], b["L"], b["depth"], b["dx"]) == (4.0, 73.5, 6.0, 0.125)
    assert b["t_end"] == pytest.approx(10 * math.sqrt(2 * math.pi * 73.5 / 9.81), rel=1e-6)
    sc = get("stokes-73.5")
    assert sc.report_param == "dx"
    assert [b["H"] / v for v in sc.report_values] == [8.0, 16.0, 32.0]
    assert get("stokes-73.5-developed").resolve()["developed"] is True


@pytest.mark.parametrize("values, words", [
    ({"H": 12.0}, ["H/L", "Miche", "allowed"]),
    ({"dx": 0.35}, ["dx", "depth", "whole"]),
    ({"dx": 2.5}, ["dx", "coarse"]),
    ({"deep": False}, ["secondary-crest"]),
    ({"deep": False, "H": 0.5, "water_depth": 5.0}, ["tank depth = 6 m is deeper", "h = 5 m"]),
    ({"ramp_periods": 0.0}, ["'ramp_periods'", "value 0.0", "full orbit speed", "developed = true"]),
    ({"ramp_periods": 0.5}, ["'ramp_periods'", "value 0.5", "1.549 T apart",
                             "1.799 <= ramp_periods <= 3.099", "twin_ramp = false"]),
    ({"ramp_periods": 3.2}, ["'ramp_periods'", "1.799 <= ramp_periods <= 3.099"]),
    ({"depth": 24.0}, ["'twin_ramp'", "k d = 2.05", "shortest twin ramp is 16.62 periods", "quiet_ramp = true"]),
    ({"c0": 10.0}, ["'c0'", "value 10.0", "a sigma + U_s = 2.18 m/s", "c0 >= 10.9"]),
    # one cell of water (the tracers at d/4 and d/2 fell on one row)
    ({"dx": 0.75, "depth": 0.75, "twin_ramp": False}, ["too coarse for depth", "dx <= depth/3"]),
    # a floor on the finite-depth theory's sea bed only slides (height error 0.80)
    ({"deep": False, "H": 0.75, "dx": 0.375}, ["'water_depth'", "almost no wave", "water_depth > depth"]),
    # (review helper) a water depth the deep-water theory would ignore; a tank where no twin
    # ramp fits ramp_periods' range (the message offered 33.91 <= ramp_periods <= 67.32)
    ({"water_depth": 30.0}, ["'water_depth'", "value 30.0", "deep = true", "deep = false"]),
    ({"depth": 45.0, "dx": 0.75}, ["'twin_ramp'", "shortest twin ramp is 33.91 periods", "twin_ramp = false"]),
])
def test_bad_parameters_refused(values, words):
    with pytest.raises(ConfigError) as e:
        get("stokes-73.5").resolve(values)
    for w in words:
        assert w in str(e.value)
    assert "check_crest" not in str(e.value)  # the theory's API switch is not a scene parameter


def test_finite_depth_records_the_linear_frequency_it_runs():
    """deep = false runs the finite-depth theory at its linear frequency: the resolved
    parameters say amplitude_dispersion = false (they said true, the default, before)."""
    cfg = get("stokes-73.5").resolve({"deep": False, "water_depth": 60.0, "dx": 0.75})
    assert cfg["amplitude_dispersion"] is False
    assert get("stokes-73.5").wave(cfg).amplitude_dispersion is False


def test_the_developed_scenes_report_runs_the_developed_start_only():
    from cases.report import _variants
    sc = get("stokes-73.5-developed")
    assert [name for name, _ in _variants(sc, {})] == ["developed"]
    assert [name for name, _ in _variants(get("stokes-73.5"), {})] == ["ramp", "developed"]


def test_the_ramp_asked_for_is_the_ramp_that_runs():
    """A twin ramp runs the total it is given anywhere in fluid.wavemaker.twin_ramp_range, tau
    + T/4 to 2 tau (outside, the scene refuses it: above); settings that do not use
    ramp_periods do not check it."""
    from fluid.wavemaker import twin_ramp_range, twin_ramp_times
    sc = get("stokes-73.5")
    w = sc.wave(sc.resolve())
    lo, hi = twin_ramp_range(w, 6.0)
    tau = twin_ramp_times(w, 6.0)[1]
    assert (lo, hi) == (pytest.approx(tau + 0.25 * w.T, rel=1e-12), pytest.approx(2 * tau, rel=1e-12))
    for rp in (lo / w.T, 2.0, 2.5, hi / w.T):
        cfg = sc.resolve({"ramp_periods": rp})
        assert sc.ramp_times(cfg, w) == (pytest.approx(rp * w.T, rel=1e-12), pytest.approx(tau, rel=1e-12))
    assert sc.ramp_times(sc.resolve({"ramp_periods": 0.5, "twin_ramp": False}), w) == (
        pytest.approx(0.5 * w.T, rel=1e-12), 0.0)
    sc.resolve({"ramp_periods": 0.0, "developed": True})
    sc.resolve({"ramp_periods": 0.0, "quiet_ramp": True})
    sc.resolve({"depth": 24.0, "developed": True})
    assert twin_ramp_range(StokesWave(0.5, L=73.5, depth=6.0), 6.0) is None  # the theory's own depth


def test_wave_analysis_on_the_analytic_signal():
    w = StokesWave(4.0, L=73.5, deep=True)
    t = np.arange(0.0, 8 * w.T, w.T / 50)
    waves = zero_upcrossing_waves(t, w.eta(10.0, t))
    assert len(waves["H"]) == 7
    assert np.allclose(waves["H"], w.H, rtol=2e-3)
    assert np.allclose(waves["crest"], w.crest, rtol=2e-3)
    assert np.allclose(waves["trough"], w.trough, rtol=2e-3)
    assert np.allclose(waves["T"], w.T, rtol=1e-3)


def test_free_waves_found_in_a_synthetic_signal():
    """Forced wave, free waves travelling each way and the bound harmonic at three gauges L/3
    apart: free_waves returns their amplitudes and frequencies; a short window gives NaN."""
    w = StokesWave(4.0, L=73.5, deep=True)
    d = 6.0
    s, k, a = w.sigma, w.k, w.a
    r_d = math.sqrt(w.g * k * math.tanh(k * d)) / s
    t = np.arange(0.0, 7 * w.T, w.T / 50)
    x = np.arange(3)[:, None] * w.L / 3
    eta = (a * np.cos(k * x - s * t) + 0.05 * a * np.cos(k * x - (r_d + 0.04) * s * t + 1.0)
           + 0.01 * a * np.cos(-k * x - (r_d - 0.05) * s * t + 0.3)
           + 0.5 * k * a * a * np.cos(2 * (k * x - s * t)))
    f = free_waves(t, eta, w, d)
    assert f["forced"] == pytest.approx(1.0, abs=2e-3)
    assert f["same"] == pytest.approx(0.05, abs=2e-3)
    assert f["other"] == pytest.approx(0.01, abs=2e-3)
    assert f["sigma_f"] == pytest.approx(r_d + 0.04, abs=0.006)
    assert f["sigma_b"] == pytest.approx(r_d - 0.05, abs=0.006)
    assert f["residual"] < 0.01
    clean = free_waves(t, a * np.cos(k * x - s * t), w, d)
    assert clean["same"] < 1e-3 and clean["other"] < 1e-3
    short = free_waves(t[t < 2 * w.T], eta[:, t < 2 * w.T], w, d)
    assert math.isnan(short["same"]) and math.isnan(short["other"])


def test_drift_and_unwrap_on_the_analytic_orbit():
    w = StokesWave(4.0, L=73.5, deep=True)
    t = np.arange(0.0, 8 * w.T, w.T / 50)
    z0 = -0.0625
    X = np.array([w.lagrangian(np.array([[30.0, z0]]), ti)[0][0] for ti in t])
    xw = np.mod(X[:, 0], 73.5)
    assert np.allclose(unwrap_periodic(xw, 73.5), X[:, 0])
    Us = float(w.stokes_drift(z0))
    TL = 2 * math.pi / (w.sigma - w.k * Us)
    assert mean_drift_speed(t, X[:, 0], TL) == pytest.approx(Us, rel=5e-3)


def test_short_coarse_wave_keeps_its_height(tmp_path):
    """stokes-73.5 at H/dx = 5.3 (dx = 0.75 m, 1078 particles) from the developed start, two
    periods. Measured (this code): height 1.6 %, period 0.6 %, crest 2.5 %, trough 1.1 %,
    w against the second-order Lagrangian w 2.8 % and against the Eulerian w at the tracer
    3.1 %, deep pressure 9.6 %, mean level change 0.4 % of the depth, volume change 0.08 %
    (sum of m / rho: the gauges' level rises more than the water does); the bounds are about
    three times these. Two periods are too short for the drift (NaN: no two full Lagrangian
    periods in the window) and for the decay (a slope through 6 noisy heights). Longer runs at
    finer spacing belong to `python -m cases report stokes-73.5`."""
    T = math.sqrt(2 * math.pi * 73.5 / 9.81)
    s = run(get("stokes-73.5-developed"),
            {"dx": 0.75, "t_end": 2.0 * T, "output_dt": 0.0, "progress_s": 0.0}, tmp_path, quiet=True)
    m = s["metrics"]
    assert s["status"] == "completed"
    bounds = {"height_error_rel": 0.05, "period_error_rel": 0.02, "crest_error_rel": 0.075,
              "trough_error_rel": 0.04, "w_tracer_rms_rel": 0.09, "w_tracer_rms_euler_rel": 0.1,
              "p_deep_error_rel": 0.3, "mass_error_rel": 0.0125, "volume_error_rel": 0.0025}
    for name, bound in bounds.items():
        assert m[name] < bound, (name, m[name])
    for name in ("height_decay_rel", "drift_error_rel"):
        assert name in m
    vol = np.genfromtxt(tmp_path / "gauges.csv", delimiter=",", names=True)["volume"]
    assert m["volume_error_rel"] == abs(vol[-1] / vol[0] - 1.0) > 0.0
    assert m["level_lost_fraction"] == 0.0  # every gauge saw the surface all the time
    assert np.isnan(m["height_decay_rel"])  # two periods: a slope through the beat, not a decay
    assert (tmp_path / "tracers.csv").exists() and (tmp_path / "gauges.csv").exists()


def test_ramp_start_runs_a_few_steps(tmp_path):
    s = run(get("stokes-294"), {"dx": 2.0, "max_steps": 5, "output_dt": 0.0, "progress_s": 0.0},
            tmp_path, quiet=True)
    assert s["status"] == "completed" and s["steps"] == 5
    assert s["particles"] == (294 // 2) * (24 // 2) + 3 * (294 // 2)


def test_default_start_twin_ramp_and_third_order_frequency():
    """Defaults: the twin ramp within 2 periods (1.55 T + 0.45 T at k d = 0.513) and the wave at
    Stokes' third-order frequency (1.5 % shorter period than the linear one)."""
    from fluid.wavemaker import twin_ramp_times
    sc = get("stokes-73.5")
    cfg = sc.resolve()
    assert cfg["twin_ramp"] is True and cfg["amplitude_dispersion"] is True
    w = sc.wave(cfg)
    T_lin = math.sqrt(2 * math.pi * 73.5 / 9.81)
    assert w.T / T_lin == pytest.approx(1.0 / (1.0 + 0.5 * (w.k * w.a) ** 2), rel=1e-12)
    t_ramp, delay = sc.ramp_times(cfg, w)
    assert (t_ramp, delay) == twin_ramp_times(w, 6.0) and t_ramp == pytest.approx(2 * w.T)
    sd = math.sqrt(9.81 * w.k * math.tanh(w.k * 6.0))
    assert delay == pytest.approx(math.pi / (w.sigma - sd), rel=1e-12)
    assert delay / w.T == pytest.approx(1.549, abs=2e-3)  # 1.598 at the linear frequency
    old = sc.resolve({"twin_ramp": False, "amplitude_dispersion": False})
    assert sc.ramp_times(old, sc.wave(old)) == (pytest.approx(2 * T_lin), 0.0)
    assert sc.ramp_times(sc.resolve({"developed": True}), w) == (0.0, 0.0)


def test_wave_floor_keeps_its_pressure():
    """The floor's wall rows follow the orbits of their own labels, so they deform among
    themselves; their density must follow the water only (fluid/forces.py). Two periods of the
    developed start at dx = 0.75 m: every floor particle's pressure stays below 1.5 x the
    theory's largest at the lowest wall layer, rho g (d + layers dx + a e^{-k d}). Measured: it
    swings with the wave up to 1.28 x (second wall layer under the crest); summing over the wall
    neighbours too, the lowest layer swung to 1.78 x here and the floor reached 1,175 kg/m^3
    (479 kPa, 5.6 x) within 3 periods at dx = 0.5 m."""
    from fluid.particles import Kind
    sc = get("stokes-73.5-developed")
    cfg = sc.resolve({"dx": "0.75", "output_dt": "0"})
    m = sc.build(cfg)
    S, P, w = m.solver, m.solver.P, m.wave
    d, dx = cfg["depth"], cfg["dx"]
    p_max = 1000.0 * 9.81 * (d + cfg["layers"] * dx + w.a * math.exp(-w.k * d))
    worst = 0.0
    while S.t < 2.0 * w.T:
        S.step()
        n = P.n_local
        worst = max(worst, float(P.p[:n][P.kind[:n] == Kind.BOUNDARY].max()))
    assert worst < 1.5 * p_max, (worst, p_max)


def test_face_floor_follows_its_orbit_and_carries_the_water():
    """floor = faces: every floor node sits on its label's Lagrangian orbit (to round-off) and,
    over one period of the developed start at dx = 0.75 m, the penalty contact carries the
    water's weight (measured: 0.9996 of it)."""
    sc = get("stokes-73.5-developed")
    cfg = sc.resolve({"dx": "0.75", "output_dt": "0", "floor": "faces"})
    m = sc.build(cfg)
    c, w, maker = m.c, m.wave, m.maker
    nn = c.interface_positions().shape[0]
    assert nn == round(3 * 73.5 / 0.75) + 1 and m.n_elements == nn - 1
    X0 = np.zeros((nn, 3))
    X0[:, 0] = -73.5 + 0.75 * np.arange(nn)
    X0[:, 1] = -6.0
    P = c.fluid_solver.P
    n = P.n_local
    assert np.all(P.kind[:n] == 0)  # no wall particles
    weight = float(P.m[:n].sum()) * 9.81
    imp = tw = worst = 0.0
    while c.t < w.T:
        dt = c.dt
        m.step()
        Xt = maker.lagrangian(X0, c.t)[0]
        worst = max(worst, float(np.abs(c.interface_positions()[:, :2] - Xt[:, :2]).max()))
        imp += dt * float(c.F.f_nodes[:, 1].sum())
        tw += dt
    assert worst < 1e-9
    assert -imp / tw / weight == pytest.approx(1.0, abs=0.01)


def test_face_floor_starts_with_the_developed_floor_velocity():
    """floor = faces, developed start: the faces enter the coupling with the floor's orbital
    velocity at t = 0 (up to 1.2 m/s here), not at rest; the first contact forces (damping,
    completion) of the particles the developed start moved use it. Before the fix the faces
    started at rest: up to 59 m/s^2 of spurious contact acceleration on the first step at dx 0.75."""
    sc = get("stokes-73.5-developed")
    cfg = sc.resolve({"dx": "0.75", "output_dt": "0", "floor": "faces"})
    m = sc.build(cfg)
    c, maker = m.c, m.maker
    nn = c.n_if
    X0 = np.zeros((nn, 3))
    X0[:, 0] = -73.5 + 0.75 * np.arange(nn)
    X0[:, 1] = -6.0
    X, V = maker.lagrangian(X0, 0.0)
    assert np.abs(V[:, :2]).max() > 1.0
    assert np.abs(c.interface_positions()[:, :2] - X[:, :2]).max() < 1e-12
    assert np.abs(c.F.vn[:, :2] - V[:, :2]).max() < 1e-12
    # the first contact accelerations are those of the moving floor
    P = c.fluid_solver.P
    n = P.n_local
    a_first = c.F.a_c[:n].copy()
    P.a[:n] -= c.F.a_c[:n]
    c.F.vn[:, :2] = V[:, :2]
    c.F.hook(c.fluid_solver)
    assert np.array_equal(c.F.a_c[:n], a_first)


def test_face_floor_short_coarse_wave(tmp_path):
    """test_short_coarse_wave_keeps_its_height with the floor as structure faces (kernel
    completion and contact damping 1.0, the defaults). Measured (this code): height 8.2 %,
    period 1.0 %, crest 7.3 %, trough 2.2 %, w 10.3 % (Eulerian 9.7 %), deep pressure 31 % (the
    penalty contact's acoustic noise), mean level 0.6 % of the depth; the particle floor gives
    1.6 / 0.6 / 2.5 / 1.1 / 2.8 / 3.1 / 9.6 / 0.4 % (benchmarks/waves/README.md section 13).
    Bounds about 2 to 2.5 x these."""
    T = math.sqrt(2 * math.pi * 73.5 / 9.81)
    s = run(get("stokes-73.5-developed"),
            {"dx": 0.75, "t_end": 2.0 * T, "output_dt": 0.0, "progress_s": 0.0, "floor": "faces"},
            tmp_path, quiet=True)
    m = s["metrics"]
    assert s["status"] == "completed" and s["elements"] == 294
    bounds = {"height_error_rel": 0.2, "period_error_rel": 0.02, "crest_error_rel": 0.18,
              "trough_error_rel": 0.04, "w_tracer_rms_rel": 0.25, "w_tracer_rms_euler_rel": 0.2,
              "p_deep_error_rel": 0.7, "mass_error_rel": 0.0125}
    for name, bound in bounds.items():
        assert m[name] < bound, (name, m[name])
    assert (tmp_path / "structure.pvd").exists() and (tmp_path / "coupling.csv").exists()


@pytest.mark.parametrize("scene, values, words", [
    ("stokes-73.5", {"floor": "faces", "t_end": 1000.0}, ["t_end", "1000", "drift", "t_end <="]),
    ("stokes-73.5-3d", {"floor": "faces"}, ["floor", "faces", "allowed in 3D"]),
    ("stokes-73.5", {"floor": "plates"}, ["floor", "plates", "particles", "faces"]),
])
def test_face_floor_refusals(scene, values, words):
    with pytest.raises(ConfigError) as e:
        get(scene).resolve(values)
    for w in words:
        assert w in str(e.value)


def test_hold_current_restarts_bit_for_bit(tmp_path):
    """With ``hold_current`` (a force hook reading the whole water's momentum) a run stopped
    and continued repeats the uninterrupted one bit for bit."""
    sc = get("stokes-73.5-developed")
    base = {"dx": 0.75, "t_end": 2.0, "output_dt": 0.0, "sample_dt": 0.25, "hold_current": True,
            "progress_s": 0.0}
    full = run(sc, dict(base, restart_dt=1.2), tmp_path / "full", quiet=True)
    st = np.load(tmp_path / "full" / "restart.npz")
    assert 1.2 <= float(st["m_t"]) < 1.3
    cont = run(sc, {}, tmp_path / "cont", restart=tmp_path / "full" / "restart.npz", quiet=True)
    assert cont["steps"] == full["steps"] and cont["parameters"]["hold_current"] is True
    for name in ("gauges.csv", "tracers.csv"):
        a = np.loadtxt(tmp_path / "full" / name, delimiter=",", skiprows=1)
        b = np.loadtxt(tmp_path / "cont" / name, delimiter=",", skiprows=1)
        tail = a[a[:, 0] >= b[0, 0]]
        assert tail.shape == b.shape and b.shape[0] >= 3 and np.array_equal(tail, b), name


def test_a_steep_breaking_wave_stays_bounded():
    """A wave at 91 % of the breaking limit (H = 9.5 m at L = 73.5 m: H/L = 0.129, ka = 0.41),
    developed start, dx = 0.75 (H/dx 12.7), four periods. Its crests break and splash (water
    up to 10 m above the still level, splash particles at up to 30 m/s, 0.75 c0), and the
    floor, moved on the theory's orbits, keeps feeding the broken wave: the water's wave
    energy KE + PE - PE_still grows from 0.67 to 2.2 rho g a^2 L / 2 (1.8 with the mean
    current held). What must hold: no guard stops the run (finite state, water inside the
    domain, dt above its floor), the energy stays within 3 rho g a^2 L / 2, the speed below
    the sound speed c0, and the water's mass is its own."""
    sc = get("stokes-73.5")
    cfg = sc.resolve({"dx": "0.75", "H": "9.5", "developed": "true", "output_dt": "0"})
    m = sc.build(cfg)
    S, P, w = m.solver, m.solver.P, m.wave
    n = P.n_local
    f = P.kind[:n] == Kind.FLUID
    m_f = P.m[:n][f].copy()
    pe_still = np.sum(m_f * w.g * P.x0[:n][f, 1])
    E_ref = 0.5 * 1000.0 * w.g * w.a ** 2 * w.L

    def energy_and_speed():
        n = P.n_local
        f = P.kind[:n] == Kind.FLUID
        v2 = np.sum(P.v[:n][f] ** 2, axis=1)
        e = 0.5 * np.sum(P.m[:n][f] * v2) + np.sum(P.m[:n][f] * w.g * P.x[:n][f, 1]) - pe_still
        return e / E_ref, math.sqrt(v2.max())

    e0, _ = energy_and_speed()
    worst_e, worst_v = e0, 0.0
    while S.t < 4.0 * w.T:
        S.step()  # a guard's StabilityError fails the test
        if S.steps % 10 == 0:
            e, v = energy_and_speed()
            worst_e, worst_v = max(worst_e, e), max(worst_v, v)
    assert 0.5 < e0 < 1.0
    assert np.isfinite(worst_e) and worst_e < 3.0
    assert worst_v < S.cfg.c0
    n = P.n_local
    assert P.m[:n][P.kind[:n] == Kind.FLUID].sum() == pytest.approx(m_f.sum(), rel=1e-12)


def test_a_gauge_that_loses_the_surface_gives_no_heights(tmp_path):
    """H = 10.4 m in the 6 m tank: the troughs pass the gauges' start at -d/2, where they read
    NaN; the heights of the waves they still saw were 56 % off. Such a gauge now gives no
    heights, and level_lost_fraction says how much was lost."""
    import csv
    T = math.sqrt(2 * math.pi * 73.5 / 9.81)
    s = run(get("stokes-73.5-developed"), {"dx": 0.75, "H": 10.4, "t_end": 2.2 * T, "output_dt": 0.0,
                                           "progress_s": 0.0}, tmp_path, quiet=True)
    m = s["metrics"]
    assert m["level_lost_fraction"] > 0.01
    with open(tmp_path / "gauges.csv") as f:
        rows = list(csv.DictReader(f))
    for i in range(3):
        if any(math.isnan(float(r[f"eta_g{i}"])) for r in rows):
            assert m[f"height_err_g{i}"] is None or math.isnan(m[f"height_err_g{i}"])


# ---------------------------------------------------------------- the scene's metrics on the theory
def _tait_hydrostatic_pressure(depth, fc, n=400):
    """Gauge pressure at ``depth`` below the surface of a Tait column, dp/dD = rho(p) g by RK4
    (independent of fluid.eos.hydrostatic_density's closed form)."""
    assert fc.eos == "tait"
    B = fc.rho0 * fc.c0 ** 2 / fc.gamma

    def f(p):
        return fc.g * fc.rho0 * (1.0 + p / B) ** (1.0 / fc.gamma)
    p, h = 0.0, depth / n
    for _ in range(n):
        k1 = f(p)
        k2 = f(p + 0.5 * h * k1)
        k3 = f(p + 0.5 * h * k2)
        k4 = f(p + h * k3)
        p += h * (k1 + 2.0 * k2 + 2.0 * k3 + k4) / 6.0
    return p


def _theory_series(model, cfg, eta_of=None, w_factor=1.0, extra_drift=(0.0, 0.0, 0.0), dp=0.0):
    """gauges.csv and tracers.csv as the scene writes them, filled with the second-order wave
    (fluid/stokes.py, the developed start: no ramp): level gauges at x = i L/3 reading from
    y = -d/2 up, the deep gauge at (L/2, -d/2), tracers on their labels' Lagrangian orbits
    (x wrapped into the periodic box). eta_of(t, eta) perturbs the elevations, w_factor the
    tracers' vertical velocities, extra_drift[j] adds a drift speed to tracer j, dp a constant
    to the deep pressure."""
    wave, L, d = model.wave, cfg["L"], cfg["depth"]
    t = np.arange(0.0, cfg["t_end"] + 1e-9, cfg["sample_dt"])
    gz = {"t": t, "volume": np.full(t.size, L * d)}
    for i in range(3):
        eta = wave.eta(i * L / 3.0, t)
        gz[f"eta_g{i}"] = (eta if eta_of is None else eta_of(t, eta)) + 0.5 * d
    gz["p_deep"] = (_tait_hydrostatic_pressure(0.5 * d, model.fluid_cfg)
                    + wave.dynamic_pressure(0.5 * L, -0.5 * d, t) + dp)
    tr = {"t": t}
    for j, label in enumerate(model.tracer_labels):
        XV = [wave.lagrangian(label[None, :], ti, dim=2) for ti in t]
        X = np.array([x[0][0] for x in XV])
        V = np.array([x[1][0] for x in XV])
        tr[f"tr{j}_x"] = np.mod(X[:, 0] + extra_drift[j] * t, L)
        tr[f"tr{j}_y"] = X[:, 1]
        tr[f"tr{j}_u"] = V[:, 0] + extra_drift[j]
        tr[f"tr{j}_w"] = w_factor * V[:, 1]
    return {"gauges.csv": gz, "tracers.csv": tr}


@pytest.fixture(scope="module")
def developed_model():
    sc = get("stokes-73.5-developed")
    cfg = sc.resolve({"dx": "0.75", "output_dt": "0"})
    return sc, cfg, sc.build(cfg)


def test_metrics_of_the_theorys_own_wave_are_zero(developed_model):
    """The scene's metrics fed the second-order wave itself (gauges, deep pressure, tracers
    from fluid/stokes.py over the developed start's 10 periods) give no error: each metric's
    reference is the theory's. The wave's numbers are checked here from their own formulas
    (deep water, validation.md section 1): crest a + k a^2/2, trough -a + k a^2/2, period
    2 pi/sigma with sigma = sqrt(g k)(1 + (ka)^2/2) (amplitude_dispersion)."""
    sc, cfg, model = developed_model
    w = model.wave
    k, a = 2 * math.pi / 73.5, 2.0
    assert (w.k, w.a) == (pytest.approx(k, rel=1e-14), a)
    assert w.crest == pytest.approx(a + 0.5 * k * a * a, rel=1e-14)
    assert w.trough == pytest.approx(-a + 0.5 * k * a * a, rel=1e-14)
    assert w.T == pytest.approx(2 * math.pi / (math.sqrt(9.81 * k) * (1 + 0.5 * (k * a) ** 2)), rel=1e-14)
    assert sc.window(cfg, w) == (0.0, cfg["t_end"])
    m = sc.metrics(model, _theory_series(model, cfg), cfg)
    for name in ("height_error_rel", "period_error_rel", "crest_error_rel", "trough_error_rel"):
        assert m[name] < 2e-5, (name, m[name])  # sampled at T/50, peaks refined by parabolas
    assert abs(m["height_decay_rel"]) < 1e-5
    assert m["w_tracer_rms_rel"] < 1e-12
    assert m["drift_error_rel"] < 2e-3  # the mean positions over a sampled orbit (measured 1.1e-3)
    assert m["mass_error_rel"] < 1e-12 and m["volume_error_rel"] == 0.0
    assert m["p_deep_error_rel"] < 1e-6
    assert m["free_wave_rel"] < 1e-6 and m["counter_wave_rel"] < 1e-6
    assert m["level_lost_fraction"] == 0.0


def test_metrics_of_a_perturbed_theory_wave_give_the_known_errors(developed_model):
    """Known perturbations of the theory's series give the errors the metrics' definitions
    (cases/scenes/stokes.py docstring) say: heights x 1.05 -> height, crest and trough errors
    0.05; a first-order wave (no second harmonic) -> crest error (k a^2/2)/(a + k a^2/2) and
    trough error (k a^2/2)/(a - k a^2/2); heights shrinking by 3 % per 10 periods ->
    height_decay_rel 0.03; the level raised by 0.06 m in the last period -> mass 0.06/d;
    w x 1.1 -> w_rms RMS(0.1 w)/(a sigma), about 0.1 e^{k z0}/sqrt 2; tracer drifts 1.1, 1.2,
    0.5 x U_s = a^2 sigma k e^{2 k z0} -> drift errors 0.1, 0.2, 0.5; the deep pressure
    0.05 rho g a e^{k y_g} high -> p_deep_error_rel 0.05."""
    sc, cfg, model = developed_model
    w = model.wave
    k, a, sigma, T, d = w.k, 0.5 * cfg["H"], 2 * math.pi / w.T, w.T, cfg["depth"]
    m = sc.metrics(model, _theory_series(model, cfg, eta_of=lambda t, e: 1.05 * e), cfg)
    for name in ("height_error_rel", "crest_error_rel", "trough_error_rel"):
        assert m[name] == pytest.approx(0.05, abs=1e-4), name
    for i in range(3):
        assert m[f"height_err_g{i}"] == pytest.approx(0.05, abs=1e-4)
    assert m["period_error_rel"] < 2e-5

    lin = _theory_series(model, cfg)
    for i in range(3):
        th = w.theta(i * cfg["L"] / 3.0, lin["gauges.csv"]["t"])
        lin["gauges.csv"][f"eta_g{i}"] = a * np.cos(th) + 0.5 * d
    m = sc.metrics(model, lin, cfg)
    assert m["crest_error_rel"] == pytest.approx(0.5 * k * a * a / (a + 0.5 * k * a * a), rel=1e-3)
    assert m["trough_error_rel"] == pytest.approx(0.5 * k * a * a / (a - 0.5 * k * a * a), rel=1e-3)
    assert m["height_error_rel"] < 2e-5

    m = sc.metrics(model, _theory_series(model, cfg, eta_of=lambda t, e: e * (1 - 0.03 * t / (10 * T))), cfg)
    assert m["height_decay_rel"] == pytest.approx(0.03, rel=0.02)

    m = sc.metrics(model, _theory_series(model, cfg, eta_of=lambda t, e: e + 0.06 * (t >= t[-1] - T)), cfg)
    assert m["mass_error_rel"] == pytest.approx(0.06 / d, rel=1e-9)

    base = _theory_series(model, cfg)["tracers.csv"]
    m = sc.metrics(model, _theory_series(model, cfg, w_factor=1.1), cfg)
    for j, label in enumerate(model.tracer_labels):
        wj = np.asarray(base[f"tr{j}_w"])
        assert m[f"w_rms_tr{j}"] == pytest.approx(0.1 * np.sqrt(np.mean(wj ** 2)) / (a * sigma), rel=1e-9)
        assert m[f"w_rms_tr{j}"] == pytest.approx(0.1 * math.exp(k * label[1]) / math.sqrt(2), rel=0.03)
    Us = [a * a * sigma * k * math.exp(2 * k * lab[1]) for lab in model.tracer_labels]
    factors = (0.1, 0.2, -0.5)
    m = sc.metrics(model, _theory_series(model, cfg, extra_drift=[f * u for f, u in zip(factors, Us)]), cfg)
    for j, f in enumerate(factors):
        assert m[f"drift_err_tr{j}"] == pytest.approx(abs(f), abs=2e-3), j
    assert m["drift_error_rel"] == pytest.approx(0.5, abs=2e-3)

    yg = -0.5 * d
    m = sc.metrics(model, _theory_series(model, cfg, dp=0.05 * 1000.0 * 9.81 * a * math.exp(k * yg)), cfg)
    assert m["p_deep_error_rel"] == pytest.approx(0.05, rel=1e-6)


def test_ramped_metrics_start_one_period_after_the_ramp():
    """The ramped start's window opens one period after the ramp, t_ramp + T = 3 T by default
    (periods 3 to 10): a series that holds the theory's wave from there on, and a wave of half
    the height before, gives no height, crest or period error; the window opened at the end
    of the ramp (2 T) would take in the half-height wave."""
    sc = get("stokes-73.5")
    cfg = sc.resolve({"dx": "0.75", "output_dt": "0"})
    model = sc.build(cfg)
    w = model.wave
    t0 = sc.window(cfg, w)[0]
    assert t0 == pytest.approx(3.0 * w.T, rel=1e-12)
    series = _theory_series(model, cfg, eta_of=lambda t, e: np.where(t < t0 - 1e-9, 0.5 * e, e))
    series["gauges.csv"]["p_deep"] = (_tait_hydrostatic_pressure(0.5 * cfg["depth"], model.fluid_cfg)
                                      + w.dynamic_pressure(0.5 * cfg["L"], -0.5 * cfg["depth"],
                                                           series["gauges.csv"]["t"]))
    del series["tracers.csv"]  # (the ramped orbit is the maker's; not what this checks)
    m = sc.metrics(model, series, cfg)
    for name in ("height_error_rel", "period_error_rel", "crest_error_rel", "trough_error_rel"):
        assert m[name] < 1e-3, (name, m[name])
    assert abs(m["height_decay_rel"]) < 1e-3
    assert m["p_deep_error_rel"] < 1e-6
