"""Rigid bodies: torque-free asymmetric top, beams attached to rigid-body reference nodes."""
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from structure import BeamSection, Material, RigidBody, Structure, StructureMesh

I_B = np.array([1.0, 2.0, 3.0])
W0 = np.array([0.4, 0.2, 2.0])


def test_torque_free_asymmetric_top_100_revolutions():
    b = RigidBody(3, 5.0, I_B, [0.0, 0.0, 0.0], omega=W0)
    E0, L0 = b.kinetic_energy(), b.angular_momentum().copy()
    T = 2 * np.pi / np.linalg.norm(W0)
    dt = T / 50
    n = 100 * 50
    for _ in range(n):
        b.step(dt)
    eE = abs(b.kinetic_energy() / E0 - 1)
    eL = np.linalg.norm(b.angular_momentum() - L0) / np.linalg.norm(L0)
    print(f"top after 100 revolutions: energy error {eE:.1e}, angular momentum error {eL:.1e}")
    assert eE < 1e-6 and eL < 1e-6
    assert abs(np.linalg.norm(b.q) - 1) < 1e-12
    # and the motion itself: Euler's equations integrated to 1e-12
    I1, I2, I3 = I_B
    rhs = lambda t, w: [(I2 - I3) / I1 * w[1] * w[2], (I3 - I1) / I2 * w[2] * w[0], (I1 - I2) / I3 * w[0] * w[1]]
    ref = solve_ivp(rhs, [0, n * dt], W0, rtol=1e-12, atol=1e-12).y[:, -1]
    assert np.linalg.norm(b.omega_body - ref) / np.linalg.norm(W0) < 1e-4


def test_rigid_body_inertia_tensor_not_diagonal():
    """A full inertia tensor: principal axes found, angular momentum I w conserved."""
    Q = np.linalg.qr(np.random.default_rng(3).standard_normal((3, 3)))[0]
    I = Q @ np.diag(I_B) @ Q.T
    b = RigidBody(3, 1.0, I, [0.0, 0.0, 0.0], omega=[0.3, -1.0, 0.5])
    L0 = I @ np.array([0.3, -1.0, 0.5])
    assert np.allclose(b.angular_momentum(), L0, rtol=1e-12)
    E0 = b.kinetic_energy()
    for _ in range(2000):
        b.step(0.01)
    assert abs(b.kinetic_energy() / E0 - 1) < 1e-7


def test_two_bodies_joined_by_a_beam_conserve_momentum():
    """Frigate pattern: rigid segments whose reference nodes (CG) carry an elastic backbone.
    Only internal forces act: linear and angular momentum stay constant."""
    mat = Material(E=2e9, nu=0.3, rho=1000.0)
    pts = np.array([[0, 0, 0], [1.0, 0, 0], [0, 0.3, 0], [1.0, 0.3, 0], [0, -0.3, 0.2], [1.0, -0.3, 0.2]])
    mesh = StructureMesh(pts, {"line": np.array([[0, 1]])})
    s = Structure(mesh)
    s.add_beams(BeamSection.rectangle(mat, 0.05, 0.05), orientation=[0, 1, 0])
    s.add_rigid_body([2, 4], mass=50.0, inertia=[2.0, 3.0, 4.0], ref_node=0,
                     velocity=[0.0, 0.5, 0.1], omega=[0.0, 0.0, 1.0], name="bow")
    s.add_rigid_body([3, 5], mass=80.0, inertia=[3.0, 3.5, 5.0], ref_node=1,
                     velocity=[0.0, -0.2, 0.0], omega=[0.5, 0.0, 0.0], name="stern")
    s.finalize()
    b1, b2 = s.rigid_bodies

    def momenta():
        P = b1.mass * b1.v + b2.mass * b2.v
        H = sum(np.cross(b.x, b.mass * b.v) + b.angular_momentum() for b in (b1, b2))
        return P, H

    P0, H0 = momenta()
    for _ in range(3000):
        s.advance()
    P1, H1 = momenta()
    assert np.linalg.norm(P1 - P0) < 1e-10 * np.linalg.norm(P0)
    assert np.linalg.norm(H1 - H0) < 1e-3 * np.linalg.norm(H0)  # O(dt) half-step offsets
    # the carried nodes follow the bodies exactly
    Q = b1.rotation()
    assert np.allclose(s.x[b1.nodes], b1.x + b1.r0 @ Q.T, atol=1e-12)
    assert s.energy.last[-1] < 1e-2


