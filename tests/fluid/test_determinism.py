"""The same bits whether numba compiled the loops in this process or loaded them from its cache.

numba caches compiled code (``cache=True``) and a process that finds it there loads it
instead of compiling; with parallel=True and some fast-math flags the two codes have been
seen to differ (fluid/forces.py, ROW_OPTS), and then so do the last bits of a run: a run
continued in a new process against the uninterrupted one, one rank count against another.
The driver runs every loop family twice, each in a fresh process: first with an empty cache
(everything compiled), then with the cache that run left (everything loaded).

The number of numba threads: the canonical sums (each row its own list, in list order) give
the same bits on 1 and 2 threads; the symmetric loops do not promise that (each thread's
chunk scatters into its own buffer, and the buffers are merged in chunk order).
"""
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
DRIVER = Path(__file__).with_name("determinism_driver.py")


def test_compiled_and_cached_loops_give_the_same_bits(tmp_path):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"), NUMBA_NUM_THREADS="1",
               PYTHONPATH=str(ROOT))
    runs = {}
    for which in ("compiled", "cached"):
        out = tmp_path / f"{which}.npz"
        subprocess.run([sys.executable, str(DRIVER), str(out)], cwd=ROOT, env=env, check=True,
                       timeout=600)
        with np.load(out) as f:
            runs[which] = {k: f[k] for k in f.files}
    assert any((tmp_path / "cache").rglob("*.nbc"))  # the second run had a cache to load
    a, b = runs["compiled"], runs["cached"]
    assert a.keys() == b.keys() and len(a) == 15
    differ = [k for k in a if not np.array_equal(a[k], b[k])]
    assert not differ, differ


def test_canonical_sums_do_not_depend_on_the_thread_count(tmp_path):
    runs = []
    for threads in ("1", "2"):
        env = dict(os.environ, NUMBA_NUM_THREADS=threads, PYTHONPATH=str(ROOT))
        out = tmp_path / f"t{threads}.npz"
        subprocess.run([sys.executable, str(DRIVER), str(out), "canonical"], cwd=ROOT, env=env,
                       check=True, timeout=600)
        with np.load(out) as f:
            runs.append({k: f[k] for k in f.files})
    assert len(runs[0]) == 3
    assert all(np.array_equal(runs[0][k], runs[1][k]) for k in runs[0])
