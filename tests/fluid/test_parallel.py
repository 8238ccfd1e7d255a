"""The fluid over MPI ranks (fluid/parallel.py): pytest starts mpiexec (tests/fluid/parallel_driver.py).

Same trajectories on 1, 2, 3 ranks (by global id, after 200 steps of a dam break, with
migration; bit for bit, with the interior rows computed while the halo messages travel);
empty ranks change nothing; count and mass conserved under migration through periodic faces; lists and halo
copies right at subdomain corners (brute force); rebalancing triggers and changes nothing;
restart on another rank count; a failing rank ends the run within seconds with its message;
``mpiexec -n 2 python -m cases run dam-break`` agrees with the serial run, and so does a wave
scene (moving floor, periodic axis cut between ranks) on 2 and 3 ranks.
"""
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
DRIVER = str(Path(__file__).with_name("parallel_driver.py"))
MPIEXEC = shutil.which("mpiexec", path=str(Path(sys.executable).parent)) or shutil.which("mpiexec")

pytestmark = pytest.mark.skipif(MPIEXEC is None, reason="no mpiexec")


def env():
    e = dict(os.environ, PYTHONPATH=str(ROOT), NUMBA_NUM_THREADS="1", OMP_WAIT_POLICY="PASSIVE")
    return e


def mpirun(n, *args, timeout=90, check=True):
    cmd = [MPIEXEC, "-n", str(n), sys.executable, *map(str, args)]
    r = subprocess.run(cmd, cwd=ROOT, env=env(), capture_output=True, text=True, timeout=timeout)
    if check and r.returncode != 0:
        raise AssertionError(f"{' '.join(cmd)} failed ({r.returncode}):\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}")
    return r


def driver(n, what, out, **opts):
    mpirun(n, DRIVER, what, out, *(f"{k}={v}" for k, v in opts.items()))
    with np.load(out) as f:
        return {k: f[k] for k in f.files}


def stats(r):
    return json.loads(str(r["stats"]))


A = 0.05715


@pytest.fixture(scope="module")
def dam_ref(tmp_path_factory):
    """1 rank, 200 steps (the reference of the trajectory and rebalancing tests)."""
    return driver(1, "dambreak", tmp_path_factory.mktemp("par") / "r1.npz", steps=200)


def test_dam_break_same_trajectories_on_1_2_3_ranks(dam_ref, tmp_path):
    # a slab cut through the water column, kept there (no rebalance: the balance would move
    # it), so particles migrate while the column collapses
    r2 = driver(2, "dambreak", tmp_path / "r2.npz", steps=200, cuts=0.6 * A, threshold=1e9)
    # wall weight 0.4: three boxes wide enough for interior rows (the default, 0.1, leaves the
    # middle rank a box within r_c of its faces everywhere: no overlap to test there)
    r3 = driver(3, "dambreak", tmp_path / "r3.npz", steps=200, method="rcb", weight=0.4)
    for r in (r2, r3):
        assert np.array_equal(r["p_gid"], dam_ref["p_gid"])
        assert float(r["t"]) == float(dam_ref["t"]) and int(r["steps"]) == 200
        for f in ("p_x", "p_v", "p_rho", "p_p"):
            assert np.max(np.abs(r[f] - dam_ref[f])) <= 1e-10 * max(1.0, np.max(np.abs(dam_ref[f]))), f
            assert np.array_equal(r[f], dam_ref[f]), f"{f}: not bit-identical (measured so: 0.0)"
    assert sum(s["migrated_later"] for s in stats(r2)) > 0, "no particle crossed the cut"
    assert all(s["n_halo"] > 0 for s in stats(r2) + stats(r3))
    # the interior rows were computed while the halo messages travelled, the others after
    assert all(s["overlap"] and 0 < s["n_interior"] < s["n_local"] for s in stats(r2) + stats(r3))


def test_serial_solver_agrees_to_round_off(dam_ref):
    from cases.scenes import get
    sc = get("dam-break")
    S = sc.build(sc.resolve({"dx": A / 16, "t_end": 1.0})).solver
    for _ in range(200):
        S.step()
    st = S.state()
    o = np.argsort(st["p_gid"])
    assert np.max(np.abs(st["p_x"][o] - dam_ref["p_x"])) < 1e-10
    assert np.max(np.abs(st["p_v"][o] - dam_ref["p_v"])) < 1e-10


