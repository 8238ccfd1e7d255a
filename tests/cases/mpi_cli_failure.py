"""`python -m cases run` under mpiexec with an unexpected error on one rank (not a stability
error) at a given step: tests/cases/test_cli_robustness.py checks that every rank ends."""
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from mpi4py import MPI  # noqa: E402

import cases.fluid_model as fm  # noqa: E402
from cases.__main__ import main_mpi  # noqa: E402

_step = fm.FluidModel.step


def step(self):
    _step(self)
    if MPI.COMM_WORLD.rank == 1 and self.solver.steps == 3:
        raise RuntimeError("injected failure on rank 1")


fm.FluidModel.step = step
sys.exit(main_mpi(sys.argv[1:]))
