"""Coupled driver tests: conservation at the interface, sub-cycling convergence, the
in-memory and MPI transports giving the same trajectories, the participant call order."""
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from cases.scenes.plate_hydrostatic import PlateHydrostatic

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
MPIEXEC = os.path.join(ROOT, ".venv", "bin", "mpiexec")


def plate(**over):
    sc = PlateHydrostatic()
    cfg = sc.resolve(dict({"dx": 0.1, "Hw": 1.0, "n_elements": 6, "rotary_scale": 100.0, "zeta": 0.0}, **over))
    return sc.build(cfg)


def test_interface_force_balance_and_no_crossing():
    m = plate()
    for _ in range(30):
        m.step()
        assert m.c.net_force_error() < 1e-13      # particle forces + nodal reactions = 0
    # the nodal forces the structure received are the ones the fluid sent
    assert np.array_equal(m.c.ps.read_data("Force"), m.c.F.f_nodes)
    assert m.c.contact.crossings == 0
    assert m.c.contact.stats[0] > 0


def mid_deflection_at(T, **over):
    m = plate(**over)
    k = int(np.searchsorted(m.c.nodes, 3))
    ts, ws = [0.0], [float(m.c.interface_positions()[k, 1])]
    while m.c.t < T:
        m.step()
        ts.append(m.c.t)
        ws.append(float(m.c.interface_positions()[k, 1]))
    return float(np.interp(T, ts, ws)), m


def test_subcycling_converges_to_no_subcycling():
    """w_mid(T) with k structure steps per coupled step tends to the k = 1 result.

    Measured |w(k) - w(1)| / |w(1)| for k = 32, 16, 8, 4, 2: 0.063, 0.0126, 0.0094, 0.0050,
    0.0019 (since the springs' far ends move with the particles, 2026-12-25; before, with
    them held where the particles were at the window's start, k = 4 gave 0.0013 and k = 16
    13.8 x that, while a body that moved with its water lost a third of the impulse the
    water gave: test_subcycled_interface_nearly_conserves_momentum)."""
    T = 0.004
    w1, m1 = mid_deflection_at(T, subcycle=False)
    sdt = m1.c.structure.stable_dt()
    errs = []
    for k in (8, 4, 2):
        wk, mk = mid_deflection_at(T, dt_max=k * sdt * (1 - 1e-9))
        # k structure steps of its own stable dt, one more where the contact springs
        # lower the sub-step (coupling/coupled.py)
        assert mk.c.S.substeps in (k, k + 1)
        errs.append(abs(wk - w1))
    print("sub-cycling |w(k) - w(1)| / |w(1)|:", [e / abs(w1) for e in errs], "w1", w1)
    # the plate has moved a good part of its static deflection (-6.86e-5 m; measured w1 -3.1e-5)
    assert abs(w1) > 0.1 * 6.86e-5
    # converging at first order (measured 1.9 x and 2.6 x smaller for 2 x fewer sub-steps)
    assert errs[1] < 0.6 * errs[0] and errs[2] < 0.5 * errs[1]
    assert errs[2] < 0.004 * abs(w1)           # measured 0.0019


def run_traj(tmp_path, n, steps=40, *extra):
    out = str(tmp_path / f"traj{n}{''.join(extra)}.npz")
    env = dict(os.environ, PYTHONPATH=ROOT, NUMBA_NUM_THREADS="1", OMP_WAIT_POLICY="PASSIVE")
    cmd = [sys.executable, os.path.join(ROOT, "tests", "coupling", "mpi_trajectory.py"), out, str(steps), *extra]
    if n > 1:
        cmd = [MPIEXEC, "-n", str(n)] + cmd
    subprocess.run(cmd, check=True, env=env, cwd=ROOT, timeout=120)
    with np.load(out) as f:
        return {k: f[k] for k in f.files}


@pytest.fixture(scope="module")
def trajectories(tmp_path_factory):
    """The small coupled scene in one process (in-memory), on 2 ranks (one fluid rank), on
    3 ranks (two fluid ranks: the fluid decomposed) and on 3 ranks with the fluid replicated
    (key "3r")."""
    if not os.path.exists(MPIEXEC):
        pytest.skip("no mpiexec")
    tmp = tmp_path_factory.mktemp("traj")
    out = {n: run_traj(tmp, n) for n in (1, 2, 3)}
    out["3r"] = run_traj(tmp, 3, 40, "replicated")
    return out