def test_symmetric_loops_on_2_ranks_agree_to_round_off(dam_ref, tmp_path):
    """canonical = False: half lists (fluid/symmetric.py) with halo rows, the interior rows
    computed while the messages travel, against the canonical 1-rank run."""
    r2 = driver(2, "dambreak", tmp_path / "s2.npz", steps=200, cuts=0.6 * A, threshold=1e9,
                canonical=0)
    o = np.argsort(r2["p_gid"])
    for f in ("p_x", "p_v"):
        assert np.max(np.abs(r2[f][o] - dam_ref[f])) < 1e-10, f
    assert not np.array_equal(r2["p_v"][o], dam_ref["p_v"])  # the sums did run in another order
    assert all(s["overlap"] and 0 < s["n_interior"] < s["n_local"] and s["n_halo"] > 0
               for s in stats(r2))


def test_periodic_migration_conserves_count_and_mass(tmp_path):
    r1 = driver(1, "periodic", tmp_path / "p1.npz", steps=120)
    r3 = driver(3, "periodic", tmp_path / "p3.npz", steps=120, method="slabs")
    info = json.loads(str(r3["info"]))
    assert set(info["counts"]) == {info["n0"]} == {480}
    assert np.allclose(info["masses"], info["m0"], rtol=1e-13, atol=0)
    assert np.array_equal(np.sort(r3["p_gid"]), np.arange(480))  # every particle once
    assert sum(s["migrated_later"] for s in stats(r3)) > 20
    # rows left through the periodic faces and came back wrapped
    assert r3["p_x"][:, 0].min() < 0.005 and r3["p_x"][:, 0].max() > 0.235
    for f in ("p_x", "p_v", "p_rho"):
        assert np.max(np.abs(r3[f] - r1[f])) <= 1e-10 * max(1.0, np.max(np.abs(r1[f])))


def test_halo_copies_at_subdomain_corners(tmp_path):
    # 4 ranks in 2D: a 2 x 2 grid of boxes, periodic in x and y (corners across the faces too)
    r = driver(4, "corners", tmp_path / "c.npz", steps=15)
    boxes = r["boxes"]
    assert len({tuple(b[0, :2]) for b in boxes}) == 4  # really four corner-sharing boxes
    assert int(r["bad_lists"]) == 0 and int(r["bad_ghosts"]) == 0


def test_rebalancing_triggers_and_keeps_results(dam_ref, tmp_path):
    # a bad start: rank 0 owns the strip x < 0.1 a only; threshold 10 %
    r = driver(2, "dambreak", tmp_path / "rb.npz", steps=200, cuts=0.1 * A, threshold=0.1)
    st = stats(r)
    assert st[0]["rebalances"] >= 1
    assert st[0]["imbalance"] <= 0.1
    for f in ("p_x", "p_v", "p_rho"):
        assert np.max(np.abs(r[f] - dam_ref[f])) <= 1e-10 * max(1.0, np.max(np.abs(dam_ref[f])))


def test_empty_ranks_change_nothing(dam_ref, tmp_path):
    # slabs cut beyond the tank (x <= 0.466 m): rank 1 owns no row but holds halo copies of
    # the right wall, rank 2 owns nothing and touches nothing; no rebalancing (threshold 1e9)
    r = driver(3, "dambreak", tmp_path / "e.npz", steps=200, cuts="0.47,5.0", threshold=1e9)
    st = stats(r)
    assert [s["n_local"] for s in st[1:]] == [0, 0] and st[1]["n_halo"] > 0 and st[2]["n_halo"] == 0
    assert st[0]["rebalances"] == 0
    for f in ("p_x", "p_v", "p_rho"):
        assert np.array_equal(r[f], dam_ref[f]), f


def test_empty_ranks_sample_gauges(tmp_path):
    # the hydrostatic tank (x <= 1.125 m) with its pressure and level gauges: two empty ranks
    # take part in the gauge sums (nothing to add) and the results are those of one rank
    opts = dict(scene="hydrostatic", steps=10)
    r1 = driver(1, "dambreak", tmp_path / "g1.npz", **opts)
    r3 = driver(3, "dambreak", tmp_path / "g3.npz", cuts="1.13,5.0", threshold=1e9, **opts)
    assert [s["n_local"] for s in stats(r3)[1:]] == [0, 0]
    g1, g3 = json.loads(str(r1["info"]))["gauges"], json.loads(str(r3["info"]))["gauges"]
    assert set(g1) == {"p_floor", "level"} and g3 == g1
    assert np.array_equal(r3["p_x"], r1["p_x"])


