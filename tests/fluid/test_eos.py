import numpy as np
import pytest

from fluid import eos


@pytest.mark.parametrize("eos_id", [eos.TAIT, eos.LINEAR])
def test_round_trip(eos_id):
    rho = np.linspace(990.0, 1010.0, 11)
    p = np.empty_like(rho)
    c = np.empty_like(rho)
    eos.pressure(rho, p, c, len(rho), eos_id, 1000.0, 30.0, 7.0, 0.0, -np.inf)
    assert np.allclose(eos.density(p, eos_id, 1000.0, 30.0, 7.0, 0.0), rho, rtol=1e-13)
    # c^2 = dp/drho
    dp = np.gradient(p, rho)
    assert np.allclose(c[1:-1] ** 2, dp[1:-1], rtol=1e-3)


def test_cutoff_pressure():
    rho = np.array([900.0, 1000.0])
    p, c = np.empty(2), np.empty(2)
    eos.pressure(rho, p, c, 2, eos.TAIT, 1000.0, 30.0, 7.0, 0.0, -1000.0)
    assert p[0] == -1000.0 and p[1] == 0.0


@pytest.mark.parametrize("eos_id", [eos.TAIT, eos.LINEAR])
def test_hydrostatic_profile_balances_gravity(eos_id):
    # dp/dd = rho g along the profile (section 2.3)
    d = np.linspace(0.0, 10.0, 2001)
    rho = eos.hydrostatic_density(d, 9.81, eos_id, 1000.0, 40.0, 7.0)
    p, c = np.empty_like(rho), np.empty_like(rho)
    eos.pressure(rho, p, c, len(rho), eos_id, 1000.0, 40.0, 7.0, 0.0, -np.inf)
    dpdd = np.gradient(p, d)
    assert np.allclose(dpdd[1:-1], rho[1:-1] * 9.81, rtol=1e-5)


@pytest.mark.parametrize("gamma", [7.0, 2.0, 1.0, 7.5])
def test_whole_number_gamma_by_products_matches_pow(gamma):
    # the products for a whole-number gamma (odd: c without sqrt) agree with pow() to round-off
    rho = 1000.0 * (1.0 + 0.05 * np.random.default_rng(3).standard_normal(1000))
    p, c = np.empty_like(rho), np.empty_like(rho)
    eos.pressure(rho, p, c, len(rho), eos.TAIT, 1000.0, 30.0, gamma, 0.0, -np.inf)
    B = 1000.0 * 30.0**2 / gamma
    r = rho / 1000.0
    assert np.allclose(p / B + 1.0, r**gamma, rtol=3e-15, atol=0.0)
    assert np.allclose(c, 30.0 * np.sqrt(r ** (gamma - 1.0)), rtol=3e-15, atol=0.0)
    assert not np.allclose(p / B + 1.0, r ** (gamma + 0.01), rtol=1e-6)


def test_gamma_seven_takes_the_products():
    # the odd-gamma path itself (not pow): p = B ((r^3)^2 r - 1), c = c0 r^3, r^3 = r (r r)
    rho = 1000.0 * (1.0 + 0.05 * np.random.default_rng(4).standard_normal(1000))
    p, c = np.empty_like(rho), np.empty_like(rho)
    eos.pressure(rho, p, c, len(rho), eos.TAIT, 1000.0, 30.0, 7.0, 0.0, -np.inf)
    r = rho / 1000.0
    r3 = r * (r * r)
    assert np.array_equal(p, 1000.0 * 30.0 * 30.0 / 7.0 * (r3 * r3 * r - 1.0))
    assert np.array_equal(c, 30.0 * r3)


@pytest.mark.parametrize("eos_id,gamma", [(eos.TAIT, 7.0), (eos.TAIT, 2.0), (eos.TAIT, 7.5), (eos.LINEAR, 7.0)])
def test_background_pressure_shifts_every_pressure_by_p0(eos_id, gamma):
    """p0 (a --set option) is added on every path of eq. 5 and the linear EOS: p(rho0) = p0,
    p - p0 is the p0 = 0 pressure, c does not change, and the inverse returns rho (the other
    tests used p0 = 0 only: dropping p0 from the gamma = 7 path passed them; review mutation)."""
    rho = np.concatenate([[1000.0], np.linspace(990.0, 1010.0, 11)])
    p, c, p_ref, c_ref = (np.empty_like(rho) for _ in range(4))
    eos.pressure(rho, p, c, len(rho), eos_id, 1000.0, 30.0, gamma, 5000.0, -np.inf)
    eos.pressure(rho, p_ref, c_ref, len(rho), eos_id, 1000.0, 30.0, gamma, 0.0, -np.inf)
    assert p[0] == 5000.0
    assert np.allclose(p - 5000.0, p_ref, rtol=0, atol=1e-9 * np.abs(p_ref).max())
    assert np.array_equal(c, c_ref)
    assert np.allclose(eos.density(p, eos_id, 1000.0, 30.0, gamma, 5000.0), rho, rtol=1e-13)
