"""Reference formulas of the scene metrics against validation.md's numbers, computed here
independently (a wrong reference would move a scene's error metric without any run noticing:
the scene tests bound those metrics loosely)."""
import math

import numpy as np
import pytest
from scipy.integrate import quad

from cases.scenes import get
from cases.scenes.cylinder_drop import cs_campbell_weynberg, cs_campbell_weynberg_mean


def test_campbell_weynberg_fit_and_its_window_mean():
    """validation.md section 5: Cs(s) = 5.15 / (1 + 19 s/D) + 0.55 s/D (DNV-RP-C205). The
    coefficient 0.55 changed to 0.055 (review mutation) passed every cases test."""
    for x in (0.0, 0.05, 0.1, 0.5, 1.0):
        assert cs_campbell_weynberg(x) == pytest.approx(5.15 / (1 + 19 * x) + 0.55 * x, rel=1e-14)
    assert cs_campbell_weynberg(1.0) == pytest.approx(0.8075, rel=1e-12)
    # the window mean over 0 < s <= 0.1 D: 2.913 (cylinder_drop docstring), by quadrature here
    for x1 in (0.1, 0.03):
        num = quad(lambda x: 5.15 / (1 + 19 * x) + 0.55 * x, 0.0, x1)[0] / x1
        assert cs_campbell_weynberg_mean(x1) == pytest.approx(num, rel=1e-12)
    assert cs_campbell_weynberg_mean(0.1) == pytest.approx(2.913, abs=5e-4)


def test_floating_box_archimedes_draft_and_heave_period():
    """validation.md section 2: displaced water = body mass, rho0 B d = rho_b B Hb, rho0 = 1000;
    T_n = 2 pi sqrt((d + pi B / 8) / g)."""
    sc = get("floating-box")
    cfg = sc.resolve({"rho_b": 600.0})
    d = cfg["rho_b"] * cfg["B"] * cfg["Hb"] / (1000.0 * cfg["B"])
    assert sc.draft(cfg) == pytest.approx(d, rel=1e-14)
    assert sc.heave_period_ref(cfg) == pytest.approx(2 * math.pi * math.sqrt((d + math.pi * cfg["B"] / 8) / 9.81),
                                                     rel=1e-14)


def test_cantilever_beta_l_are_roots_of_the_frequency_equation():
    """validation.md section 4: beta_n L of the clamped-free beam, the roots of
    1 + cos(x) cosh(x) = 0 (Blevins table 8-1): 1.87510, 4.69409, 7.85476."""
    from scipy.optimize import brentq
    from structure.analysis import BETA_L
    roots = [brentq(lambda x: 1 + math.cos(x) * math.cosh(x), lo, hi) for lo, hi in ((1, 3), (4, 5.5), (7, 8.5))]
    assert np.allclose(BETA_L, roots, rtol=1e-8)
    assert np.allclose(BETA_L, [1.87510, 4.69409, 7.85476], atol=6e-6)


def test_plate_static_deflection_is_validation_md_number():
    """validation.md section 3: w = q L^4 / (384 D), D = E h^3 / (12 (1 - nu^2)),
    q = rho g Hw + rho_s g h -> -6.86e-5 m (water only -6.43e-5 m), at the scene's defaults.
    384 -> 385, the plate's weight dropped from q and (1 - nu^2) -> (1 - nu) passed every cases
    test but the slow deflection runs (review mutations; 385 passed those too: 0.26 %)."""
    from cases.scenes.plate_hydrostatic import plate_deflection_ref
    sc = get("plate-hydrostatic")
    cfg = sc.resolve({})
    assert (cfg["L"], cfg["Hw"], cfg["h"], cfg["E"], cfg["nu"], cfg["rho_s"]) == (1.0, 2.0, 0.05, 67.5e9, 0.34, 2700.0)
    w = plate_deflection_ref(cfg["L"], cfg["Hw"], cfg["h"], cfg["E"], cfg["nu"], cfg["rho_s"])
    assert w == pytest.approx(-6.86e-5, rel=1e-3)
    assert plate_deflection_ref(1.0, 2.0, 0.05, 67.5e9, 0.34, 0.0) == pytest.approx(-6.43e-5, rel=1e-3)
    # the metric is the mean mid-span deflection over the last half against it
    t = np.linspace(0.0, 1.0, 501)
    g = {"t": t, "w_mid": np.where(t >= 0.5, -6.86e-5, 0.0), "load_mean": np.full(t.size, 1000 * 9.81 * 2.0),
         "substeps": np.ones(t.size)}
    model = type("M", (), {"t": 1.0})()
    m = sc.metrics(model, {"gauges.csv": g, "coupling.csv": {"coupling_share": [0.1], "crossings": [0.0]}}, cfg)
    assert m["deflection_ref"] == pytest.approx(-6.86e-5, rel=1e-3)
    assert m["deflection_error_rel"] < 1e-3 and m["load_error_rel"] < 1e-12