def test_restart_on_another_rank_count(tmp_path):
    rf = tmp_path / "state100.npz"
    full = driver(2, "dambreak", tmp_path / "a.npz", steps=160, restart_at=80, restart_file=rf)
    cont = driver(3, "dambreak", tmp_path / "b.npz", steps=80, load=rf)
    assert int(cont["steps"]) == 160
    for f in ("p_x", "p_v", "p_rho"):
        assert np.max(np.abs(cont[f] - full[f])) <= 1e-10 * max(1.0, np.max(np.abs(full[f])))


def test_restart_keeps_the_given_cuts(tmp_path):
    """A solver given its decomposition (cut at 0.6 a, no rebalance) keeps those cuts after
    load_state (its next list build used to cut at the particles' median instead), and the
    continued run equals the uninterrupted one bit for bit."""
    rf = tmp_path / "state.npz"
    opts = dict(cuts=0.6 * A, threshold=1e9)
    full = driver(2, "dambreak", tmp_path / "a.npz", steps=4, restart_at=2, restart_file=rf, **opts)
    cont = driver(2, "dambreak", tmp_path / "b.npz", steps=2, load=rf, **opts)
    assert json.loads(str(full["info"]))["cuts"] == [0.6 * A]
    assert json.loads(str(cont["info"]))["cuts"] == [0.6 * A]
    assert int(cont["steps"]) == 4
    for f in ("p_x", "p_v", "p_rho"):  # canonical sums: bit for bit with the uninterrupted run
        assert np.array_equal(cont[f], full[f]), f


def test_a_failing_rank_ends_every_rank_with_its_message(tmp_path):
    t0 = time.perf_counter()
    r = mpirun(3, DRIVER, "fail", tmp_path / "f.npz", "rank=1", timeout=60, check=False)
    wall = time.perf_counter() - t0
    assert r.returncode != 0
    assert "injected failure on rank 1" in r.stderr
    assert "rank 1 of 3 failed" in r.stderr
    assert wall < 40  # (start-up and compilation included; the abort itself takes < 1 s)


def test_cli_run_on_two_ranks_matches_serial(tmp_path):
    # with XSPH: its array must follow the particle arrays when halo rows grow them
    sets = ["--set", f"dx={A / 10}", "--set", "t_end=0.03", "--set", "output_dt=0.015",
            "--set", "sample_dt=0.005", "--set", "restart_dt=0.015", "--set", "xsph=0.5", "--quiet"]
    # --canonical: the flag reaches the distributed solver (summary.json records it)
    r = mpirun(2, "-m", "cases", "run", "dam-break", "--out", tmp_path / "par", "--canonical", *sets,
               timeout=120)
    assert r.stdout.count("dam-break:") == 1  # rank 0 prints
    s = subprocess.run([sys.executable, "-m", "cases", "run", "dam-break", "--out", tmp_path / "ser", *sets],
                       cwd=ROOT, env=env(), capture_output=True, text=True, timeout=120)
    assert s.returncode == 0, s.stderr
    sp = json.loads((tmp_path / "par" / "summary.json").read_text())
    ss = json.loads((tmp_path / "ser" / "summary.json").read_text())
    assert sp["ranks"] == 2 and ss["ranks"] == 1
    assert sp["canonical"] is True and ss["canonical"] is False
    assert sp["particles"] == ss["particles"] and sp["steps"] == ss["steps"]
    for k, v in ss["metrics"].items():
        if v is None:  # NaN in summary.json (t_end = 0.03 s ends before the front's T = 1)
            assert sp["metrics"][k] is None, k
            continue
        assert abs(sp["metrics"][k] - v) <= 1e-10 * max(1.0, abs(v)), k
    fp = np.loadtxt(tmp_path / "par" / "front.csv", delimiter=",", skiprows=1)
    fs = np.loadtxt(tmp_path / "ser" / "front.csv", delimiter=",", skiprows=1)
    assert fp.shape == fs.shape and np.allclose(fp, fs, rtol=1e-10, atol=1e-12)
    assert (tmp_path / "par" / "particles.pvd").exists()
    assert (tmp_path / "par" / "restart.npz").exists()
    # --canonical in one process: the distributed solver on one rank, the same bits as on two
    # (it was ignored: the serial solver's round-off, "canonical": false)
    c = subprocess.run([sys.executable, "-m", "cases", "run", "dam-break", "--out", tmp_path / "one",
                        "--canonical", *sets], cwd=ROOT, env=env(), capture_output=True, text=True,
                       timeout=120)
    assert c.returncode == 0, c.stderr
    sc = json.loads((tmp_path / "one" / "summary.json").read_text())
    assert sc["canonical"] is True and sc["ranks"] == 1 and sc["metrics"] == sp["metrics"]
    assert (tmp_path / "one" / "front.csv").read_bytes() == (tmp_path / "par" / "front.csv").read_bytes()
    # a continuation of the canonical run sums canonically without the flag (review helper: it
    # went on with the symmetric sums, round-off from the uninterrupted run, and said nothing)
    (tmp_path / "cont").mkdir()
    (tmp_path / "cont" / "restart.npz").write_bytes((tmp_path / "one" / "restart.npz").read_bytes())
    c = subprocess.run([sys.executable, "-m", "cases", "run", "dam-break", "--restart",
                        tmp_path / "cont" / "restart.npz", "--t-end", "0.035", "--set", "progress_s=1"],
                       cwd=ROOT, env=env(), capture_output=True, text=True, timeout=120)
    assert c.returncode == 0, c.stderr
    assert "continued with canonical sums, as the saved run" in c.stdout + c.stderr
    assert json.loads((tmp_path / "cont" / "summary.json").read_text())["canonical"] is True


