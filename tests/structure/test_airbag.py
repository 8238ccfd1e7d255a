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


def _breathing_bag(E_m, t_m, mode, over, refine=2):
    s = Structure(StructureMesh.sphere(R0, refine=refine))
    s.add_membranes(MembraneSection(Material(E_m, NU, RHO), t_m))
    bag = s.add_airbag("surface", R_gas=RG, T=TG, p_ambient=PA, mode=mode, gamma=1.4)
    s.finalize()
    bag.m *= over  # over-filled at the mesh's volume
    bag.p = bag.m * RG * TG / bag.V
    return s, bag


def _kicked(s, bag, steps=1500):
    """|V/V0 - 1| of each step after a radial kick of 0.01 m/s, stepping at the stable step."""
    s.v.reshape(-1, s.ndn)[:, :3] = 0.01 * s.x / R0
    V0 = bag.V
    dv = []
    for _ in range(steps):
        s.advance(s.stable_dt())
        dv.append(abs(bag.V / V0 - 1))
    return dv


def test_adiabatic_breathing_bag_keeps_its_energy():
    """A closed bag 5 % over-filled, free, no damping: the gas energy pV/(gamma - 1), the
    membrane's and the ambient work p_amb V add up to a constant, pV^gamma stays the
    isentrope's and V never falls below its start (the bag's least volume). With the
    pressure of the step before's temperature the gas stiffened one step late (a review
    helper's run, 3.75 % over-filled: V/V0 over [0.83, 1.19], the kinetic energy 2.0e3 J, the
    total up by 5.2e3 J where the oscillation holds about 15 J)."""
    s, bag = _breathing_bag(E, T_F, "adiabatic", 1.05)
    V0 = bag.V
    E0 = bag.p * bag.V / 0.4 + PA * bag.V
    pv0 = bag.p * bag.V ** 1.4
    vmin, vmax, kemax, pv_err = np.inf, 0.0, 0.0, 0.0
    while s.t < 0.05:
        s.advance(s.stable_dt())
        vmin, vmax = min(vmin, bag.V / V0), max(vmax, bag.V / V0)
        kemax = max(kemax, s.energy.last[1])
        pv_err = max(pv_err, abs(bag.p * bag.V ** 1.4 / pv0 - 1))
    ke, ie = s.energy.last[1], s.energy.last[2]
    drift = ke + ie + bag.p * bag.V / 0.4 + PA * bag.V - E0
    print(f"adiabatic bag: V/V0 in [{vmin:.4f}, {vmax:.4f}], KE max {kemax:.2f} J, energy drift "
          f"{drift:.3f} J, pV^gamma {pv_err:.1e}")
    assert pv_err < 1e-12
    assert vmin > 0.9999 and vmax < 1.06
    assert kemax < 40.0 and abs(drift) < 0.1 * kemax


def test_soft_bag_is_stable_at_its_stable_step():
    """A soft, thin membrane (E 1 MPa, 0.1 mm) around 0.26 m^3 of air at 1 bar: the gas, not the
    membrane, sets the step (breathing mode omega^2 = 3 gamma_eff p / (rho t R0)). The
    elements' step alone put it at omega dt = 6.6 / 7.9 and the run stopped at step 11 / 12."""
    for mode, g in (("isothermal", 1.0), ("adiabatic", 1.4)):
        s, bag = _breathing_bag(1e6, 1e-4, mode, 1.0)
        dt = s.stable_dt()
        omega = np.sqrt(3 * g * PA / (RHO * 1e-4 * R0))
        assert omega * dt < 2.0 * s.safety
        dv = _kicked(s, bag)
        print(f"{mode}: omega dt {omega * dt:.2f}, max |V/V0 - 1| first / last 300 steps "
              f"{max(dv[:300]):.2e} / {max(dv[-300:]):.2e}")
        assert max(dv[-300:]) < 1.2 * max(dv[:300]) < 1e-4


