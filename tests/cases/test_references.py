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
