"""Coupled scenes: every scene runs a few steps through the runner (run contract, no
crossings, interface balance); plate-hydrostatic meets its deflection target at dx = 0.1, also with
its side walls as structure faces (fixed or with prescribed motion);
floating-box meets its heave-period target at dx = 0.025 (its draft target does not hold
there: strict xfail), and its body moves by exactly the forces the fluid sends; a rigid body
entering water at 30 m/s stays bounded."""
import json

import numpy as np
import pytest

from cases.runner import run
from cases.scene import ConfigError
from cases.scenes import get

SMOKE = {"floating-box": {"dx": 0.05, "W": 1.2, "sponge": 0.3},
         "plate-hydrostatic": {"dx": 0.1},
         "cylinder-drop": {"dx": 0.0164},
         "cylinder-drop-rigid": {"dx": 0.0164},
         "dam-break-gate": {"dx": 0.005}}


@pytest.mark.parametrize("name", sorted(SMOKE))
def test_coupled_scene_smoke(name, tmp_path):
    sc = get(name)
    s = run(sc, dict(SMOKE[name], max_steps=5, output_dt=0.0, progress_s=0.0), tmp_path)
    assert s["status"] == "completed" and s["steps"] == 5
    rows = (tmp_path / "coupling.csv").read_text().splitlines()
    head = rows[0].split(",")
    last = dict(zip(head, map(float, rows[-1].split(","))))
    assert last["crossings"] == 0
    assert last["net_force_error"] < 1e-13
    assert json.loads((tmp_path / "summary.json").read_text())["scene"] == name
    if name == "dam-break-gate":
        assert (tmp_path / "gate_tip.csv").read_text().splitlines()[0] == "t,dx,dy"


def test_plate_hydrostatic_deflection(tmp_path):
    """dx 0.1 and 0.05 m, the default 0.6 s, means over the last half (measured 2026-12-25:
    deflection 0.0064 / 0.0084, load 0.062 / 0.020). The load falls short of rho g Hw L by a
    part that falls with dx (the corners' particles lean on the side walls, a guess; the
    mid-span deflection hardly feels them). The 1 % this test asserted at dx 0.1 before was
    read over [0.15, 0.3] s, half a swing of the column's acoustic mode that happened to sit
    on the mean."""
    m = {}
    for dx in (0.1, 0.05):
        s = run(get("plate-hydrostatic"), {"dx": dx, "output_dt": 0.0, "progress_s": 0.0}, tmp_path / str(dx))
        m[dx] = s["metrics"]
        print(f"plate-hydrostatic dx {dx}:", {k: m[dx][k] for k in ("deflection", "deflection_error_rel", "load_error_rel",
                                                                   "substeps", "coupling_share")}, "wall", s["wall_s"])
        assert m[dx]["deflection_error_rel"] < 0.02
        assert m[dx]["crossings"] == 0
    assert m[0.1]["load_error_rel"] < 0.08
    assert m[0.05]["load_error_rel"] < min(0.025, 0.5 * m[0.1]["load_error_rel"])


def test_tank_walls_as_structure_faces(tmp_path):
    """The side walls as fixed structure faces (no wall particles): the plate's deflection and
    the hydrostatic side load rho g H^2 / 2 on each wall (measured at dx 0.1, 0.6 s: 3.0 % and
    4.5 %; at 0.05: 0.8 % and 0.3 %, as with wall particles)."""
    s = run(get("plate-hydrostatic"), {"dx": 0.1, "walls": "faces", "output_dt": 0.0, "progress_s": 0.0},
            tmp_path)
    m = s["metrics"]
    assert s["particles"] == 10 * 20               # water only
    assert m["deflection_error_rel"] < 0.05
    assert m["side_load_error_rel"] < 0.08
    assert m["crossings"] == 0


