"""Cantilever beam: static tip deflection, damped explicit settling, natural frequencies
(eigenvalues of K and lumped M, FFT of free vibration) and their convergence order
(validation.md section 4)."""
import numpy as np
import pytest

from structure.analysis import cantilever_omega, cantilever_tip_deflection, spectral_peak
from structure import BeamSection, Structure, StructureMesh, assembly

from structure_helpers import B, L, STEEL, cantilever

P = 10.0  # tip load [N]: tip deflection L/1000 keeps the corotational run linear


def test_hermite_blocks_are_textbook():
    """scikit-fem Hermite + P1 blocks equal the textbook beam matrix (Przemieniecki 1968)."""
    Le, EA, EI = 0.3, 2.0, 5.0
    K, M = assembly.beam2d_local(np.array([Le]), EA, EI, 1.0)
    k = EI / Le ** 3
    ref = np.array([[12, 6 * Le, -12, 6 * Le], [6 * Le, 4 * Le ** 2, -6 * Le, 2 * Le ** 2],
                    [-12, -6 * Le, 12, -6 * Le], [6 * Le, 2 * Le ** 2, -6 * Le, 4 * Le ** 2]]) * k
    ib = [1, 2, 4, 5]
    assert np.allclose(K[0][np.ix_(ib, ib)], ref, rtol=1e-12)
    assert np.allclose(K[0][np.ix_([0, 3], [0, 3])], EA / Le * np.array([[1, -1], [-1, 1]]), rtol=1e-12)
    assert np.isclose(M[0, 1] + M[0, 4], Le) and np.isclose(M[0, 2], Le ** 3 / 78.0)


@pytest.mark.parametrize("dim", [2, 3])
def test_static_tip_deflection(dim):
    s, sec = cantilever(8, dim)
    f = np.zeros(s.n_nodes * s.ndn)
    f[s.ndn * 8 + 1] = P
    u = s.static_solve(f)
    ref = cantilever_tip_deflection(P, L, STEEL.E, sec.Iz if dim == 3 else sec.I)
    err = abs(u[s.ndn * 8 + 1] / ref - 1)
    print(f"static tip deflection error ({dim}D): {err:.2e}")
    assert err < 1e-10  # cubic Hermite beams are exact for a tip load (measured 2e-13)


def test_damped_explicit_run_settles_to_static():
    n = 8
    s0, sec = cantilever(n)
    w1 = cantilever_omega(1, L, STEEL.E, sec.I, STEEL.rho, sec.A)
    s, _ = cantilever(n, load=[0.0, P], damping=2.0 * w1)  # critical for mode 1
    t_end = 12.0 / w1
    while s.t < t_end:
        s.advance()
    ref = cantilever_tip_deflection(P, L, STEEL.E, sec.I)
    err = abs(s.x[n, 1] / ref - 1)
    print(f"explicit settled tip deflection error: {err:.2e} after {s.steps} steps")
    assert err < 1e-2
    assert abs(s.x[n, 0] - L) < 1e-3 * ref  # no spurious axial motion


@pytest.mark.parametrize("dim", [2, 3])
def test_frequencies_from_eigenvalues(dim):
    s, sec = cantilever(16, dim)
    w, _ = s.modes(4)
    I = sec.Iz if dim == 3 else sec.I
    ref = [cantilever_omega(k, L, STEEL.E, I, STEEL.rho, sec.A) for k in (1, 2)]
    if dim == 3:  # square section: each bending mode twice (y and z)
        w = w[::2]
    e1, e2 = abs(w[0] / ref[0] - 1), abs(w[1] / ref[1] - 1)
    print(f"eig freq errors ({dim}D, 16 el): {e1:.2e} {e2:.2e}")
    assert e1 < 1e-2 and e2 < 1e-2


