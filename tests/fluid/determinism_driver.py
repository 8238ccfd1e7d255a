"""For tests/fluid/test_determinism.py: python determinism_driver.py OUT.npz [canonical]

A few steps of each family of compiled loops (2D and 3D, cubic spline and Wendland C2, XSPH,
Shepard, the symmetric half-list loops and the canonical row-by-row ones of a distributed run
on one rank), the states written to OUT; with ``canonical`` the canonical dam break alone."""
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from cases.scenes import get  # noqa: E402

out = {}


def run(tag, name, steps, canonical=False, **values):
    scene = get(name)
    s = scene.build(scene.resolve(values)).solver
    if canonical:
        from mpi4py import MPI
        from fluid.parallel import ParallelSolver
        s = ParallelSolver.from_serial(s, MPI.COMM_SELF, canonical=True)
    for _ in range(steps):
        s.step()
    st = s.state()
    for k in ("p_x", "p_v", "p_rho"):
        out[f"{tag} {k}"] = np.asarray(st[k])


run("dam-break canonical", "dam-break", 60, canonical=True, dx=0.01143, xsph=0.5)
if sys.argv[2:] != ["canonical"]:
    run("dam-break xsph shepard", "dam-break", 60, dx=0.01143, xsph=0.5, shepard_every=20)
    run("dam-break-3d", "dam-break-3d", 30, dx=0.0142875)
    run("stokes-73.5", "stokes-73.5", 60, dx=0.5)
    run("stokes-73.5-3d", "stokes-73.5-3d", 20, dx=1.0)
np.savez(sys.argv[1], **out)
