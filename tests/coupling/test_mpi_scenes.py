"""Coupled scenes under ``mpiexec -n 2`` (rank 0: the fluid, rank 1: the structure) sample the
structure that moves: every value a scene samples or reports from the structure (the ring's
bottom stress and speed, the sub-steps, the structure's energies) comes from the structure rank
(coupling/coupled.py Coupled.structure_values), so the CSV series and the metrics equal the
one-process run's (only the wall-clock share of the coupling differs)."""
import csv
import json
import os
import subprocess
import sys

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
MPIEXEC = os.path.join(ROOT, ".venv", "bin", "mpiexec")

#: scene, its small set-up (a few steps, a sample every step)
CASES = {
    "cylinder-drop": ["--dx", "0.0375", "--set", "max_steps=40"],   # the water loads the ring from step ~36
    "plate-hydrostatic": ["--dx", "0.1", "--set", "Hw=1.0", "--set", "n_elements=6", "--set", "max_steps=12"],
    "dam-break-gate": ["--dx", "0.0125", "--set", "max_steps=12"],
}
TIMING = {"coupling_share"}   # wall-clock shares: not comparable between runs


def read_csv(path):
    with open(path) as f:
        rows = list(csv.DictReader(f))
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}


def run_scene(tmp, name, n):
    out = tmp / f"{name}.n{n}"
    env = dict(os.environ, PYTHONPATH=ROOT, NUMBA_NUM_THREADS="1", OMP_WAIT_POLICY="PASSIVE")
    cmd = [sys.executable, "-m", "cases", "run", name, *CASES[name], "--set", "sample_dt=0",
           "--set", "output_dt=0", "--set", "progress_s=0", "--out", str(out)]
    if n > 1:
        cmd = [MPIEXEC, "-n", str(n)] + cmd
    r = subprocess.run(cmd, env=env, cwd=ROOT, timeout=120, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-3000:]
    series = {p: read_csv(out / p) for p in sorted(os.listdir(out)) if p.endswith(".csv")}
    return json.loads((out / "summary.json").read_text()), series


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    if not os.path.exists(MPIEXEC):
        pytest.skip("no mpiexec")
    tmp = tmp_path_factory.mktemp("mpi_scenes")
    return {name: {n: run_scene(tmp, name, n) for n in (1, 2)} for name in CASES}


def assert_same(a, b, what):
    assert np.allclose(a, b, rtol=1e-10, atol=1e-300), f"{what}: serial {a} vs -n 2 {b}"


@pytest.mark.mpi
@pytest.mark.parametrize("name", sorted(CASES))
def test_mpi_two_ranks_sample_the_moving_structure(runs, name):
    (s1, c1), (s2, c2) = runs[name][1], runs[name][2]
    assert s1["status"] == s2["status"] == "completed"
    assert s2["ranks"] == 2 and s2["steps"] == s1["steps"] == int(CASES[name][-1].split("=")[1])
    assert sorted(c1) == sorted(c2)
    for fname in c1:
        assert sorted(c1[fname]) == sorted(c2[fname]), f"{fname}: columns differ"
        for col in c1[fname]:
            if col not in TIMING:
                assert_same(c1[fname][col], c2[fname][col], f"{fname}:{col}")
    m1, m2 = s1["metrics"], s2["metrics"]
    assert sorted(m1) == sorted(m2)
    for k in m1:
        if k in TIMING:
            continue
        if m1[k] is None or m2[k] is None:  # NaN (null): a run short of the scene's metrics window
            assert m1[k] is None and m2[k] is None, f"metric {k}: serial {m1[k]} vs -n 2 {m2[k]}"
        else:
            assert_same(m1[k], m2[k], f"metric {k}")
    # the structure-derived samples moved away from the built (initial) state
    g = c2["gauges.csv"]
    if name == "cylinder-drop":
        assert m2["stress_bottom_max"] > 1e6          # 0 when rank 0 read its unmoved ring
        assert np.ptp(g["v_ring"]) > 0
    else:
        assert m2["substeps"] >= 1 and g["substeps"][0] == 0
    if name == "plate-hydrostatic":
        e = c2["energy.csv"]
        assert {"structure_kinetic", "structure_internal", "structure_gravity"} <= set(e)
        assert np.max(e["structure_internal"]) > 0