def test_2d_rigid_body_falls_under_gravity():
    pts = np.array([[0.0, 0.0], [1.0, 0.0], [0.5, 1.0]])
    s = Structure(StructureMesh(pts, {}))
    s.add_point_mass([0, 1, 2], 2.0, rotary=0.1)
    s.add_rigid_body([0, 1, 2], name="box")
    s.set_gravity([0.0, -9.81])
    s.finalize()
    b = s.rigid_bodies[0]
    assert np.isclose(b.mass, 6.0)
    dt = 1e-3
    for _ in range(1000):
        s.advance(dt)
    assert np.isclose(b.x[1] - 1.0 / 3.0, -0.5 * 9.81 * s.t ** 2, rtol=1e-9)
    assert abs(s.energy.last[-1]) < 1e-6


def test_rigid_body_gravity_uses_the_body_mass_at_its_cg():
    """Gravity on a body is mass * g at its CG: a body with a given mass on massless nodes
    falls at g; a given CG away from the nodes' centroid gets no gravity moment."""
    pts = np.array([[0.0, 0.0], [1.0, 0.0], [0.5, 1.0]])
    s = Structure(StructureMesh(pts, {}))
    s.add_rigid_body([0, 1, 2], mass=10.0, inertia=1.0, cg=[0.5, 0.3], name="box")
    s.set_gravity([0.0, -9.81])
    s.finalize()
    b = s.rigid_bodies[0]
    for _ in range(1000):
        s.advance(1e-3)
    assert np.isclose(b.x[1] - 0.3, -0.5 * 9.81 * s.t ** 2, rtol=1e-9)
    assert abs(s.energy.last[-1]) < 1e-6
    s = Structure(StructureMesh(pts, {}))
    s.add_point_mass([0, 1, 2], 2.0, rotary=0.1)
    s.add_rigid_body([0, 1, 2], cg=[0.0, 0.0], name="box")  # CG not the nodes' centroid
    s.finalize()
    s.set_gravity([0.0, -9.81])  # after finalize: acts on the body too
    b = s.rigid_bodies[0]
    for _ in range(500):
        s.advance(1e-3)
    assert b.angle == 0.0 and b.omega == 0.0
    assert np.isclose(b.x[1], -0.5 * 9.81 * s.t ** 2, rtol=1e-9)


def test_free_beam_with_a_heavier_body_falls_at_g():
    """A free 2D beam whose end node is a rigid body of 10 kg: the centre of gravity of
    beam + body falls at g (the body's own mass feels gravity, its node's not twice)."""
    mat = Material(E=2e9, nu=0.3, rho=1000.0)
    s = Structure(StructureMesh.line(4, 1.0))
    s.add_beams(BeamSection.rectangle(mat, 0.05, 0.05))
    s.add_rigid_body([4], mass=10.0, inertia=0.1, ref_node=4, name="tip")
    s.set_gravity([0.0, -9.81])
    s.finalize()
    b = s.rigid_bodies[0]
    mn = np.where(s.slave, 0.0, s.m_nodal.reshape(-1, 3)[:, 0])
    M = mn.sum() + b.mass
    cg = lambda: ((mn[:, None] * s.x).sum(0) + b.mass * b.x) / M
    y0 = cg()[1]
    for _ in range(400):
        s.advance()
    assert np.isclose(cg()[1] - y0, -0.5 * 9.81 * s.t ** 2, rtol=1e-8)
    assert abs(s.energy.last[-1]) < 1e-3