def test_gauges_across_ranks_match_serial(tmp_path):
    """Pressure and level gauges whose kernel support spans subdomains: 3 ranks = 1 process."""
    sets = ["--set", "dx=0.05", "--set", "t_end=0.05", "--set", "output_dt=0", "--set", "sample_dt=0.01",
            "--quiet"]
    mpirun(3, "-m", "cases", "run", "hydrostatic", "--out", tmp_path / "par", *sets, timeout=120)
    s = subprocess.run([sys.executable, "-m", "cases", "run", "hydrostatic", "--out", tmp_path / "ser", *sets],
                       cwd=ROOT, env=env(), capture_output=True, text=True, timeout=120)
    assert s.returncode == 0, s.stderr
    gp = np.loadtxt(tmp_path / "par" / "gauges.csv", delimiter=",", skiprows=1)
    gs = np.loadtxt(tmp_path / "ser" / "gauges.csv", delimiter=",", skiprows=1)
    assert gp.shape == gs.shape and gs.shape[0] >= 5
    assert np.allclose(gp, gs, rtol=1e-10, atol=1e-9)


@pytest.mark.parametrize("ranks, hold", [(2, False), (3, False), (2, True)])
def test_wave_scene_on_several_ranks_matches_serial(tmp_path, ranks, hold):
    """stokes-73.5 from the developed start: a moving floor (prescribed wall motion), a
    periodic axis cut between ranks, level gauges at the periodic face, tracers; also with
    ``hold_current`` (its momentum sum over the ranks). Symmetric sums on every side: the
    same series to round-off."""
    sets = ["--set", "dx=0.75", "--set", "t_end=3.5", "--set", "output_dt=0", "--set", "sample_dt=0.5",
            "--set", f"hold_current={str(hold).lower()}", "--quiet"]
    mpirun(ranks, "-m", "cases", "run", "stokes-73.5-developed", "--out", tmp_path / "par", *sets,
           timeout=150)
    s = subprocess.run([sys.executable, "-m", "cases", "run", "stokes-73.5-developed", "--out",
                        tmp_path / "ser", *sets], cwd=ROOT, env=env(), capture_output=True, text=True,
                       timeout=150)
    assert s.returncode == 0, s.stderr
    sp = json.loads((tmp_path / "par" / "summary.json").read_text())
    ss = json.loads((tmp_path / "ser" / "summary.json").read_text())
    assert sp["ranks"] == ranks and sp["steps"] == ss["steps"] and sp["particles"] == ss["particles"]
    for name in ("gauges.csv", "tracers.csv"):
        p = np.loadtxt(tmp_path / "par" / name, delimiter=",", skiprows=1)
        q = np.loadtxt(tmp_path / "ser" / name, delimiter=",", skiprows=1)
        assert p.shape == q.shape and p.shape[0] >= 7
        assert np.allclose(p, q, rtol=1e-9, atol=1e-9), name


