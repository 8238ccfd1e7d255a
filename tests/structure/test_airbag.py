"""Control-volume airbag: slow isothermal inflation of a spherical membrane."""
import numpy as np

from structure import Material, MembraneSection, Structure, StructureMesh, kernels

R0, T_F, E, NU, RHO = 0.5, 5e-4, 1e8, 0.3, 1000.0
RG, TG, PA = 287.0, 293.15, 101325.0


def membrane_dp(V, V0):
    """Sphere membrane, small strain: Delta p pi R^2 = 2 pi R N / lam, with the stress
    resultant per reference length N = E t eps / (1 - nu), eps = lam - 1, lam = R/R0 (the
    element forces act on reference lengths): Delta p = 2 E t eps / ((1 - nu) R0 lam^2)."""
    lam = (V / V0) ** (1.0 / 3.0)
    return 2 * T_F * E * (lam - 1) / ((1 - NU) * R0 * lam ** 2)


def test_slow_isothermal_inflation_follows_gas_law_and_membrane_theory():
    s = Structure(StructureMesh.sphere(R0, refine=3))
    s.add_membranes(MembraneSection(Material(E, NU, RHO), T_F))
    t_inf = 0.4
    flow = {"mdot": 0.0}
    bag = s.add_airbag("surface", R_gas=RG, T=TG, p_ambient=PA,
                       mass_flow=lambda t: flow["mdot"] if t < t_inf else 0.0)
    omega = np.sqrt(2 * E / ((1 - NU) * RHO * R0 ** 2))  # breathing mode
    s.add_damping("mass", 0.5 * omega)  # 25 % of critical: little lag behind the gas
    s.finalize()
    V0, m0 = bag.V, bag.m
    assert np.isclose(bag.p, PA, rtol=1e-14)
    eps = 0.01
    m_end = (PA + 2 * T_F * E * eps / ((1 - NU) * R0 * (1 + eps) ** 2)) * V0 * (1 + eps) ** 3 / (RG * TG)
    flow["mdot"] = (m_end - m0) / t_inf
    dt = s.stable_dt()
    gas, quasi = [], []
    while s.t < 0.45:
        s.advance(dt)
        if s.steps % 50 == 0:
            gas.append(abs(bag.p * bag.V / (bag.m * RG * TG) - 1))
            if s.t > 0.2:  # the second half of the inflation and the hold: quasi-static
                quasi.append(abs((bag.p - PA) / membrane_dp(bag.V, V0) - 1))
    m_in = m0 + flow["mdot"] * t_inf
    print(f"airbag: max |pV/mRT - 1| = {max(gas):.1e}, max |dp/dp_membrane - 1| = {max(quasi):.2e} "
          f"(final {quasi[-1]:.2e}), final dp = {bag.p - PA:.1f} Pa")
    assert max(gas) < 1e-12
    assert max(quasi) < 1e-2
    assert abs(bag.m / m_in - 1) < 1e-4  # mass from the flow rate (last step straddles t_inf)
    assert bag.V > V0


def test_porosity_leak_deflates_towards_ambient():
    s = Structure(StructureMesh.sphere(R0, refine=1))
    s.add_membranes(MembraneSection(Material(E, NU, RHO), T_F))
    bag = s.add_airbag("surface", R_gas=RG, T=TG, p_ambient=PA, porosity=1e-5)
    s.add_damping("mass", 2000.0)
    s.finalize()
    bag.m *= 1.02  # start over-pressured
    bag.p = bag.m * RG * TG / bag.V
    dp0 = bag.p - PA
    for _ in range(3000):
        s.advance()
    assert 0 < bag.p - PA < 0.5 * dp0


def test_adiabatic_filling_of_a_rigid_chamber():
    """Fixed walls (dV = 0), inflow at T_in = T0 doubling the gas mass:
    m cv T - m0 cv T0 = cp T_in (m - m0) -> T = (1 + gamma) T0 / 2."""
    s = Structure(StructureMesh.sphere(R0, refine=1))
    s.add_membranes(MembraneSection(Material(E, NU, RHO), T_F))
    s.fix("all")
    bag = s.add_airbag("surface", R_gas=RG, T=TG, p_ambient=PA, mode="adiabatic", gamma=1.4,
                       mass_flow=lambda t: rate["v"])
    rate = {"v": 0.0}
    s.finalize()
    m0 = bag.m
    n = 400
    dt = s.stable_dt()
    rate["v"] = m0 / (n * dt)
    for _ in range(n):
        s.advance(dt)
    assert abs(bag.m / (2 * m0) - 1) < 1e-12
    assert abs(bag.T / (1.2 * TG) - 1) < 1e-12
    assert abs(bag.p * bag.V / (bag.m * RG * bag.T) - 1) < 1e-12


def test_refresh_one_pass_matches_the_two_pass_load():
    """refresh: volume and pressure load in one pass over the faces = the volume pass then
    the load pass at p(V)."""
    s = Structure(StructureMesh.sphere(1.0, 1))
    s.add_membranes(MembraneSection(Material(1e9, 0.3, 1000.0), 1e-3))
    bag = s.add_airbag("surface", m0=2.0)
    s.finalize()
    x = s.x * (1.0 + 0.05 * np.random.default_rng(1).standard_normal((s.n_nodes, 1)))
    f = np.ones(s.n_nodes * s.ndn)
    bag.refresh(x, f, s.ndn)
    f_ref = np.ones_like(f)
    V, A = kernels.pressure_forces(bag.faces, x, 0.0, np.zeros_like(f), s.ndn)
    p = bag.m * bag.R_gas * bag.T / V
    kernels.pressure_forces(bag.faces, x, p - bag.p_ambient, f_ref, s.ndn)
    assert np.isclose(bag.V, V, rtol=1e-14) and np.isclose(bag.area, A, rtol=1e-14) and bag.p == p
    assert np.allclose(f, f_ref, rtol=1e-12, atol=1e-12 * np.abs(f_ref).max())


def test_refresh_allocates_nothing_per_step():
    """The per-step refresh gathers the bag's nodes into a preallocated buffer and scatters
    the load in place: its traced allocations do not grow with the node count (before: two
    (n, 3) temporaries, 31 kB per call for the 642 nodes here)."""
    import tracemalloc
    s = Structure(StructureMesh.sphere(1.0, 3))
    s.add_membranes(MembraneSection(Material(1e9, 0.3, 1000.0), 1e-3))
    bag = s.add_airbag("surface", m0=2.0)
    s.finalize()
    f = np.zeros(s.n_nodes * s.ndn)
    bag.refresh(s.x, f, s.ndn)  # compiled
    tracemalloc.start()
    base = tracemalloc.get_traced_memory()[0]
    for _ in range(5):
        bag.refresh(s.x, f, s.ndn)
    peak = tracemalloc.get_traced_memory()[1] - base
    tracemalloc.stop()
    assert peak < 3 * 8 * s.n_nodes // 4, peak  # well under one (n, 3) float array