def test_tank_wall_face_with_prescribed_motion(tmp_path):
    """The right wall moves into the water at a prescribed 0.05 m/s (3 cm in 0.6 s): it follows
    its prescription, no particle passes it, and the fixed left wall carries the hydrostatic
    load of the risen column (measured 1.3 %)."""
    s = run(get("plate-hydrostatic"), {"dx": 0.1, "walls": "faces", "wall_speed": 0.05, "output_dt": 0.0,
                                       "progress_s": 0.0}, tmp_path)
    m = s["metrics"]
    g = np.genfromtxt(tmp_path / "gauges.csv", delimiter=",", names=True)
    assert np.allclose(g["x_right"], 1.0 - 0.05 * g["t"], atol=1e-9)
    assert m["crossings"] == 0
    assert m["side_load_error_rel"] < 0.05


@pytest.fixture(scope="module")
def floating_box_coarse(tmp_path_factory):
    """floating-box at dx = 0.025 (2 particles across the draft), full default run (2.5 s)."""
    out = tmp_path_factory.mktemp("fb")
    return run(get("floating-box"), {"dx": 0.025, "output_dt": 0.0, "progress_s": 0.0}, out)


def test_floating_box_heave_period(floating_box_coarse):
    s = floating_box_coarse
    m = s["metrics"]
    print("floating-box dx 0.025:", {k: m[k] for k in ("draft", "draft_error_rel", "draft_volume", "heave_period",
                                                      "heave_period_ref", "heave_period_error_rel", "heave_zeta",
                                                      "heave_fit_rms_rel", "heave_period_crossings")},
          "particles", s["particles"], "wall", s["wall_s"])
    assert m["crossings"] == 0
    assert m["heave_fit_rms_rel"] < 0.1          # the damped-oscillator fit describes the heave
    assert m["heave_period_error_rel"] < 0.10
    assert 0.05 < m["heave_zeta"] < 0.6          # radiation damping of a wide box, not a stuck body
    # the draft target (2 %) is the strict xfail below; this bound catches a broken buoyancy
    # (measured 0.125 at this spacing, an offset of about dx/4)
    assert m["draft_error_rel"] < 0.15


@pytest.mark.xfail(strict=True, reason="the box floats too deep at this spacing (12.5 % at dx = 0.025; 5.9 / "
                                       "3.9 / 1.6 % at 12.5 / 6.25 / 3.125 mm, benchmarks/coupled): an offset of "
                                       "about dx / 4 from the truncated kernel at the hull "
                                       "(test_floating_box_kernel_truncation_at_rest)")
def test_floating_box_draft(floating_box_coarse):
    assert floating_box_coarse["metrics"]["draft_error_rel"] < 0.02


@pytest.mark.parametrize("completion", [False, True])
def test_floating_box_kernel_truncation_at_rest(completion):
    """The box at its Archimedes draft on a hydrostatic lattice (no step taken). Penalty
    contact only: the first row under the box (its kernel cut off at the face) is pushed up at
    1.75 g (1.34 g at the corners) and the contact carries nothing yet (the row sits exactly at h_c), so the box
    must sink until the penalty force balances it. With the kernel completion of
    coupling/contact.py the row is balanced (< 2 % of g) and the face carries the box's
    weight within 2 % at rest."""
    sc = get("floating-box")
    cfg = sc.resolve({"dx": 0.025, "d0_factor": 1.0, "completion": completion})
    model = sc.build(cfg)
    c = model.c
    P = c.fluid_solver.P
    n = P.n_local
    xn = c.interface_positions()
    xb, B, dx = 0.5 * (cfg["W"] - cfg["B"]), cfg["B"], cfg["dx"]
    yb = float(xn[:, 1].min())
    row = (P.kind[:n] == 0) & (P.x[:n, 0] > xb) & (P.x[:n, 0] < xb + B) & (np.abs(P.x[:n, 1] - (yb - 0.5 * dx)) < 1e-9)
    assert row.sum() == round(B / dx)
    ay = P.a[:n, 1][row]                                   # SPH + gravity + contact, after the hook
    f_box = -float((P.m[:n, None] * c.F.a_c[:n]).sum(axis=0)[1])   # reaction of the particle forces
    weight = cfg["rho_b"] * cfg["B"] * cfg["Hb"] * 9.81
    print(f"completion {completion}: first-row a_y / g {ay.min() / 9.81:.3f}..{ay.max() / 9.81:.3f}, "
          f"face force / weight {f_box / weight:.4f}")
    if completion:
        assert np.abs(ay).max() < 0.02 * 9.81
        assert abs(f_box / weight - 1.0) < 0.02
    else:
        assert np.median(ay) > 1.7 * 9.81 and ay.min() > 1.2 * 9.81     # 1.34 g at the two corners
        assert abs(f_box) < 1e-6 * weight