def test_3d_wave_scene_on_two_ranks_matches_serial(tmp_path):
    """stokes-73.5-3d (heading 45 degrees, doubly periodic, 16,224 particles at dx 2) from the
    developed start, 30 steps: the floor's 3D orbits, both periodic axes, four level gauges
    and the tracers. Measured: gauges and tracers equal to 4e-11 Pa and 3e-15 m."""
    sets = ["--set", "dx=2", "--set", "developed=true", "--set", "max_steps=30", "--set",
            "output_dt=0", "--quiet"]
    mpirun(2, "-m", "cases", "run", "stokes-73.5-3d", "--out", tmp_path / "par", *sets, timeout=200)
    s = subprocess.run([sys.executable, "-m", "cases", "run", "stokes-73.5-3d", "--out",
                        tmp_path / "ser", *sets], cwd=ROOT, env=env(), capture_output=True, text=True,
                       timeout=200)
    assert s.returncode == 0, s.stderr
    sp = json.loads((tmp_path / "par" / "summary.json").read_text())
    assert sp["ranks"] == 2 and sp["steps"] == 30
    for name in ("gauges.csv", "tracers.csv"):
        p = np.loadtxt(tmp_path / "par" / name, delimiter=",", skiprows=1)
        q = np.loadtxt(tmp_path / "ser" / name, delimiter=",", skiprows=1)
        assert p.shape == q.shape and p.shape[0] >= 7
        assert np.allclose(p, q, rtol=1e-9, atol=1e-9), name


@pytest.mark.parametrize("ranks", [2, 3])
def test_gauges_at_periodic_faces_on_several_ranks_match_serial(tmp_path, ranks):
    """Pressure gauges on the faces and at the corner of a doubly periodic box whose faces are
    split between ranks: the kernel sums over each rank's owned rows reach the rows across a
    face through the gauge's shifted points (a 1-rank serial solver sums the periodic images)."""
    steps = ["steps=10"]
    mpirun(1, DRIVER, "gauges", tmp_path / "s.json", "serial=1", *steps)
    mpirun(ranks, DRIVER, "gauges", tmp_path / "p.json", *steps)
    gs = json.loads((tmp_path / "s.json").read_text())
    gp = json.loads((tmp_path / "p.json").read_text())
    assert set(gs) == set(gp) == {f"p{k}" for k in range(5)}
    assert len({round(v, 6) for v in gs.values()}) > 1  # the pressures differ: a real check
    for k, v in gs.items():
        assert gp[k] == pytest.approx(v, rel=1e-8, abs=1e-8), k


def test_a_continuation_on_another_rank_count_writes_its_first_frame_right(tmp_path):
    """A restart of a 2-rank stokes-73.5 on 3 ranks, at the saved time (no step taken): its
    first frame is the saved state. The sample written before the first step refreshed the
    halos with the lists of the old distribution, which wrote halo copies over the last local
    rows: 8 wall rows 66 m off."""
    import shutil
    import xml.etree.ElementTree as ET

    import meshio
    a, d = tmp_path / "a", tmp_path / "d"
    mpirun(2, "-m", "cases", "run", "stokes-73.5", "--dx", "0.75", "--t-end", "36", "--set", "restart_dt=12",
           "--set", "output_dt=0", "--canonical", "--quiet", "--out", a, timeout=120)
    d.mkdir()
    shutil.copy(a / "restart.npz", d / "restart.npz")
    mpirun(3, "-m", "cases", "run", "stokes-73.5", "--restart", d / "restart.npz", "--quiet", timeout=120)

    def last_frame(folder):
        e = list(ET.parse(folder / "particles.pvd").getroot().iter("DataSet"))[-1]
        m = meshio.read(folder / e.get("file"))
        o = np.argsort(m.point_data["gid"])
        return float(e.get("timestep")), m.points[o]
    (ta, xa), (td, xd) = last_frame(a), last_frame(d)
    assert ta == td and xa.shape == xd.shape
    L = 73.5  # the lists' build wraps a row that drifted out of the periodic box into it
    dxp = xa[:, 0] - xd[:, 0]
    assert np.array_equal(xa[:, 1:], xd[:, 1:])
    assert np.all(np.isclose(dxp, 0.0, atol=0) | np.isclose(np.abs(dxp), L, rtol=0, atol=1e-9))