def test_frequencies_from_fft_of_free_vibration():
    """Release with the velocity of modes 1 + 2; FFT of the tip motion."""
    n = 16
    s, sec = cantilever(n)
    w, phi = s.modes(2)
    s.v[:] = phi[:, 0] / abs(phi[3 * n + 1, 0]) * 1e-2 * w[0] + phi[:, 1] / abs(phi[3 * n + 1, 1]) * 1e-2 * w[0]
    ref = [cantilever_omega(k, L, STEEL.E, sec.I, STEEL.rho, sec.A) / (2 * np.pi) for k in (1, 2)]
    dt = s.stable_dt()
    nsteps = int(12.0 / ref[0] / dt)  # 12 periods of mode 1
    every = 10
    y = np.empty(nsteps // every)
    for i in range(y.size * every):
        s.advance(dt)
        if i % every == 0:
            y[i // every] = s.x[n, 1]
    f1 = spectral_peak(y, every * dt, 0.5 * ref[0], 1.5 * ref[0])
    f2 = spectral_peak(y, every * dt, 0.7 * ref[1], 1.3 * ref[1])
    e1, e2 = abs(f1 / ref[0] - 1), abs(f2 / ref[1] - 1)
    print(f"FFT freq errors (16 el): {e1:.2e} {e2:.2e}")
    assert e1 < 1e-2 and e2 < 1e-2
    # the explicit run reproduces the discrete eigenfrequencies (time-step error ~ (w dt)^2)
    assert abs(2 * np.pi * f1 / w[0] - 1) < 2e-3 and abs(2 * np.pi * f2 / w[1] - 1) < 2e-3


def test_frequency_convergence_order():
    """Hermite beams with HRZ lumped mass: frequency error O(h^2)."""
    ns = (4, 8, 16)
    errs = []
    for n in ns:
        s, sec = cantilever(n)
        w, _ = s.modes(2)
        errs.append(abs(w[1] / cantilever_omega(2, L, STEEL.E, sec.I, STEEL.rho, sec.A) - 1))
    order = -np.polyfit(np.log(ns), np.log(errs), 1)[0]
    print(f"mode-2 frequency errors {errs}, order {order:.3f}")
    assert 1.8 < order < 2.2


def test_3d_beam_stress_uses_both_fibre_distances():
    """b != h: My acts over c_z = h/2 (Iy), Mz over c_y = b/2 (Iz)."""
    b, h = 0.01, 0.04
    sec = BeamSection.rectangle(STEEL, b, h)
    s = Structure(StructureMesh.line(1, 1.0, dim=3))
    g = s.add_beams(sec)
    g.fl[:] = 0.0
    g.fl[:, 5] = 100.0  # Mz
    assert np.isclose(g.stress()[0], 100.0 * (b / 2) / sec.Iz, rtol=1e-12)
    g.fl[:] = 0.0
    g.fl[:, 4] = 100.0  # My
    assert np.isclose(g.stress()[0], 100.0 * (h / 2) / sec.Iy, rtol=1e-12)


@pytest.mark.parametrize("dim", [2, 3])
def test_damped_explicit_run_settles_to_the_axial_elongation(dim):
    """An axial tip load on the corotational beam's internal forces (structure/kernels.py):
    the damped explicit run settles at the bar's elongation P L / (E A) and does not bend.
    The other beam tests load it across only (static_solve uses the linear K): halving the
    axial strain of the 2D corotational beam (review mutation) passed them."""
    n = 8
    s0, sec = cantilever(n, dim)
    w1 = cantilever_omega(1, L, STEEL.E, sec.I, STEEL.rho, sec.A)
    Pax = 1.0e4  # elongation 1.2e-4 m, 1e-4 L: linear
    load = [Pax, 0.0] if dim == 2 else [Pax, 0.0, 0.0]
    s, _ = cantilever(n, dim, load=load, damping=2.0 * w1)
    t_end = 12.0 / w1
    while s.t < t_end:
        s.advance()
    ref = Pax * L / (STEEL.E * sec.A)
    err = abs((s.x[n, 0] - L) / ref - 1)
    print(f"explicit settled axial elongation error ({dim}D): {err:.2e} after {s.steps} steps")
    assert err < 1e-5  # measured 9e-8
    assert np.abs(s.x[n, 1:dim]).max() < 1e-6 * ref  # no bending


def test_3d_static_tip_twist_is_saint_venant():
    """A tip torque T on the 3D cantilever twists its tip by T L / (G J). J of the square
    section against Saint-Venant's exact value 0.140577 a^4 (Timoshenko & Goodier, "Theory of
    Elasticity", sec. 109; Roark's formula, sections.py, gives 0.14083 a^4: +0.18 %), and the
    P1 torsion element is exact for a uniform twist. No other test loaded the beam in torsion:
    GJ scaled by 1.1 in assembly.beam3d_local (review mutation) passed every structure test."""
    n, T = 8, 10.0
    s, sec = cantilever(n, 3)
    f = np.zeros(s.n_nodes * s.ndn)
    f[s.ndn * n + 3] = T  # moment about the beam axis x
    u = s.static_solve(f)
    twist = u[s.ndn * n + 3]
    G = STEEL.E / (2.0 * (1.0 + STEEL.nu))
    assert np.isclose(twist, T * L / (G * sec.J), rtol=1e-10)
    ref = T * L / (G * 0.140577 * B ** 4)
    err = abs(twist / ref - 1)
    print(f"tip twist against Saint-Venant: {err:.2e}")
    assert err < 3e-3  # Roark's J: 1.8e-3
    # pure torsion: no bending, no axial motion
    others = np.delete(u[s.ndn * n:s.ndn * n + 6], 3)
    assert np.abs(others).max() < 1e-9 * abs(twist) * L


def test_3d_first_torsion_frequency_of_a_fine_cantilever():
    """40 elements of 25 mm on the 20 x 20 mm cantilever: the torsional nodal inertia
    rho Ip L / 2 is 4 x the HRZ bending value rho A L^3 / 78, so the isotropic rotary inertia
    (beam3d_local: the larger) is the torsional one, and the first torsion mode is the
    shaft's omega = (pi / 2L) sqrt(G J / (rho Ip)), Ip = b^4 / 6, J = 0.140577 b^4
    (Saint-Venant). Taking the bending value only (review mutation: the polar inertia dropped
    from the lumped mass) doubled it and passed every structure test."""
    n = 40
    s, sec = cantilever(n, 3)
    w, phi = s.modes(12)
    ndn = s.ndn
    tw = np.array([np.sum(phi[3::ndn, k] ** 2) / np.sum(phi[:, k] ** 2) for k in range(w.size)])
    k = int(np.argmax(tw))
    assert tw[k] > 0.99  # a pure twist
    G = STEEL.E / (2.0 * (1.0 + STEEL.nu))
    ref = 0.5 * np.pi / L * np.sqrt(G * 0.140577 * B ** 4 / (STEEL.rho * B ** 4 / 6.0))
    err = abs(w[k] / ref - 1)
    print(f"first torsion frequency {w[k]:.1f} rad/s, reference {ref:.1f}: error {err:.2e}")
    assert err < 3e-3
