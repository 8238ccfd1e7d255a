"""Thin ring (the 2D aluminium cylinder of the water-entry scene): in-plane modes n = 2, 3."""
import numpy as np

from structure import BeamSection, Material, Structure, StructureMesh
from structure.analysis import ring_omega

D, T_WALL, H_EL = 0.306, 0.003, 4.1e-3
AL = Material(E=75e9, nu=0.34, rho=2700.0)


def ring(h=H_EL, rotary_scale=1.0):
    R = 0.5 * (D - T_WALL)
    n = int(round(2 * np.pi * R / h))
    sec = BeamSection.rectangle(AL, 1.0, T_WALL, plane_strain=True, rotary_scale=rotary_scale)
    s = Structure(StructureMesh.ring(n, R))
    s.add_beams(sec)
    return s.finalize(), sec, R


def test_ring_modes_n2_n3():
    s, sec, R = ring()
    w, _ = s.modes(8)
    assert np.all(w[:3] < 1e-3 * w[3])  # three rigid modes
    e2 = abs(w[3:5] / ring_omega(2, R, sec.E_eff, sec.I, AL.rho, sec.A) - 1).max()
    e3 = abs(w[5:7] / ring_omega(3, R, sec.E_eff, sec.I, AL.rho, sec.A) - 1).max()
    print(f"ring mode errors n=2: {e2:.2e}, n=3: {e3:.2e}; stable dt {s.stable_dt():.4e} s "
          f"at {2 * np.pi * R / s.groups[0].conn.shape[0] * 1e3:.3f} mm")
    assert e2 < 1e-3 and e3 < 1e-3  # measured 7.0e-5 / 2.7e-5


def test_ring_stable_dt_is_bounded_by_assembled_frequency():
    """The element bound: safety * 2 / max_e(omega_e) <= safety * 2 / omega_max(K, M)."""
    s, sec, R = ring(h=2 * H_EL)
    import scipy.sparse as sp
    import scipy.sparse.linalg as spla
    m = s.mass_vector()
    A = sp.diags(1 / np.sqrt(m)) @ s.stiffness_matrix() @ sp.diags(1 / np.sqrt(m))
    lam_max = spla.eigsh(A, k=1, which="LA", tol=1e-10)[0][0]
    dt_global = s.safety * 2.0 / np.sqrt(lam_max)
    assert s.stable_dt() <= dt_global * (1 + 1e-9)
    assert s.stable_dt() > 0.5 * dt_global  # and not needlessly small


def test_rotary_inertia_scaling_lifts_dt_to_the_axial_limit():
    s1, sec, R = ring()
    s16, _, _ = ring(rotary_scale=16.0)
    c = np.sqrt(sec.E_eff / AL.rho)
    l = 2 * np.pi * R / s1.groups[0].conn.shape[0]
    dt_axial = s16.safety * l / c  # 2 / omega of a bar element with lumped mass
    print(f"ring stable dt at 4.1 mm: {s1.stable_dt():.4e} s; with rotary_scale 16: {s16.stable_dt():.4e} s "
          f"(axial limit {dt_axial:.4e} s)")
    assert s16.stable_dt() > 2.0 * s1.stable_dt()
    assert abs(s16.stable_dt() / dt_axial - 1) < 1e-2
    w, _ = s16.modes(7)
    assert abs(w[3] / ring_omega(2, R, sec.E_eff, sec.I, AL.rho, sec.A) - 1) < 2e-3
    assert abs(w[5] / ring_omega(3, R, sec.E_eff, sec.I, AL.rho, sec.A) - 1) < 2e-3


def test_modes_of_a_fine_ring_are_found_fast_and_right():
    """At 4,096 elements (the ring scene's largest; 0.23 mm) the shift-invert Lanczos of
    Structure.modes finds the three rigid modes at 0 and the n = 2 pair within 1e-5 of each
    other in well under a second. With its shift at 1e-6 of the mean diagonal (which grows
    with the stiffest, shortest elements: 9e17 here) the pair sat only 3.6e-7 of the shift from
    the rigid modes after the shift-invert: 13,000 iterations, 30-90 s, the rigid modes at
    2 rad/s and the pair split by 1.6e-5; with 1e-9 of it, 0.4 s."""
    import time
    s, sec, R = ring(h=np.pi * (D - T_WALL) / 4096)
    t0 = time.perf_counter()
    w, _ = s.modes(7)
    took = time.perf_counter() - t0
    w2 = ring_omega(2, R, sec.E_eff, sec.I, AL.rho, sec.A)
    assert np.all(w[:3] < 1e-4 * w2)
    assert abs(w[4] / w[3] - 1) < 1e-5
    assert abs(w[3] / w2 - 1) < 1e-4 and abs(w[4] / w2 - 1) < 1e-4
    assert took < 10.0


def test_modes_are_the_same_numbers_every_call():
    """ARPACK's own random start vector made the ring's degenerate n = 3 pair differ by ~1e-8
    from run to run (and between the ranks of an mpiexec run); the start vector has a fixed
    seed now."""
    from structure import BeamSection, Material, Structure, StructureMesh
    s = Structure(StructureMesh.ring(58, 0.15))
    s.add_beams(BeamSection.rectangle(Material(75e9, 0.33, 2700.0), 1.0, 0.01, plane_strain=True))
    s.finalize()
    w1, phi1 = s.modes(8)
    w2, phi2 = s.modes(8)
    assert np.array_equal(w1, w2) and np.array_equal(phi1, phi2)