def test_flipped_face_is_refused():
    """A cube with one side's two triangles reversed is closed but not oriented: its
    divergence volume depends on the origin (8 m^3 read 21.3 moved by 5 m)."""
    from structure.airbag import Airbag
    from structure.sections import StructureInputError
    import pytest
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    F = np.array([t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))])
    P = 2.0 * np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float)
    bag = Airbag(F)
    bag.start(P + 5.0)
    assert np.isclose(bag.V, 8.0, rtol=1e-14)
    G = F.copy()
    G[:2] = G[:2, ::-1]
    with pytest.raises(StructureInputError, match=r"'faces' is not consistently oriented \(face"):
        Airbag(G)


def test_bag_carrying_a_light_rigid_body_is_stable_at_its_stable_step():
    """The soft bag's cap (z > 0.3 m) a rigid body of 1 % of its membrane's mass: the gas acts
    on the body's mass and inertia, not on its nodes' (the nodal masses gave a step of 5.4e-4
    s and the bag blew up at step 5; review helper)."""
    mesh = StructureMesh.sphere(R0, refine=2)
    s = Structure(mesh)
    s.add_membranes(MembraneSection(Material(1e6, NU, RHO), 1e-4))
    bag = s.add_airbag("surface", R_gas=RG, T=TG, p_ambient=PA)
    cap = np.nonzero(mesh.points[:, 2] > 0.3)[0]
    M = 0.01 * RHO * 1e-4 * 2 * np.pi * R0 * (R0 - 0.3)
    s.add_rigid_body(cap, mass=M, inertia=np.eye(3) * M * 0.05, cg=mesh.points[cap].mean(axis=0))
    s.finalize()
    dv = _kicked(s, bag)
    print(f"bag with a light body: stable_dt {s.stable_dt():.3e}, max |V/V0 - 1| first / last 300 steps "
          f"{max(dv[:300]):.2e} / {max(dv[-300:]):.2e}")
    assert max(dv[-300:]) < 1.2 * max(dv[:300]) < 1e-4


def test_gas_stiffness_bound_is_the_derivative_of_the_pressure_load():
    """omega2 (the stable step's gas term) against the gas stiffness by finite differences:
    at p = p_ambient the follower part (p - p_amb) da/dx vanishes and dF/dx = -gamma (p / V)
    a a^T exactly; its largest mass-scaled eigenvalue, from the difference quotients of
    refresh(), equals gamma (p / V) sum |a_i|^2 / m_i (isentropic and isothermal)."""
    for mode in ("adiabatic", "isothermal"):  # gamma_eff 1.4 / 1
        s = Structure(StructureMesh.sphere(R0, refine=1))
        s.add_membranes(MembraneSection(Material(E, NU, RHO), T_F))
        bag = s.add_airbag("surface", R_gas=RG, T=TG, p_ambient=PA, mode=mode, gamma=1.4)
        s.finalize()
        x0 = s.x.copy()
        nd = 3 * s.n_nodes
        m = s.m.reshape(-1, s.ndn)[:, :3].ravel()
        K = np.zeros((nd, nd))
        eps = 1e-7 * R0
        for j in range(nd):
            col = []
            for sign in (1.0, -1.0):
                x = x0.copy()
                x.reshape(-1)[j] += sign * eps
                f = np.zeros(s.n_nodes * s.ndn)
                bag.refresh(x, f, s.ndn)
                col.append(f.reshape(-1, s.ndn)[:, :3].ravel())
            K[:, j] = -(col[0] - col[1]) / (2 * eps)
        bag.refresh(x0, np.zeros(s.n_nodes * s.ndn), s.ndn)  # back to the start (p = p_amb)
        lam = np.linalg.eigvalsh(K / np.sqrt(np.outer(m, m))).max()
        print(f"{mode}: omega2 {bag.omega2(s.m, s.free, s.ndn):.6e}, finite differences {lam:.6e}")
        assert abs(bag.omega2(s.m, s.free, s.ndn) / lam - 1) < 1e-5