def test_rigid_entry_at_30_m_s_stays_bounded(tmp_path):
    """A rigid cylinder entering at 30 m/s (c0 = 1480 m/s): no particle crosses the hull, the
    deepest penetration stays a small part of the contact thickness, the force stays finite."""
    s = run(get("cylinder-drop-rigid"), {"dx": 0.0164, "V": 30.0, "t_end": 0.00103, "output_dt": 0.0,
                                         "progress_s": 0.0}, tmp_path)
    m = s["metrics"]
    print("rigid entry 30 m/s:", m)
    assert s["status"] == "completed"
    assert m["crossings"] == 0
    assert m["max_penetration_hc"] < 0.5
    assert m["s_D_end"] > 0.09
    assert np.isfinite(m["Cs_mean"]) and 0.5 < m["Cs_mean"] < 20.0
    # against the Campbell-Weynberg fit over the window: measured 0.454 (Cs_mean 4.26 against
    # 2.93) at this coarse spacing; a bound that catches a broken contact force, not a target
    assert m["slamming_cw_error_rel"] < 0.6


def read_csv(path):
    rows = path.read_text().splitlines()
    head = rows[0].split(",")
    return {k: np.array([float(r.split(",")[i]) for r in rows[1:]]) for i, k in enumerate(head)}


def test_light_membrane_in_water_stays_bounded(tmp_path):
    """A clamped membrane 1/100 of the water's density (10 kg/m^3, 2 mm, E = 170 MPa) under a
    0.1 m water column released at t = 0 (400 particles, 20 elements; its nodes are 1/250 of a
    particle's mass; the structure sub-cycles ~20 steps per fluid step). Bounded: the total
    mechanical energy never grows, no particle crosses or gets behind the membrane, and the
    mid-span deflection stays below twice the static value (the peak of a suddenly applied
    load) while reaching it. Impulse sub-cycling (contact force held over the fluid step) grew
    the energy 15-fold within 6 ms here; coupling/coupled.py linearises the contact force."""
    from cases.scenes.plate_hydrostatic import plate_deflection_ref
    over = dict(L=0.1, Hw=0.1, h=0.002, E=1.7e8, nu=0.3, rho_s=10.0, n_elements=20, zeta=0.0,
                contact_damping=0.0, dx=0.005, c0=20.0, alpha=0.1, t_end=0.03, sample_dt=5e-4,
                output_dt=0.0, progress_s=0.0)
    s = run(get("plate-hydrostatic"), over, tmp_path)
    w_ref = plate_deflection_ref(0.1, 0.1, 0.002, 1.7e8, 0.3, 10.0)
    e, g, c = (read_csv(tmp_path / f) for f in ("energy.csv", "gauges.csv", "coupling.csv"))
    excess = float(np.max(e["total"] - e["total"][0]))
    ie_max = float(np.max(e["structure_internal"]))
    w_peak = float(np.max(g["w_mid"] / w_ref))
    print(f"light membrane: particles {s['particles']}, steps {s['steps']}, wall {s['wall_s']:.2f} s, "
          f"substeps {np.max(g['substeps']):.0f}, energy excess {excess:.3e} J (max strain energy {ie_max:.3e} J), "
          f"peak w / w_static {w_peak:.3f}, max penetration / h_c {np.max(c['max_penetration_hc']):.3f}")
    assert s["status"] == "completed"
    assert c["crossings"][-1] == 0
    assert np.max(c["max_penetration_hc"]) < 1.0      # nobody behind the membrane's face
    assert np.max(g["substeps"]) >= 10                  # the stiff, light membrane really sub-cycles
    assert excess <= 0.01 * ie_max                      # energy does not grow
    assert 0.8 < w_peak < 2.0


