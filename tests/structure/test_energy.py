"""Energy account: undamped free vibration balance, damping, prescribed motion, CSV."""
import csv
import math

import numpy as np
import pytest

from structure import BeamSection, MembraneSection, ShellSection, Structure, StructureMesh

from structure_helpers import STEEL, cantilever


def test_undamped_free_vibration_energy_balance_beam():
    s, _ = cantilever(10)
    w, phi = s.modes(2)
    s.v[:] = (phi[:, 0] + phi[:, 1]) / np.abs(phi).max() * 0.05
    for _ in range(1000):
        s.advance()
    e = s.energy.array()
    err = np.abs(e["balance"]).max() / (e["kinetic"] + e["internal"]).max()
    print(f"beam energy balance error over 1000 steps: {err:.1e}")
    assert err < 1e-8  # measured 5e-12: central differences conserve the discrete energy
    assert e["internal"].max() > 0.3 * e["kinetic"][0]  # the energy really changes form


def test_undamped_free_vibration_energy_balance_shell():
    s = Structure(StructureMesh.rectangle(4, 4, 1.0, 1.0))
    s.add_shells(ShellSection(STEEL, 0.01))
    s.fix("edge", ["uz"])
    s.fix("x0", ["ux", "uy"])
    s.fix("y0", ["ux", "uy"])
    s.finalize()
    rng = np.random.default_rng(0)
    s.v[:] = 0.01 * rng.standard_normal(s.v.size) * (s.free > 0)
    for _ in range(1000):
        s.advance()
    e = s.energy.array()
    err = np.abs(e["balance"]).max() / (e["kinetic"] + e["internal"]).max()
    print(f"shell energy balance error over 1000 steps: {err:.1e}")
    assert err < 1e-4  # measured 1.6e-6 (corotational shells: the rotation update is not exact)


def test_damping_window_dissipates_then_stops(tmp_path):
    s0, sec = cantilever(6)
    s = s0.__class__(s0.mesh)
    s.add_beams(sec)
    s.fix("start")
    s.add_damping("mass", 50.0, t_start=0.0, t_end=0.02)
    s.add_rayleigh_damping(0.0, 1e-6, t_start=0.0, t_end=0.02)
    s.finalize()
    s.v.reshape(-1, 3)[:, 1] = np.linspace(0, 0.1, s.n_nodes)
    while s.t < 0.04:
        s.advance()
    e = s.energy.array()
    after = e["t"] > 0.021
    assert e["damping_work"][-1] > 0.1 * e["kinetic"][0]
    assert np.ptp(e["damping_work"][after]) < 1e-12 * e["damping_work"][-1] + 1e-300  # window closed
    assert np.abs(e["balance"]).max() < 1e-2 * e["kinetic"][0]
    path = tmp_path / "energy.csv"
    s.energy.write_csv(path)
    rows = list(csv.reader(open(path)))
    assert rows[0] == list(s.energy.columns) and len(rows) == s.steps + 1


def test_prescribed_displacement_work_enters_balance():
    """Base of the cantilever moved sideways u(t) = a sin(w t): the reaction work of the
    prescribed DOFs is the external work; nodes follow the prescription exactly."""
    s0, sec = cantilever(6)
    s = s0.__class__(s0.mesh)
    s.add_beams(sec)
    s.fix("start", ["ux", "rz"])
    a, om = 1e-3, 60.0
    s.prescribe("start", ["uy"], lambda t: a * math.sin(om * t))
    s.finalize()
    while s.t < 0.1:
        s.advance()
    assert abs(s.x[0, 1] - a * math.sin(om * s.t)) < 1e-12
    e = s.energy.array()
    assert np.abs(e["external_work"]).max() > 0
    err = np.abs(e["balance"]).max() / max((e["kinetic"] + e["internal"]).max(), 1e-300)
    assert err < 1e-2


def test_restart_state_roundtrip():
    s, _ = cantilever(5, load=[0.0, 5.0])
    for _ in range(50):
        s.advance()
    st = {k: v.copy() for k, v in s.state().items()}
    for _ in range(30):
        s.advance()
    x_ref = s.x.copy()
    s2, _ = cantilever(5, load=[0.0, 5.0])
    s2.load_state(st)
    for _ in range(30):
        s2.advance()
    assert np.array_equal(s2.x, x_ref)


def test_nodal_damping_on_a_node_set_only():
    """Mass-proportional damping on the tip node alone still dissipates the vibration;
    other nodes get no damping coefficient."""
    s0, sec = cantilever(6)
    s = s0.__class__(s0.mesh)
    s.add_beams(sec)
    s.fix("start")
    s.add_damping("mass", 200.0, nodes="end")
    s.finalize()
    s.v.reshape(-1, 3)[:, 1] = np.linspace(0, 0.1, s.n_nodes)
    s.advance()
    assert np.all(s.alpha.reshape(-1, 3)[:-1] == 0) and np.all(s.alpha.reshape(-1, 3)[-1] == 200.0)
    while s.t < 0.5:
        s.advance()
    e = s.energy.array()
    assert e["kinetic"][-1] + e["internal"][-1] < 0.05 * e["kinetic"][0]
    assert np.abs(e["balance"]).max() < 1e-2 * e["kinetic"][0]