@pytest.mark.mpi
def test_mpi_transport_matches_in_memory(trajectories):
    ref = trajectories[1]
    assert int(ref["ranks"]) == 1
    for n in (2, 3, "3r"):
        r = trajectories[n]
        assert int(r["ranks"]) == (3 if n == "3r" else n)
        assert np.array_equal(r["gid"], ref["gid"])          # every particle once
        dn = np.abs(r["nodes"] - ref["nodes"]).max()
        dxp = np.abs(r["x"] - ref["x"]).max()
        dvp = np.abs(r["v"] - ref["v"]).max()
        print(f"-n {n}: max |node difference| {dn:.3e} m, max |particle difference| {dxp:.3e} m, "
              f"{dvp:.3e} m/s")
        assert dn <= 1e-12 and dxp <= 1e-12 and dvp <= 1e-10
        assert float(r["t"]) == pytest.approx(float(ref["t"]), rel=1e-14)
        assert int(r["n_particles"]) == int(ref["n_particles"])
        assert float(r["e_fluid_kinetic"]) == pytest.approx(float(ref["e_fluid_kinetic"]), rel=1e-9)
    assert np.abs(ref["nodes"][-1] - ref["nodes"][0]).max() > 1e-9  # something moved
    assert not bool(trajectories[2]["decomposed"]) and bool(trajectories[3]["decomposed"])
    assert not bool(trajectories["3r"]["decomposed"])


@pytest.mark.mpi
def test_decomposed_fluid_counts_each_contact_once(trajectories):
    """-n 3: two fluid ranks own halves of the water over the plate (the plate's faces span
    both subdomains, each rank has halo copies of the other's particles). The contact of the
    owned rows of both ranks = the serial contact over all particles: the same acceleration
    on every particle (by gid), the same number of contacts, the same nodal force sum."""
    for n in (1, 3, "3r"):
        r = trajectories[n]
        assert np.array_equal(r["c_gid"], r["c_gid_serial"])   # each particle on one rank once
        assert np.array_equal(r["c_ac"], r["c_ac_serial"])     # per particle: the same terms
        assert int(r["c_contacts"]) == int(r["c_contacts_serial"]) > 0
        scale = np.abs(r["c_f_serial"]).max()
        df = np.abs(r["c_f"] - r["c_f_serial"]).max()
        print(f"-n {n}: contacts {int(r['c_contacts'])}, per rank {r['c_contacts_rank'].tolist()}, "
              f"|nodal force sum - serial| {df:.2e} N of {scale:.2e} N")
        assert df <= 1e-12 * scale
    r3 = trajectories[3]
    assert int(r3["fluid_ranks"]) == 2 and (r3["c_contacts_rank"] > 0).all()  # the cut crosses the plate
    assert int(r3["c_n_halo"]) > 0


@pytest.mark.mpi
def test_fluid_instability_stops_every_rank(tmp_path):
    """-n 3: the fluid ranks raise StabilityError together at step 5; the structure rank gets
    the failure flag with the forces it waits for and stops too (no hang); status unstable."""
    if not os.path.exists(MPIEXEC):
        pytest.skip("no mpiexec")
    env = dict(os.environ, PYTHONPATH=ROOT, NUMBA_NUM_THREADS="1", OMP_WAIT_POLICY="PASSIVE")
    out = tmp_path / "fail"
    r = subprocess.run([MPIEXEC, "-n", "3", sys.executable, os.path.join(ROOT, "tests", "coupling", "mpi_failure.py"),
                        str(out)], env=env, cwd=ROOT, capture_output=True, text=True, timeout=90)
    assert r.returncode == 0, r.stderr[-3000:]
    lines = [(tmp_path / f"fail.rank{k}.txt").read_text() for k in range(3)]
    assert all(ln.startswith("stopped:") for ln in lines), lines
    assert "injected instability" in lines[0] and "the fluid ranks stopped" in lines[2]
    import json
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "unstable" and "injected instability" in summary["message"]
    assert (out / "last_good.npz").exists()