@pytest.mark.parametrize("h", [0.005, 0.02])
def test_steel_plate_struck_at_real_compressibility(h, tmp_path):
    """A clamped steel plate (E = 210 GPa, 0.1 m span, h thick) struck by a 0.1 m water column
    at 2 m/s with the linear EOS at c0 = 1480 m/s (400 particles, 20 elements). Bounded: energy
    never grows, no crossing, nobody behind the face; the interface force (averaged over
    2e-5 s, about 7 steps: the penalty force of single particles chatters by +-15 % from step
    to step) stays below the rigid-wall water hammer rho0 c0 V L = 2.96e5 N/m (+10 %); the thin
    plate (h = 5 mm) takes up a large part of the impact energy as strain energy while the
    thick one (20 mm, nearly rigid) feels the full water hammer (peak within 15 %); the
    sub-cycled run (linearised contact force) gives the peak force of a run without
    sub-cycling (every structure step a coupled step) within 5 %."""
    V, c0, L = 2.0, 1480.0, 0.1
    over = dict(L=L, Hw=0.1, h=h, E=210e9, nu=0.3, rho_s=7850.0, n_elements=20, zeta=0.0,
                contact_damping=0.0, dx=0.005, c0=c0, eos="linear", alpha=0.02, v_water=V,
                t_end=4e-4 if h < 0.01 else 2e-4, sample_dt=2e-5, output_dt=0.0, progress_s=0.0)
    s = run(get("plate-hydrostatic"), over, tmp_path)
    r = run(get("plate-hydrostatic"), dict(over, subcycle=False), tmp_path / "ref")
    f_ref = float(np.max(read_csv(tmp_path / "ref" / "gauges.csv")["load_mean"]))
    e, g, c = (read_csv(tmp_path / f) for f in ("energy.csv", "gauges.csv", "coupling.csv"))
    ke0 = e["fluid_kinetic"][0]
    excess = float(np.max(e["total"] - e["total"][0]))
    hammer = 1000.0 * c0 * V * L
    f_peak = float(np.max(g["load_mean"]))
    ie_max = float(np.max(e["structure_internal"]))
    print(f"steel plate h {h}: particles {s['particles']}, steps {s['steps']}, wall {s['wall_s']:.2f} s, "
          f"substeps {np.max(g['substeps']):.0f}, KE0 {ke0:.3f} J, energy excess {excess:.3e} J, "
          f"max strain energy / KE0 {ie_max / ke0:.3f}, peak force / water hammer {f_peak / hammer:.3f}, "
          f"max penetration / h_c {np.max(c['max_penetration_hc']):.3f}, w_min {np.min(g['w_mid']):.3e} m; "
          f"without sub-cycling: steps {r['steps']}, wall {r['wall_s']:.2f} s, peak force / water hammer "
          f"{f_ref / hammer:.3f}")
    assert s["status"] == "completed"
    assert c["crossings"][-1] == 0
    assert np.max(c["max_penetration_hc"]) < 1.0
    assert excess <= 0.01 * ke0
    assert f_peak <= 1.1 * hammer
    assert abs(f_peak / f_ref - 1.0) < 0.05
    if h < 0.01:
        assert ie_max > 0.3 * ke0
    else:
        assert f_peak > 0.85 * hammer