def test_overlapping_stiffness_windows_stay_stable():
    """Two overlapping stiffness-damping windows add up (beta = 2 / omega_max): dt is sized
    from their sum, not the largest one alone (the latter diverged after ~65 steps)."""
    s0, sec = cantilever(10)
    w = float(s0._omega_e.max())
    s = Structure(s0.mesh)
    s.add_beams(sec)
    s.fix("start")
    s.add_damping("stiffness", 1.0 / w)
    s.add_damping("stiffness", 1.0 / w, t_end=1.0)
    s.finalize()
    s.v.reshape(-1, 3)[:, 1] = np.linspace(0, 0.1, s.n_nodes)
    e0 = 0.5 * s.m_ke @ s.v ** 2
    for _ in range(2000):
        s.advance()
    assert s.t < 1.0 and np.isfinite(s.v).all()
    assert np.abs(s.v).max() < 0.2
    e = s.energy.array()
    assert e["kinetic"][-1] + e["internal"][-1] <= e0
    assert np.isclose(s._beta_max(), 2.0 / w)
    # windows that do not overlap do not add: the largest sum at one time counts
    s.add_damping("stiffness", 1.5 / w, t_start=1.0, t_end=3.0)
    s.add_damping("stiffness", 0.5 / w, t_start=3.0)
    assert np.isclose(s._beta_max(), 2.5 / w)


def test_restart_keeps_the_energy_balance():
    """After load_state the balance goes on from the same E0: it equals the uninterrupted run's."""
    s, _ = cantilever(5, load=[0.0, 5.0])
    s.v.reshape(-1, 3)[:, 1] = np.linspace(0, 0.1, s.n_nodes)
    for _ in range(50):
        s.advance()
    st = {k: v.copy() for k, v in s.state().items()}
    for _ in range(300):
        s.advance()
    s2, _ = cantilever(5, load=[0.0, 5.0])
    s2.load_state(st)
    for _ in range(300):
        s2.advance()
    assert np.allclose(s2.energy.last, s.energy.last, rtol=1e-12, atol=0.0)
    assert s2.energy.last[-1] < 1e-5
    s3, _ = cantilever(5, load=[0.0, 5.0])
    s3.load_state(st)  # the last row is restored too (gauges before the first step)
    assert s3.sample()["kinetic"] == st["energy"][3]


def test_energy_history_is_bounded():
    """The history decimates (every other row dropped, stride doubled) when full; the rows
    kept are the steps that are multiples of the stride; ``last`` is always the latest."""
    from structure import EnergyAccount
    acc = EnergyAccount(max_rows=8)
    for k in range(100):
        acc.record(k, 0.1 * k, 1.0, 0.0, 0.0, 0.0)
        assert acc.n <= 8 and acc.last[0] == 0.1 * k
    t = acc.array()["t"]
    assert acc.every == 16 and np.allclose(t, 0.1 * np.arange(0, 100, 16))
    assert Structure(StructureMesh.line(2, 1.0)).energy.max_rows <= 100000


def test_changing_step_size_keeps_free_fall_exact():
    """The kick spans t(n+1/2) - t(n-1/2) = (dt(n-1) + dt(n)) / 2 (Belytschko et al., box
    6.1): under a constant force the leap-frog is then exact for any step sequence,
    y = -g t^2 / 2, v(n+1/2) = -g t(n+1/2). (The kick over dt(n) alone was 0.75 % off here.)"""
    g = 9.81
    s = Structure(StructureMesh(np.array([[0.0, 0.0]])))
    s.add_point_mass([0], 2.0)
    s.set_gravity([0.0, -g])
    s.finalize()
    dts = [1e-3, 3e-3] * 50
    for dt in dts:
        s.advance(dt)
    t = s.t
    assert abs(s.x[0, 1] / (-0.5 * g * t * t) - 1.0) < 1e-12
    assert abs(s.v[1] / (-g * (t - 0.5 * dts[-1])) - 1.0) < 1e-12
    # KE at t(n) from the velocities interpolated in time: the balance keeps only the
    # leap-frog's O(h^2) offset m g^2 h^2 / 8 = 9.6e-5 J (the product m v- v+ / 2 gave 1.9e-2 J)
    h = 0.5 * (dts[-1] + dts[-2])
    assert abs(s.energy.last[5]) < 1.05 * 2.0 * g * g * h * h / 8.0


