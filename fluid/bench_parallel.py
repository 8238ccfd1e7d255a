"""Strong-scaling benchmark of the distributed fluid (not a test).

    python -m fluid.bench_parallel [--n2d 400000] [--n3d 200000] [--steps 20] [--ranks 1,2]
                                   [--canonical]

For each case it starts ``mpiexec -n R`` of itself (worker mode) with NUMBA_NUM_THREADS=1
(one core per rank), builds the dam break (2D, or 3D) with the spacing that gives about the
requested particle count, takes a few warm-up steps (compilation, first list build), then
times ``--steps`` steps. Reported per rank count: seconds per step, parallel efficiency
E = t_1 / (R t_R), halo copies per rank, and the seconds in communication (halo exchange +
reductions, including the waiting that load imbalance causes). The solver's default, the
half-list pair loops of fluid/symmetric.py; ``--canonical``: full lists summed in global-id
order (the same bits on any rank count).
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path


def worker(case: str, n_target: int, steps: int, warm: int, canonical: bool = False) -> None:
    from mpi4py import MPI

    from .bench import dam_break
    from .parallel import ParallelSolver, abort_on_error
    from .solver import FluidSolver

    comm = MPI.COMM_WORLD
    with abort_on_error(comm):
        # the dam break of fluid/bench.py (about n_target fluid particles), built on every
        # rank, then each rank keeps its share
        cfg, P = dam_break(2 if case == "2d" else 3, n_target)
        S = ParallelSolver.from_serial(FluidSolver(cfg, P), comm, canonical=canonical)
        for _ in range(warm):
            S.step()
        H = S.search.halo
        c0 = H.comm_time + S.t_reduce
        comm.Barrier()
        t0 = time.perf_counter()
        for _ in range(steps):
            S.step()
        comm.Barrier()
        wall = time.perf_counter() - t0
        st = S.stats()
        st["t_comm_s"] = H.comm_time + S.t_reduce - c0
        st["builds"] = S.search.builds
        all_st = comm.gather(st, root=0)
        n_all = S.n_particles  # collective: every rank
        if comm.rank == 0:
            print("RESULT " + json.dumps({"case": case, "ranks": comm.size, "n": n_all,
                                          "dx": cfg.dx, "steps": steps, "wall_s": wall,
                                          "s_per_step": wall / steps, "ranks_stats": all_st}))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m fluid.bench_parallel", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n2d", type=int, default=400_000)
    ap.add_argument("--n3d", type=int, default=200_000)
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--warm", type=int, default=3)
    ap.add_argument("--ranks", default="1,2")
    ap.add_argument("--worker", nargs=2, metavar=("CASE", "N"))
    ap.add_argument("--canonical", action="store_true",
                    help="full lists summed in global-id order (fluid/parallel.py)")
    ap.add_argument("--json", default=None, help="write the results here")
    args = ap.parse_args(argv)
    if args.worker:
        worker(args.worker[0], int(args.worker[1]), args.steps, args.warm, args.canonical)
        return 0
    root = Path(__file__).resolve().parents[1]
    mpiexec = str(Path(sys.executable).with_name("mpiexec"))
    env = dict(os.environ, PYTHONPATH=str(root), NUMBA_NUM_THREADS="1", OMP_WAIT_POLICY="PASSIVE")
    results = []
    for case, n in (("2d", args.n2d), ("3d", args.n3d)):
        if n <= 0:
            continue
        base = None
        for R in [int(r) for r in args.ranks.split(",")]:
            cmd = [mpiexec, "-n", str(R), sys.executable, "-m", "fluid.bench_parallel", "--worker", case,
                   str(n), "--steps", str(args.steps), "--warm", str(args.warm)] + (["--canonical"] if args.canonical else [])
            p = subprocess.run(cmd, cwd=root, env=env, capture_output=True, text=True)
            line = [ln for ln in p.stdout.splitlines() if ln.startswith("RESULT ")]
            if p.returncode or not line:
                print(f"{case} {R} ranks failed:\n{p.stderr[-2000:]}", file=sys.stderr)
                return 1
            res = json.loads(line[0][7:])
            base = base or res["s_per_step"] * R if R == 1 else base
            res["efficiency"] = (base / (R * res["s_per_step"])) if base else float("nan")
            results.append(res)
            rs = res["ranks_stats"]
            halo = sum(s["n_halo"] for s in rs) / len(rs)
            comm_s = max(s["t_comm_s"] for s in rs) / res["steps"]
            res["canonical"] = args.canonical
            print(f"{case}: {res['n']:8d} particles  {R} rank(s)  {res['s_per_step'] * 1e3:8.1f} ms/step  "
                  f"efficiency {res['efficiency'] * 100:5.1f} %  halo/rank {halo:8.0f} "
                  f"({halo / max(res['n'] / R, 1) * 100:4.1f} % of the local rows)  "
                  f"comm {comm_s * 1e3:6.1f} ms/step ({comm_s / res['s_per_step'] * 100:4.1f} %)  "
                  f"imbalance {max(s['imbalance'] for s in rs) * 100:4.1f} %  "
                  f"interior rows (overlapped) {sum(s.get('n_interior', 0) for s in rs) / max(res['n'], 1) * 100:4.1f} %",
                  flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
