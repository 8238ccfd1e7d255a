"""Command line: python -m cases list | run SCENE | report SCENE | show SCENE."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .scene import ConfigError


def _parse_sets(items) -> dict:
    out = {}
    for item in items or []:
        if "=" not in item:
            raise ConfigError(f"--set expects key=value, got {item!r}")
        k, v = item.split("=", 1)
        _put(out, k.strip().replace("-", "_"), v.strip(), f"--set {item}")
    return out


def _same(a: str, b: str) -> bool:
    """Two command-line texts of one value ('0.1' and '0.10' are the same number)."""
    try:
        return a == b or float(a) == float(b)
    except ValueError:
        return False


def _put(values: dict, key: str, value: str, given: str) -> None:
    """values[key] = value, refusing a second, different value of the same parameter (which
    one was meant is not for the program to guess)."""
    if key in values and not _same(values[key], value):
        raise ConfigError(f"parameter '{key}': value {value!r} ({given}) differs from {values[key]!r} "
                          f"given elsewhere on the command line; allowed: one value per parameter")
    values[key] = value


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m cases", description=__doc__)
    sub = ap.add_subparsers(dest="cmd", required=True)
    sub.add_parser("list", help="list the scenes")
    sh = sub.add_parser("show", help="a scene's parameters, defaults and ranges")
    sh.add_argument("scene")
    r = sub.add_parser("run", help="run a scene")
    r.add_argument("scene")
    r.add_argument("--out", default=None,
                   help="output folder (default runs/SCENE; with --restart the restart file's folder)")
    r.add_argument("--set", action="append", metavar="KEY=VALUE", help="set a parameter (repeatable)")
    r.add_argument("--dx", default=None, help="particle spacing [m] (same as --set dx=...)")
    r.add_argument("--t-end", default=None, help="end time [s] (same as --set t_end=...)")
    r.add_argument("--restart", default=None, help="continue from a restart.npz")
    r.add_argument("--quiet", action="store_true", help="no progress line")
    r.add_argument("--canonical", action="store_true",
                   help="sums in global-id order: the same bits on any rank count, one process "
                        "included (about 1.5-2.2 x slower; default: symmetric pair loops, round-off "
                        "agreement)")
    rep = sub.add_parser("report", help="error against run time over several resolutions")
    rep.add_argument("scene")
    rep.add_argument("--dx", default=None, help="comma-separated spacings")
    rep.add_argument("--values", default=None, help="comma-separated values of the scene's report parameter")
    rep.add_argument("--set", action="append", metavar="KEY=VALUE")
    rep.add_argument("--out", default=None)
    rep.add_argument("--rerun", action="store_true",
                     help="run every resolution again (default: reuse finished runs in --out)")
    args = ap.parse_args(argv)

    from .scenes import get, registry
    try:
        if args.cmd == "list":
            for name, sc in sorted(registry().items()):
                print(f"{name:20s} {sc.summary}")
            return 0
        try:
            scene = get(args.scene)
        except KeyError as exc:  # only the lookup: any other KeyError is a bug with a traceback
            raise ConfigError(exc.args[0]) from None
        if args.cmd == "show":
            for p in scene.all_params().values():
                print(f"{p.name:16s} {p.default!r:>12}  {p.doc}  ({p.allowed()})")
            return 0
        if args.cmd == "run":
            from .runner import RunFailed, Terminated, run
            values = _parse_sets(args.set)
            if args.dx is not None:
                _put(values, "dx", args.dx.strip(), f"--dx {args.dx}")
            if args.t_end is not None:
                _put(values, "t_end", args.t_end.strip(), f"--t-end {args.t_end}")
            if args.out is not None:
                if not args.out.strip():
                    raise ConfigError("--out: an empty folder name; allowed: a folder path")
                out = Path(args.out)
            elif args.restart is not None:  # a continued run goes on in its own folder
                out = Path(args.restart).parent
            else:
                out = Path(f"runs/{scene.name}")
            if args.canonical:
                import os
                os.environ["FLUID_CANONICAL"] = "1"  # read by every ParallelSolver (fluid/parallel.py)
            try:
                summary = run(scene, values, out, restart=args.restart, quiet=args.quiet)
            except RunFailed as exc:
                print(f"error: {exc}", file=sys.stderr)
                return 3
            except KeyboardInterrupt as exc:
                # the record the runner wrote for this run; a summary.json in ``out`` without it
                # is an earlier run's (a Ctrl-C while the scene is built leaves the folder as it was)
                where = getattr(exc, "run_record", None)
                print("\ninterrupted: " + (f"the run's record is in {where}" if where is not None
                                           else "before the first step, no record of this run written"
                                                + (f" (the summary.json in {out} is an earlier run's)"
                                                   if (Path(out) / "summary.json").exists() else "")),
                      file=sys.stderr)
                return 143 if isinstance(exc, Terminated) else 130
            counts = ", ".join(f"{summary[k]} {k}" for k in ("particles", "elements") if summary[k])
            print(f"{scene.name}: {counts}, {summary['ranks']} rank(s), {summary['steps']} steps, "
                  f"{summary['wall_s']:.1f} s wall")
            for k, v in summary["metrics"].items():
                print(f"  {k:24s} {v:.4g}")
            if summary["message"]:  # a stop at max_steps before t_end, NaN metrics, a late signal
                print(f"note: {summary['message']}")
            print(f"output: {out.resolve()} (summary.json, config.json, *.csv, *.pvd for ParaView)")
            return 0
        if args.cmd == "report":
            from .report import report
            values = None  # strings: report() parses and checks every one before the first run
            if args.dx is not None and args.values is not None:
                raise ConfigError("report takes --dx or --values, not both")
            if args.dx is not None and scene.report_param != "dx":
                raise ConfigError(f"scene '{scene.name}' reports over '{scene.report_param}', not dx: "
                                  f"use --values")
            text = args.dx if args.dx is not None else args.values
            if text is not None:
                values = [v.strip() for v in text.split(",")]
            if args.out is not None and not args.out.strip():
                raise ConfigError("--out: an empty folder name; allowed: a folder path")
            out = Path(args.out or f"runs/report-{scene.name}")
            try:
                failed = []
                rows = report(scene, values, _parse_sets(args.set), out, rerun=args.rerun, failed=failed)
            except KeyboardInterrupt as exc:
                from .runner import Terminated
                print(f"\ninterrupted: the finished runs in {out} are kept; the same command resumes "
                      f"(it reuses them)", file=sys.stderr)
                return 143 if isinstance(exc, Terminated) else 130
            if not rows:
                print(f"error: every run of the report failed (their summaries in {out} say why); "
                      f"no report written", file=sys.stderr)
                return 3
            if failed:  # a script sees from the exit status that the table lacks runs
                print(f"error: {len(failed)} of {len(failed) + len(rows)} runs of the report gave no row "
                      f"(named after the table and under 'failed' in {out / 'report.json'})", file=sys.stderr)
                return 3
            return 0
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 1


def main_mpi(argv=None) -> int:
    """main() under mpiexec: a rank that raises aborts every rank with its message (no hang);
    ranks other than 0 print nothing to stdout."""
    import os
    if not any(int(os.environ.get(k, "1") or 1) > 1 for k in ("PMI_SIZE", "OMPI_COMM_WORLD_SIZE")):
        return main(argv)
    from mpi4py import MPI
    if MPI.COMM_WORLD.size == 1:
        return main(argv)
    from fluid.parallel import abort_on_error
    if MPI.COMM_WORLD.rank > 0:
        sys.stdout = open(os.devnull, "w")
    with abort_on_error(MPI.COMM_WORLD):
        return main(argv)


if __name__ == "__main__":
    try:
        sys.exit(main_mpi())
    except BrokenPipeError:  # `python -m cases show SCENE | head`: the reader left, not an error
        import os
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        sys.exit(0)