def test_damping_on_a_prescribed_dof_is_not_counted_as_dissipated():
    """A mass-damping window on a node whose velocity is prescribed: the prescription (its
    reaction) overrides the damping there, so nothing may enter W_damp and the balance must
    hold. Before the fix W_damp grew by alpha m v^2 t and |balance| / scale was 0.94."""
    s = Structure(StructureMesh.line(4, 1.0))
    s.add_beams(BeamSection.rectangle(STEEL, 0.02, 0.02))
    s.prescribe("start", "ux", lambda t: 0.1, kind="velocity")
    s.add_damping("mass", 100.0, nodes="start")
    s.finalize()
    dt = s.stable_dt()
    for _ in range(2000):
        s.advance(dt)
    t, ke, ie, we, wd, bal, rel = s.energy.last
    assert we > 0.03 and ke > 0.02  # the beam was dragged along
    assert wd == 0.0
    assert rel < 1e-8


def test_damping_of_a_prescribed_dof_beside_free_dofs():
    """Mass damping everywhere, one end clamped, the other driven at constant speed: the
    free nodes' damping is dissipated, the driven node's is not; the balance closes."""
    s = Structure(StructureMesh.line(10, 1.0))
    s.add_beams(BeamSection.rectangle(STEEL, 0.02, 0.02))
    s.fix("start")
    s.prescribe("end", "uy", lambda t: 0.1, kind="velocity")
    s.add_damping("mass", 50.0)
    s.finalize()
    dt = s.stable_dt()
    for _ in range(3000):
        s.advance(dt)
    t, ke, ie, we, wd, bal, rel = s.energy.last
    assert wd > 0.0
    assert abs(bal) < 1e-4 * wd  # was 0.6 * wd: alpha m v^2 t of the driven node


def _spinning(kind, beta, w):
    """A free structure spinning rigidly at w [rad/s] about an axis through its centre, with
    stiffness-proportional damping beta; returns it and its angular momentum function."""
    if kind == "beam2d":
        s = Structure(StructureMesh.line(10, 1.0))
        s.add_beams(BeamSection.rectangle(STEEL, 0.02, 0.02))
    elif kind == "beam3d":
        s = Structure(StructureMesh.line(10, 1.0, dim=3, direction=[1.0, 0.3, -0.2]))
        s.add_beams(BeamSection.rectangle(STEEL, 0.02, 0.03))
    elif kind == "shell":
        s = Structure(StructureMesh.rectangle(4, 3, 1.0, 0.7))
        s.add_shells(ShellSection(STEEL, 0.01))
    else:
        s = Structure(StructureMesh.rectangle(4, 3, 1.0, 0.7))
        s.add_membranes(MembraneSection(STEEL, 1e-3))
    s.add_damping("stiffness", beta)
    s.finalize()
    r = s.X0 - s.X0.mean(axis=0)
    if s.dim == 2:
        V = s.v.reshape(-1, 3)
        V[:, 0], V[:, 1], V[:, 2] = -w * r[:, 1], w * r[:, 0], w

        def H():
            V, m, x = s.v.reshape(-1, 3), s.m_ke.reshape(-1, 3), s.x
            return np.array([(m[:, 0] * (x[:, 0] * V[:, 1] - x[:, 1] * V[:, 0]) + m[:, 2] * V[:, 2]).sum()])
    else:
        W = w * np.array([1.0, 2.0, 0.5]) / np.linalg.norm([1.0, 2.0, 0.5])
        V = s.v.reshape(-1, 6)
        V[:, :3] = np.cross(W, r)
        V[:, 3:] = W if kind != "membrane" else 0.0

        def H():
            V, m = s.v.reshape(-1, 6), s.m_ke.reshape(-1, 6)
            return (np.cross(s.x, m[:, :3] * V[:, :3]) + m[:, 3:] * V[:, 3:]).sum(axis=0)
    return s, H


@pytest.mark.parametrize("kind", ["beam2d", "beam3d", "shell", "membrane"])
def test_stiffness_damping_does_not_brake_a_rigid_spin(kind):
    """C = beta K damps the deformation rate only: a free structure spinning rigidly keeps its
    angular momentum (internal forces exert no net torque) and nearly all its kinetic energy
    (only its centrifugal stretch transient is damped). The damping was the rate of the
    global f_int, which also holds the rotation of the centrifugally stressed elements: in
    0.1 s at beta 1e-3, 30 rad/s each lost 5-8 % of its angular momentum and 10-15 % of its
    kinetic energy (|H - H0| / |H0| now below 1e-7)."""
    s, H = _spinning(kind, 1e-3, 30.0)
    H0 = H()
    ke0 = 0.5 * s.m_ke @ s.v ** 2
    while s.t < 0.1:
        s.advance()
    dH = np.linalg.norm(H() - H0) / np.linalg.norm(H0)
    ke = s.energy.last[1]
    print(f"{kind}: spinning 0.1 s with beta 1e-3: |H - H0| / |H0| = {dH:.1e}, KE / KE0 = {ke / ke0:.6f}")
    assert dH < 1e-6
    assert ke > 0.999 * ke0
    e = s.energy.array()
    assert np.abs(e["balance"]).max() < 1e-4 * ke0
