"""What the run-contract tests share: the command line in a subprocess, a tiny hydrostatic run."""
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
#: a hydrostatic run of a few steps that writes restart files and frames
BASE = {"dx": 0.05, "t_end": 0.05, "restart_dt": 0.02, "output_dt": 0.02, "progress_s": 0.0}


def cli(*args, cwd=ROOT):
    """``python -m cases ARGS`` in a subprocess (this checkout on the path)."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run([sys.executable, "-m", "cases", *map(str, args)], cwd=cwd, capture_output=True,
                          text=True, timeout=120, env=env)