def test_coupled_refuses_mismatched_sides_before_any_exchange():
    """An unfinalized structure (AttributeError 'm_nodal'), a 3D structure beside a 2D fluid
    (ZeroDivisionError in the contact), a contact given as a dict and two_sided='yes' (taken as
    true): each refused by name before anything is built."""
    from types import SimpleNamespace

    from coupling.coupled import Coupled
    from structure import BeamSection, Material, Structure, StructureMesh
    fluid = SimpleNamespace(cfg=SimpleNamespace(dim=2))

    def beam(dim=2, finalize=True):
        s = Structure(StructureMesh.line(4, 1.0, dim=dim))
        s.add_beams(BeamSection.rectangle(Material(210e9, 0.3, 7850.0), 0.02, 0.02))
        s.fix("start")
        if finalize:
            s.finalize()
        return s
    with pytest.raises(ValueError, match="'structure' is not finalized"):
        Coupled(fluid, beam(finalize=False), "all")
    with pytest.raises(ValueError, match="'structure' is 3D and the fluid 2D"):
        Coupled(fluid, beam(dim=3), "all")
    with pytest.raises(ValueError, match="'contact' = {'speed': 1}"):
        Coupled(fluid, beam(), "all", contact={"speed": 1})
    with pytest.raises(ValueError, match="'two_sided' = 'yes'"):
        Coupled(fluid, beam(), "all", two_sided="yes")


def blob_on_free_beam(subcycle):
    """A 0.4 x 0.2 m water blob (80 kg/m) at 1 m/s down onto a free aluminium-density beam
    (27 kg/m, E = 0.7 GPa, 20 elements), no gravity, no walls: the total momentum is the
    blob's at the start, 80 N s/m down, and nothing outside changes it."""
    from cases.fluid_model import new_particles
    from coupling.contact import ContactConfig
    from coupling.coupled import Coupled
    from fluid.geometry import lattice
    from fluid.solver import FluidConfig, FluidSolver
    from structure import BeamSection, Material, Structure, StructureMesh
    dx = 0.02
    fc = FluidConfig(dim=2, dx=dx, c0=20.0, g=0.0, alpha=0.05, delta=0.1)
    P = new_particles(lattice((0.3, 0.011), (0.7, 0.22), dx, 2, fluid=fc), np.zeros((0, 3)))
    n = P.n_local
    P.rho[:n], P.m[:n], P.v[:n, 1] = 1000.0, 1000.0 * dx * dx, -1.0
    fc.domain = ((-5, -5, -1), (5, 5, 1))
    base = StructureMesh.line(20, 1.0)
    conn = base.cells["line"]
    mesh = StructureMesh(base.points, {"line": conn}, dict(base.node_sets), {"wet": conn[:, ::-1].copy()})
    s = Structure(mesh, name="beam")
    s.add_beams(BeamSection.rectangle(Material(7e8, 0.3, 2700.0), 1.0, 0.01, plane_strain=True))
    s.set_gravity([0.0, 0.0])
    s.finalize()
    c = Coupled(FluidSolver(fc, P), s, "wet", contact=ContactConfig(damping=0.0), subcycle=subcycle)
    mn = s.m_nodal.reshape(-1, s.ndn)[:, :2]

    def momentum():
        Q = c.fluid_solver.P
        k = Q.n_local
        return float((Q.m[:k] * Q.v[:k, 1]).sum()), float((mn[:, 1] * s.v.reshape(-1, s.ndn)[:, 1]).sum())
    return c, momentum


def test_without_subcycling_the_interface_conserves_momentum():
    """Every structure step a coupled step (the scenes' default where the structure moves
    freely): the structure receives exactly the impulse the fluid gives (the k = 1 scheme of
    the module docstring of coupling/coupled.py)."""
    c, momentum = blob_on_free_beam(subcycle=False)
    p0 = sum(momentum())
    while c.t < 0.03:
        c.step()
    pf, ps = momentum()
    assert c.S.substeps == 1 and ps < -2.0          # the beam took up a tenth of the blob's
    assert abs(pf + ps - p0) < 1e-12 * abs(p0)