def test_slamming_coefficient_definition_and_windows():
    """validation.md section 5: Cs = F / (rho V^2 D / 2) against s = V t, s/D (not R); the
    metric windows 0 < s/D <= 0.1 (and 0-0.02, 0.02-0.05, 0.05-0.1) against the
    Campbell-Weynberg means by quadrature (4.371, 3.143, 2.193; 2.913 over the whole window).
    Cs on rho V^2 D (the 1/2 dropped) passed every cases test: it halves Cs and the 30 m/s
    entry's slamming_cw_error_rel read 0.27 instead of 0.45 (review mutation)."""
    from cases.runner import run
    import tempfile
    sc = get("cylinder-drop-rigid")
    cfg = sc.resolve({"dx": 0.0164})
    V = math.sqrt(2 * 9.81 * 1.0)
    assert sc.speed(cfg) == pytest.approx(V, rel=1e-14) and cfg["D"] == 0.306
    with tempfile.TemporaryDirectory() as d:
        s = run(sc, {"dx": 0.0164, "max_steps": 40, "output_dt": 0.0, "progress_s": 0.0}, d, quiet=True)
        assert s["status"] == "completed"
        rows = open(f"{d}/gauges.csv").read().splitlines()
    head = rows[0].split(",")
    col = {k: np.array([float(r.split(",")[i]) for r in rows[1:]]) for i, k in enumerate(head)}
    assert col["Fy"].min() >= 0 and col["Fy"].max() > 0               # the water pushes up (intermittently)
    assert np.allclose(col["s"], V * col["t"], rtol=1e-6, atol=1e-12)
    assert np.allclose(col["s_D"], col["s"] / 0.306, rtol=1e-12)
    assert np.allclose(col["Cs"], col["Fy"] / (0.5 * 1000.0 * V ** 2 * 0.306), rtol=1e-12)
    assert np.allclose(col["Cs_CW"], 5.15 / (1 + 19 * col["s_D"]) + 0.55 * col["s_D"], rtol=1e-12)
    # the metric on a synthetic history: Cs on the fit (error ~ 0), then twice it (error 1)
    f = lambda x: 5.15 / (1 + 19 * x) + 0.55 * x
    cfg = sc.resolve({})
    sD = np.linspace(0.0, 0.11, 22001)
    model = type("M", (), {"t": 0.11 * 0.306 / V})()
    cpl = {"crossings": [0.0], "coupling_share": [0.1], "max_penetration_hc": [0.0]}
    for k in (1.0, 2.0):
        m = sc.metrics(model, {"gauges.csv": {"s_D": sD, "Cs": k * f(sD)}, "coupling.csv": cpl}, cfg)
        assert m["slamming_window_s_D"] == 0.1
        assert m["Cs_CW_mean"] == pytest.approx(2.9134, abs=1e-4)
        assert m["slamming_cw_error_rel"] == pytest.approx(k - 1.0, abs=2e-3)
        assert sc.windows == ((0.0, 0.02), (0.02, 0.05), (0.05, 0.1))
        for (a, b), ref in zip(sc.windows, (4.3706, 3.1431, 2.1928)):
            assert m[f"Cs_mean_{a:g}_{b:g}"] == pytest.approx(k * quad(f, a, b)[0] / (b - a), rel=2e-3)
            assert quad(f, a, b)[0] / (b - a) == pytest.approx(ref, abs=1e-4)