def test_floating_box_command_line_under_mpiexec(tmp_path):
    """`mpiexec -n 3 python -m cases run floating-box`: the fluid decomposed over two ranks,
    the structure on the third. The run ends (the structure takes the fluid's last forces:
    that exchange is a collective reduction; the run used to hang in it), reports every
    particle and gives one process's draft."""
    import os
    import subprocess
    import sys
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    mpiexec = os.path.join(root, ".venv", "bin", "mpiexec")
    if not os.path.exists(mpiexec):
        pytest.skip("no mpiexec")
    env = dict(os.environ, NUMBA_NUM_THREADS="1", PYTHONPATH=root)
    args = ["-m", "cases", "run", "floating-box", "--dx", "0.025", "--t-end", "0.05",
            "--set", "progress_s=0"]
    out = {}
    for n in (1, 3):
        cmd = [sys.executable, *args, "--out", str(tmp_path / f"n{n}")]
        if n > 1:
            cmd = [mpiexec, "-n", str(n)] + cmd
        subprocess.run(cmd, check=True, env=env, cwd=root, timeout=180, capture_output=True)
        out[n] = json.loads((tmp_path / f"n{n}" / "summary.json").read_text())
    assert out[3]["ranks"] == 3 and out[3]["particles"] == out[1]["particles"] > 0
    assert out[3]["steps"] == out[1]["steps"]
    d1, d3 = out[1]["metrics"]["draft"], out[3]["metrics"]["draft"]
    assert abs(d3 - d1) <= 1e-12 * abs(d1)


def test_floating_box_takes_exactly_the_forces_the_fluid_sends():
    """Newton's third law through the whole exchange: the contact's nodal reactions (which
    balance the particles' contact forces, net_force_error) are what moves the body. Over
    every window after the first (a half kick): m_b (v^{n+1/2} - v^{n-1/2}) = dt (sum F^n +
    m_b g), one structure step per window here. Measured: 2.5e-13 relative at worst."""
    sc = get("floating-box")
    m = sc.build(sc.resolve({"dx": "0.05", "W": "1.2", "sponge": "0.3"}))
    S = m.c.S
    s = S.s
    b = s.rigid_bodies[0]
    solve = S.solve
    rec = []

    def recording(dt, F, K=None):
        v0 = b.v.copy()
        out = solve(dt, F, K)
        rec.append((dt, F[:, :2].sum(axis=0).copy(), v0, b.v.copy(), S.substeps))
        return out

    S.solve = recording
    for _ in range(60):
        m.step()
    g = np.asarray(s.gravity)[:2]
    lift = 0.0
    for dt, Fs, v0, v1, k in rec[1:]:
        assert k == 1
        rhs = dt * (Fs + b.mass * g)
        assert np.abs(b.mass * (v1 - v0) - rhs).max() <= 1e-11 * np.abs(rhs).max()
        lift = max(lift, Fs[1])
    assert lift > 0.3 * b.mass * 9.81  # the water really carries the box


@pytest.mark.parametrize("name", ["cylinder-drop", "cylinder-drop-rigid"])
def test_cylinder_drop_refuses_what_its_solvers_would_fail_on(name):
    """A sound speed below 5 x the entry speed (c0 = 1 mm/s made an infinite coupled time step,
    a RuntimeError with a traceback) and a rotary inertia scale beyond the beam section's range
    (a StructureInputError from inside the build) are parameter errors before any work."""
    sc = get(name)
    with pytest.raises(ConfigError, match=r"'c0': value 0.001 m/s is below 5 x the entry speed 4.43 m/s .*"
                                          r"allowed: c0 >= 22.1"):
        sc.resolve({"c0": 0.001})
    sc.resolve({"c0": 22.2})
    if name == "cylinder-drop":
        with pytest.raises(ConfigError, match=r"'rotary_scale': value 1000000000.0 is out of range"):
            sc.resolve({"rotary_scale": 1e9})
        with pytest.raises(ConfigError, match=r"'drop_height': value 2.0 is not used when the entry speed"):
            sc.resolve({"V": 3.0, "drop_height": 2.0})
    else:  # a rigid hull: the ring's elastic parameters are not the scene's (they were ignored)
        for key in ("E", "nu", "rotary_scale"):
            with pytest.raises(ConfigError, match=f"has no parameter '{key}'"):
                sc.resolve({key: 1.0})