def test_subcycled_interface_nearly_conserves_momentum():
    """Sub-cycled, the linearised contact force with the springs' far ends moving with the
    particles (coupling/coupled.py): the beam receives 15.55 N s/m while the blob lost 15.32 by
    t = 0.03 s (1.5 %; 0.11 % at a quarter of the step). With the far ends held where the
    particles were at the window's start it received 13.2 of the 19.6 the blob lost."""
    errs = []
    for dt_max in (math.inf, 2e-4):
        c, momentum = blob_on_free_beam(subcycle=True)
        c.dt_max = dt_max
        c.dt = c._estimate_dt()
        p0 = sum(momentum())
        while c.t < 0.03:
            c.step()
        pf, ps = momentum()
        assert c.S.substeps > 1 and ps < -14.0
        errs.append(abs(pf + ps - p0) / abs(ps))
    assert errs[0] < 0.03 and errs[1] < 0.003


@pytest.mark.xfail(strict=True, reason="open: the force a sub-cycled structure integrates over "
                   "a window is not exactly the F^n the fluid's particles were kicked with "
                   "(coupling/coupled.py): 1.5 % of the impulse at the step the contact allows")
def test_subcycled_interface_conserves_momentum():
    c, momentum = blob_on_free_beam(subcycle=True)
    p0 = sum(momentum())
    while c.t < 0.03:
        c.step()
    pf, ps = momentum()
    assert c.S.substeps > 1 and ps < -2.0
    assert abs(pf + ps - p0) < 0.01 * abs(ps)


@pytest.mark.parametrize("kind", ["beam", "shell"])
def test_substep_count_does_not_flip_between_windows(kind):
    """A fluid step that wanders about the structure's stable step (+-2 %) must not make the
    sub-step count flip between 1 and 2 from window to window: the central difference with a
    step that jumps by 2 x back and forth grows (found by a review helper: this clamped steel
    beam of 20 elements reached |u| = 7e23 m within these 8,000 windows); with a steady count
    it stays at its initial 1e-3 m/s motion's size (1.9e-6 m)."""
    from coupling.coupled import StructureSide
    from structure import BeamSection, Material, ShellSection, Structure, StructureMesh
    mat = Material(E=210e9, nu=0.3, rho=7850.0)
    if kind == "beam":
        s = Structure(StructureMesh.line(20, 1.0))
        s.add_beams(BeamSection.rectangle(mat, 0.02, 0.02))
        s.fix("start")
        faces = np.array([[19, 20]])
    else:
        s = Structure(StructureMesh.rectangle(6, 6, 1, 1))
        s.add_shells(ShellSection(mat, 0.01))
        s.fix("x0")
        faces = np.array([[46, 47, 48]])
    s.finalize(0.9)
    s.v[s.free_dofs()] = 1e-3 * np.random.default_rng(0).standard_normal(s.free_dofs().size)
    side = StructureSide(s, faces)
    sdt = s.stable_dt()
    rng = np.random.default_rng(2)
    F = np.zeros((len(side.nodes), 3))
    counts = []
    for _ in range(8000):
        side.solve(sdt * (1.0 + 0.02 * rng.uniform(-1.0, 1.0)), F)
        counts.append(side.substeps)
    flips = int(np.sum(np.diff(counts) != 0))
    assert flips <= len(counts) // 100
    assert np.abs(s.x - s.X0).max() < 1e-4


def test_an_older_coupling_state_layout_is_refused_by_name():
    """The contact message grew from 12 to 15 columns (K and then H per node): a state saved
    with the old layout is refused naming the array, instead of replacing it with one of the
    wrong width that fails windows later."""
    m = plate()
    m.step()
    st = m.c.state()
    st["c_F.k_part"] = st["c_F.k_part"][:, :9].copy()
    with pytest.raises(ValueError, match=r"coupling state 'c_F.k_part' has shape \(\d+, 9\), this "
                                         r"code's \(\d+, 12\): a restart file of an older version"):
        plate().c.load_state(st)
