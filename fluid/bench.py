"""Benchmark (not a test): whole fluid steps of the 2D and 3D dam break at >= 100k particles.

    python -m fluid.bench [--threads N] [--steps S] [--n2d N] [--n3d N] [--full-lists]

Prints particles, neighbours per particle (within the kernel support), particle-steps/s and
pair interactions/s per core (neighbour rebuilds amortised over the timed steps; also per CPU
second of the process, which stays meaningful when other jobs share the cores), then one
JSON line per case with the keys dim, particles, neighbours, threads, particle_steps_per_s,
pair_interactions_per_s (per core), and loops ("symmetric" or "full"), so the figures can be
tracked over time. A pair
interaction is one row's term from one neighbour: the symmetric loops (the default,
symmetric.py) compute both terms of a pair at once and count two. ``--full-lists``: the
row-by-row loops of forces.py (a distributed run's ``canonical`` sums) instead.
"""
from __future__ import annotations

import argparse
import json
import math
import time

import numpy as np


def dam_break(dim: int, n_target: int):
    """The dam-break column (width a, height 2a, 3D: depth a) in a tank 4a long, at the spacing
    that gives about n_target fluid particles."""
    from .eos import TAIT
    from .geometry import box_walls, lattice
    from .hydrostatic import initialise
    from .particles import Kind, Particles
    from .solver import FluidConfig

    a = 0.5
    vol = a * 2 * a * (a if dim == 3 else 1.0)
    dx = (vol / n_target) ** (1.0 / dim)
    hi_w = (a, 2 * a, a)[:dim]
    hi_t = (4 * a, 3 * a, a)[:dim]
    water = lattice((0,) * dim, hi_w, dx, dim)
    walls = box_walls((0,) * dim, hi_t, dx, dim, 2)
    n = len(water) + len(walls)
    P = Particles(n)
    P.x[: len(water)] = water
    P.x[len(water):n] = walls
    P.x0[:n] = P.x[:n]
    P.kind[: len(water)] = Kind.FLUID
    P.kind[len(water):n] = Kind.BOUNDARY
    P.gid[:n] = np.arange(n)
    c0 = 10 * math.sqrt(2 * 9.81 * 2 * a)
    cfg = FluidConfig(dim=dim, dx=dx, c0=c0, alpha=0.02, delta=0.1)
    initialise(P, dx, dim - 1, cfg.g, TAIT, cfg.rho0, cfg.c0, cfg.gamma, dim)
    return cfg, P


def interacting_pairs(S) -> int:
    """Pairs of the lists closer than the kernel support (what a step really computes: a wall
    row lists its fluid neighbours only, so no wall-wall pair is counted)."""
    P = S.P
    n = P.n_local
    starts, nbr = S.search.nbr_start, S.search.nbr
    i = np.repeat(np.arange(n), np.diff(starts[: n + 1]))
    d = P.x[i] - P.x[nbr[: len(i)]]
    return int(np.count_nonzero(np.einsum("ij,ij->i", d, d) < (2 * S.h) ** 2))


def bench(dim: int, n_target: int, steps: int, threads: int, full_lists: bool = False) -> dict:
    from .solver import FluidSolver

    class Solver(FluidSolver):
        symmetric = not full_lists

    cfg, P = dam_break(dim, n_target)
    S = Solver(cfg, P)
    for _ in range(5):  # compile and warm up
        S.step()
    builds0 = S.search.builds
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(steps):
        S.step()
    wall = time.perf_counter() - t0
    cpu = time.process_time() - c0  # CPU time of all threads: the figure on a shared machine
    n = S.n_particles
    pairs = interacting_pairs(S)
    nb = pairs / n
    ps = n * steps / wall
    return {"dim": dim, "particles": n, "neighbours": round(nb, 2), "threads": threads,
            "particle_steps_per_s": ps / threads, "pair_interactions_per_s": pairs * steps / wall / threads,
            "pair_interactions_per_cpu_s": pairs * steps / cpu,
            "rebuilds": S.search.builds - builds0, "steps": steps, "wall_s": wall, "cpu_s": cpu}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m fluid.bench", description=__doc__)
    ap.add_argument("--threads", type=int, default=1, help="numba threads (per-core figures divide by it)")
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--n2d", type=int, default=100_000, help="fluid particles of the 2D case")
    ap.add_argument("--n3d", type=int, default=100_000, help="fluid particles of the 3D case")
    ap.add_argument("--full-lists", action="store_true",
                    help="the row-by-row loops of forces.py instead of the symmetric ones")
    args = ap.parse_args(argv)
    import numba
    if not 1 <= args.threads <= numba.config.NUMBA_NUM_THREADS:
        ap.error(f"--threads: value {args.threads}; allowed: 1 to {numba.config.NUMBA_NUM_THREADS} (numba's "
                 f"thread pool, NUMBA_NUM_THREADS)")
    for name in ("steps", "n2d", "n3d"):
        if getattr(args, name) < 1:
            ap.error(f"--{name}: value {getattr(args, name)}; allowed: >= 1")
    numba.set_num_threads(args.threads)
    rows = []
    for dim, n in ((2, args.n2d), (3, args.n3d)):
        r = bench(dim, n, args.steps, args.threads, args.full_lists)
        rows.append(r)
        print(f"{dim}D dam break: {r['particles']} particles, {r['neighbours']:.1f} neighbours, "
              f"{r['threads']} thread(s): {r['particle_steps_per_s'] / 1e6:.3f} M particle-steps/s/core, "
              f"{r['pair_interactions_per_s'] / 1e6:.1f} M pair interactions/s/core "
              f"({r['rebuilds']} list rebuilds in {r['steps']} steps; per CPU second "
              f"{r['pair_interactions_per_cpu_s'] / 1e6:.1f} M, the figure when other jobs share "
              f"the cores)", flush=True)
    for r in rows:
        print(json.dumps({**{k: r[k] for k in ("dim", "particles", "neighbours", "threads",
                                               "particle_steps_per_s", "pair_interactions_per_s")},
                          "loops": "full" if args.full_lists else "symmetric"}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