def test_rigid_body_holding_a_whole_element_group():
    mat = Material(E=2e9, nu=0.3, rho=1000.0)
    s = Structure(StructureMesh.line(4, 1.0))
    sec = BeamSection.rectangle(mat, 0.05, 0.05)
    s.add_beams(sec, conn=np.array([[0, 1], [1, 2]]), name="a")
    s.add_beams(sec, conn=np.array([[2, 3], [3, 4]]), name="b")
    s.add_rigid_body([2, 3, 4], name="tip")
    s.fix(0)
    s.finalize()
    assert [g.name for g in s.groups] == ["a"]
    assert np.isclose(s.rigid_bodies[0].mass, sec.material.rho * sec.A * 0.625)  # b: 0.5 m, half of [1, 2]
    for _ in range(10):
        s.advance()
    assert np.isfinite(s.x).all()


def test_only_rigid_bodies_need_a_finite_dt():
    import math
    import pytest
    from structure import StructureInputError
    s = Structure(StructureMesh(np.array([[0.0, 0.0], [1.0, 0.0]]), {}))
    s.add_point_mass([0, 1], 1.0, rotary=0.1)
    s.add_rigid_body([0, 1])
    s.finalize()
    assert s.stable_dt() == math.inf
    for dt in (None, math.inf, math.nan, 0.0):
        with pytest.raises(StructureInputError, match="'dt' = "):
            s.advance(dt)
    s.advance(1e-3)
    assert np.isfinite(s.x).all()


def test_default_inertia_follows_a_given_mass():
    """With 'mass' given and no 'inertia', the nodes' inertia about the CG is scaled to the
    body's mass; with massless nodes the inertia must be given."""
    import pytest
    from structure import StructureInputError

    pts = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])

    def body(mass):
        s = Structure(StructureMesh(pts, {}))
        s.add_point_mass([0, 1, 2, 3], 0.5)
        s.add_rigid_body([0, 1, 2, 3], mass=mass, name="plate")
        s.finalize()
        return s.rigid_bodies[0]

    # four 0.5 kg corners at sqrt(0.5) m from the centre: I = 2 kg * 0.5 m^2 = 1 kg m^2
    assert np.isclose(body(None).Ib, 1.0)
    assert np.isclose(body(20.0).Ib, 10.0)
    s = Structure(StructureMesh(pts, {}))
    s.add_rigid_body([0, 1, 2, 3], mass=20.0, cg=[0.5, 0.5], name="plate")
    with pytest.raises(StructureInputError, match="'inertia'"):
        s.finalize()


def _spinning_body(dim):
    if dim == 2:
        pts, v, w = np.array([[0.0, 0.0], [1.0, 0.0]]), [1.0, 0.0], [2.0]
    else:
        pts, v, w = np.array([[0.0, 0, 0], [1.0, 0, 0], [0, 0.5, 0], [0, 0, 0.3]]), [1.0, 0.5, 0.0], [2.0, 1.0, -3.0]
    s = Structure(StructureMesh(pts))
    s.add_point_mass(np.arange(len(pts)), 1.0)
    s.add_rigid_body(np.arange(len(pts)), velocity=v, omega=w)
    return s


@pytest.mark.parametrize("dim", [2, 3])
def test_rigid_body_damping_is_dissipated_work(dim):
    """A free spinning body in a mass-damping window loses kinetic energy; that loss is the
    work of its damping force and torque and must enter W_damp (before: W_damp = 0 and
    |balance| / scale = 0.86 in 2D, 0.63 in 3D)."""
    s = _spinning_body(dim)
    s.add_damping("mass", 5.0, t_start=0.05, t_end=0.15)
    s.finalize()
    for _ in range(2000):
        s.advance(1e-4)
    t, ke, ie, we, wd, bal, rel = s.energy.last
    assert ke < 0.5 * s.energy.E0
    assert wd > 0.4 * s.energy.E0
    assert rel < 1e-6


def test_rigid_body_damping_restart_is_exact():
    s = _spinning_body(3)
    s.add_damping("mass", 5.0)
    s.finalize()
    for _ in range(100):
        s.advance(1e-4)
    st = {k: v.copy() for k, v in s.state().items()}
    for _ in range(100):
        s.advance(1e-4)
    s2 = _spinning_body(3)
    s2.add_damping("mass", 5.0)
    s2.finalize()
    s2.load_state(st)
    for _ in range(100):
        s2.advance(1e-4)
    assert s2.energy.last == s.energy.last