@pytest.mark.mpi
@pytest.mark.parametrize("name, args", [
    ("cantilever", ["--set", "n_elements=4", "--t-end", "0.05"]),
    ("ring", ["--set", "n_elements=58", "--t-end", "0.002"]),
])
def test_mpi_structure_alone_gives_the_one_process_summary(tmp_path, name, args):
    """A structure alone runs whole on every rank and rank 0 records it; the metrics used to be
    computed on every rank from series only rank 0 holds (KeyError 'gauges.csv' on rank 1, no
    summary)."""
    if not os.path.exists(MPIEXEC):
        pytest.skip("no mpiexec")
    env = dict(os.environ, PYTHONPATH=ROOT, NUMBA_NUM_THREADS="1", OMP_WAIT_POLICY="PASSIVE")
    summaries = []
    for n in (1, 2):
        out = tmp_path / f"n{n}"
        cmd = [sys.executable, "-m", "cases", "run", name, *args, "--set", "output_dt=0",
               "--set", "progress_s=0", "--out", str(out)]
        if n > 1:
            cmd = [MPIEXEC, "-n", str(n)] + cmd
        r = subprocess.run(cmd, env=env, cwd=ROOT, timeout=120, capture_output=True, text=True)
        assert r.returncode == 0, r.stderr[-3000:]
        summaries.append(json.loads((out / "summary.json").read_text()))
        assert not list(out.glob("*.tmp"))
    s1, s2 = summaries
    assert s1["status"] == s2["status"] == "completed" and s1["steps"] == s2["steps"] > 0
    # the same numbers (the eigen-solve starts from a vector of a fixed seed: ARPACK's own
    # random start moved the ring's n = 3 frequency by 1e-8 from run to run)
    assert s1["metrics"] == s2["metrics"] and len(s1["metrics"]) >= 3


@pytest.mark.mpi
def test_mpi_an_unwritable_output_folder_stops_every_rank(tmp_path):
    """The folder checks run on rank 0 and their verdict is broadcast: every rank stops with
    the message (a refusal on rank 0 alone would leave the others in the build)."""
    if not os.path.exists(MPIEXEC) or not os.path.isdir("/proc/self"):
        pytest.skip("no mpiexec or no /proc")
    env = dict(os.environ, PYTHONPATH=ROOT, NUMBA_NUM_THREADS="1", OMP_WAIT_POLICY="PASSIVE")
    r = subprocess.run([MPIEXEC, "-n", "2", sys.executable, "-m", "cases", "run", "hydrostatic", "--out",
                        "/proc", "--t-end", "0"], env=env, cwd=ROOT, timeout=60, capture_output=True, text=True)
    assert r.returncode == 2, r.stderr[-2000:]
    assert "cannot write into the output folder /proc" in r.stderr


def test_fluid_rank_estimates_the_agreed_step(tmp_path):
    """Under mpiexec the fluid rank's next-step estimate (the progress line's dt, the runner's
    reading) takes the limit the structure sends with its motion: with subcycle = false it
    was the fluid's own limit, 72 x the steps taken over 200 windows (review helper). The
    estimates add up to the steps taken, on each rank, as in one process."""
    if not os.path.exists(MPIEXEC):
        pytest.skip("no mpiexec")
    env = dict(os.environ, PYTHONPATH=ROOT, NUMBA_NUM_THREADS="1", OMP_WAIT_POLICY="PASSIVE")
    script = os.path.join(ROOT, "tests", "coupling", "mpi_dt_estimate.py")
    r = subprocess.run([MPIEXEC, "-n", "2", sys.executable, script, str(tmp_path / "dt")], env=env, cwd=ROOT,
                       timeout=120, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-3000:]
    for rank in (0, 1):
        fluid, est, taken = (tmp_path / f"dt.{rank}").read_text().split()
        assert fluid == ("True" if rank == 0 else "False")
        assert abs(float(est) / float(taken) - 1) < 1e-12, (rank, est, taken)
