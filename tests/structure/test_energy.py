"""Energy account: undamped free vibration balance, damping, prescribed motion, CSV."""
import csv
import math

import numpy as np

from structure import Material, ShellSection, Structure, StructureMesh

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
    assert err < 1e-2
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
    assert err < 1e-2


def test_damping_window_dissipates_then_stops(tmp_path):
    s0, sec = cantilever(6)
    s = s0.__class__(s0.mesh)
    from structure import BeamSection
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
