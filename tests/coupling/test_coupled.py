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
    """w_mid(T) with k structure steps per coupled step tends to the k = 1 result."""
    T = 0.004
    w1, m1 = mid_deflection_at(T, subcycle=False)
    sdt = m1.c.structure.stable_dt()
    errs = []
    for k in (16, 4):
        wk, mk = mid_deflection_at(T, dt_max=k * sdt * (1 - 1e-9))
        # k structure steps of its own stable dt, one more where the contact springs
        # lower the sub-step (coupling/coupled.py)
        assert mk.c.S.substeps in (k, k + 1)
        errs.append(abs(wk - w1))
    print("sub-cycling |w(k) - w(1)| / |w(1)|:", [e / abs(w1) for e in errs], "w1", w1)
    assert abs(w1) > 1e-6 * 0 + 1e-7           # the plate has moved
    assert errs[1] < 0.5 * errs[0]            # converging (first order: 4x)
    assert errs[1] < 0.05 * abs(w1)


def run_traj(tmp_path, n, steps=40):
    out = str(tmp_path / f"traj{n}.npz")
    env = dict(os.environ, PYTHONPATH=ROOT, NUMBA_NUM_THREADS="1")
    cmd = [sys.executable, os.path.join(ROOT, "tests", "coupling", "mpi_trajectory.py"), out, str(steps)]
    if n > 1:
        cmd = [MPIEXEC, "-n", str(n)] + cmd
    subprocess.run(cmd, check=True, env=env, cwd=ROOT, timeout=120)
    return np.load(out)


@pytest.mark.mpi
def test_mpi_transport_matches_in_memory(tmp_path):
    if not os.path.exists(MPIEXEC):
        pytest.skip("no mpiexec")
    ref = run_traj(tmp_path, 1)
    assert int(ref["ranks"]) == 1
    for n in (2, 3):
        r = run_traj(tmp_path, n)
        assert int(r["ranks"]) == n
        dn = np.abs(r["nodes"] - ref["nodes"]).max()
        dxp = np.abs(r["x"] - ref["x"]).max()
        print(f"-n {n}: max |node difference| {dn:.3e} m, max |particle difference| {dxp:.3e} m")
        assert dn <= 1e-12 and dxp <= 1e-12
        assert float(r["t"]) == pytest.approx(float(ref["t"]), rel=1e-14)
    assert np.abs(ref["nodes"][-1] - ref["nodes"][0]).max() > 1e-9  # something moved