def test_rigid_body_fall_with_a_changing_step_is_exact():
    """The body's kick also spans (dt(n-1) + dt(n)) / 2: free fall is exact for any steps."""
    g = 9.81
    s = Structure(StructureMesh(np.array([[0.0, 0.0], [1.0, 0.0]])))
    s.add_point_mass([0, 1], 1.0)
    s.add_rigid_body([0, 1], omega=[1.0])
    s.set_gravity([0.0, -g])
    s.finalize()
    for k in range(100):
        s.advance(2e-3 if k % 3 else 5e-4)
    b = s.rigid_bodies[0]
    assert abs(b.x[1] / (-0.5 * g * s.t ** 2) - 1.0) < 1e-12
    assert abs(b.angle / s.t - 1.0) < 1e-12
    assert abs(s.energy.last[5]) < 1e-4 * s.energy.last[1]


@pytest.mark.parametrize("dim", [2, 3])
def test_a_light_body_on_an_element_node_lowers_the_stable_step(dim):
    """A rigid body lighter than the element's lumped mass at its node (0.01 kg and 1e-8 kg m^2
    on a steel cantilever tip whose node carries 0.157 kg and 4.0e-5 kg m^2): run at the
    reported stable step it went unstable within 123 (2D) / 8 (3D) steps; the bound now
    counts the body's masses (sqrt(4.0e-5 / 1e-8) = 63 x shorter) and stays bounded. A body
    heavier than the node leaves the step as it was."""
    sec = BeamSection.rectangle(Material(E=210e9, nu=0.3, rho=7850.0), 0.02, 0.02)

    def tip(mass, inertia):
        s = Structure(StructureMesh.line(10, 1.0, dim=dim))
        s.add_beams(sec)
        s.fix("start")
        if mass is not None:
            s.add_rigid_body([], mass=mass, inertia=inertia if dim == 2 else [inertia] * 3, ref_node=10,
                             name="tip")
        s.finalize(0.9)
        return s
    bare = tip(None, None).stable_dt()
    assert tip(1.0, 1e-3).stable_dt() == bare
    s = tip(0.01, 1e-8)
    assert s.stable_dt() < bare / 50
    s.v.reshape(-1, s.ndn)[5, 1] = 0.01
    for _ in range(20000):
        s.advance()
    assert np.abs(s.x - s.X0).max() < 1e-4


@pytest.mark.parametrize("dim", [2, 3])
def test_off_centre_nodal_load_spins_the_body_by_r_cross_f(dim):
    """A force F on a body node at r from the CG: dL/dt = r x F and dv/dt = F / m (Euler's
    laws). Over a short run (rotation 1e-5 rad, so r barely turns) L = (r x F) t. The other
    rigid-body tests load bodies at the CG, by gravity or through a beam: the torque summed as
    F x r (sign flipped, review mutation) passed them all but an airbag stability test."""
    m, I3 = 4.0, 2.0
    if dim == 3:
        pts = np.array([[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
        inertia = np.diag([1.0, 1.5, I3])
        F = [0.0, 1.0, 0.0]
    else:
        pts = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0]])
        inertia = I3
        F = [0.0, 1.0]
    s = Structure(StructureMesh(pts, {}))
    s.add_rigid_body(list(range(len(pts))), mass=m, inertia=inertia, cg=[0.0] * dim, name="box")
    s.add_load([0], F)  # r = (1, 0, 0), r x F = (0, 0, 1)
    s.finalize()
    b = s.rigid_bodies[0]
    dt = 1e-4
    for _ in range(100):
        s.advance(dt)
    t = s.t - 0.5 * dt  # leap-frog: the velocities are at t(n+1/2) (half kick first)
    if dim == 3:
        assert np.allclose(b.L, [0.0, 0.0, t], rtol=0.0, atol=1e-4 * t)
        assert np.allclose(b.v, [0.0, t / m, 0.0], rtol=0.0, atol=1e-9 * t)
    else:
        assert np.isclose(b.omega, t / I3, rtol=1e-4)
        assert np.allclose(b.v, [0.0, t / m], rtol=0.0, atol=1e-9 * t)
