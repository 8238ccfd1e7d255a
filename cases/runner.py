"""The scene runner: the run contract of every scene.

``run(scene, values, out)`` resolves the parameters, builds the model, advances it to t_end and
writes into ``out``: config.json (rerunnable), summary.json, one CSV per recorded series
(gauges.csv first), ParaView series (NAME.pvd + NAME/*.vtu), restart.npz at restart_dt.
An unstable run writes last_good.npz, a last frame and a summary with status "unstable",
then stops with its message. A Ctrl-C (the step in progress finishes first) or an unexpected
error writes a summary with status "interrupted" or "failed" and the error, and restart.npz of
the last step's end (or last_good.npz when stopped inside a step), then re-raises. A finished
run's summary has status "completed". The summary lists the run's files (``files``) and is
written with status "running" before the first step and again as each series starts; once the
model is built (a refused or failed build leaves the folder as it was) a new run removes the
files the earlier run's summary lists, and nothing a run of this program did not write. A
SIGTERM is handled as a Ctrl-C. ``restart`` continues a saved state: only run-control parameters (RUN_PARAMS: t_end,
intervals, max_steps) may then differ from the saved ones, and not to an end the state is past.
config.json and the summary name the run (``run_id``, kept by a continuation): a continuation
keeps the earlier ParaView frames only in a folder whose config.json names its run.
"""
from __future__ import annotations

import json
import math
import signal
import sys
import threading
import time
import uuid
import zipfile
from pathlib import Path

import numba
import numpy as np

from . import output
from .provenance import code_digest
from .scene import RUN_PARAMS, ConfigError, Scene

RESTART_FILE = "restart.npz"
#: the message of the summary written while a run is in progress (status "running")
RUNNING = ("in progress, or stopped without writing its record: killed (SIGKILL, the system's "
           "out-of-memory killer), also one rank of an mpiexec run (its message, if any, is on stderr)")


class RunFailed(RuntimeError):
    """A run stopped before t_end; the message says why and where the last good state is."""


def _is_root() -> bool:
    try:
        from mpi4py import MPI
        return MPI.COMM_WORLD.rank == 0 if MPI.Is_initialized() else True
    except ImportError:  # pragma: no cover
        return True


class Progress:
    """One progress line: step, t, dt, steps/s, ETA (carriage return on a terminal)."""

    def __init__(self, t_end: float, every_s: float, stream=None):
        self.t_end, self.every = t_end, every_s
        self.stream = sys.stderr if stream is None else stream  # the one in use now (pytest swaps it)
        self.t0 = self.last = time.perf_counter()
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.steps0 = None

    def building(self, name: str) -> None:
        """One line before the scene is built (a large scene, or the first run's compilation of
        the numba kernels, takes a while before the first step)."""
        if self.every > 0:
            self.stream.write(f"{name}: building the scene (the first run also compiles the numba "
                              f"kernels, cached for later runs)\n")
            self.stream.flush()

    def begin(self, name: str, sizes: dict, t: float, dt: float) -> None:
        """The run's size before its first step: rows, ranks and the step count that the first
        dt gives (dt changes as the run goes; a run of days shows as such before it starts).
        The rates and the ETA count from here, not from the build."""
        self.t0 = self.last = time.perf_counter()
        if self.every <= 0:
            return
        counts = ", ".join(f"{n} {k}" for k, n in sizes.items() if k != "ranks" and n) or "no rows"
        left = max(self.t_end - t, 0.0)
        steps = f"about {left / dt:.3g} steps" if dt > 0 and math.isfinite(dt) else "steps unknown"
        self.stream.write(f"{name}: {counts}, {sizes['ranks']} rank(s); t {t:.5g} -> {self.t_end:.5g} s "
                          f"at dt {dt:.3e} s: {steps}\n")
        self.stream.flush()

    def note(self, text: str) -> None:
        """A line of its own (a warning before the run)."""
        if self.every > 0:
            self.stream.write(text + "\n")
            self.stream.flush()

    def update(self, model, force: bool = False, final: bool = False) -> None:
        """The line, at most every ``every_s`` (``force``: now); ``final``: the run has ended,
        the line says so instead of an ETA."""
        if self.every <= 0:
            return
        now = time.perf_counter()
        if self.steps0 is None:
            self.steps0, self.sim0 = model.steps, model.t
        if not force and now - self.last < self.every:
            return
        self.last = now
        el = max(now - self.t0, 1e-9)
        rate = (model.steps - self.steps0) / el
        sim_rate = (model.t - self.sim0) / el
        eta = (self.t_end - model.t) / sim_rate if sim_rate > 0 else math.inf
        if final:
            tail = f"ended after {el:.1f} s"
        elif math.isfinite(eta):
            tail = f"ETA {max(eta, 0.0):8.1f} s"
        else:  # no simulated time yet (the first step compiles the kernels)
            tail = "ETA      --"
        line = (f"step {model.steps:8d}  t {model.t:10.5g} s  dt {model.dt:9.3e} s  "
                f"{rate:8.1f} steps/s  {tail}")
        self.stream.write(("\r" + line) if self.tty else (line + "\n"))
        self.stream.flush()

    def done(self) -> None:
        if self.every > 0 and self.tty:
            self.stream.write("\n")


def run(scene: Scene, values: dict | None = None, out: str | Path = "runs/out",
        restart: str | Path | None = None, quiet: bool = False) -> dict:
    """Run ``scene`` with parameter ``values`` into ``out``; returns the summary dict."""
    values = dict(values or {})
    state = saved = None
    run_id = uuid.uuid4().hex[:16]  # names this run's records (config.json, summary, restarts)
    if restart is not None:
        state = _load_restart(Path(restart))
        saved = json.loads(str(state["r_config"]))
        if saved.get("scene") != scene.name:
            raise ConfigError(f"restart file {restart} is of scene '{saved.get('scene')}', not '{scene.name}'")
        values = _restart_values(scene, saved.get("parameters", {}), values, restart)
        run_id = saved.get("run_id") or run_id  # a continued run is the same run
    cfg = scene.resolve(values)
    clock = _saved_clock(state) if state is not None else None
    if clock is not None:  # before anything in ``out`` is touched
        _check_continuation(cfg, saved, *clock, restart)
    if not str(out).strip():
        raise ConfigError("output folder: an empty name; allowed: a folder path (a new or an earlier "
                          "run's folder)")
    out = Path(out)
    root = _is_root()
    earlier = None
    # a restart into the folder of the run it continues keeps that run's ParaView frames; any
    # other folder (another run's, or a new one) gets only the frames written from now on
    same_run = state is not None and _continues_folder(out, saved, restart)
    refused = None
    if root:  # the folder, before the build: one that cannot be written into stops here
        try:
            make_folder(out)
            _check_writable(out)
            earlier = _earlier_files(out)  # what the earlier run in ``out`` wrote (its summary says)
        except ConfigError as exc:
            refused = str(exc)
    refused = _from_root(refused)  # every rank stops alike (the others would wait in the build)
    run_id = _from_root(run_id)  # one name on every rank (a failing rank marks rank 0's record)
    if refused is not None:
        raise ConfigError(refused)
    t_wall0 = time.perf_counter()
    code = code_digest()  # the sources as the run starts (an edit during a long run is not its code)
    progress = Progress(cfg["t_end"], 0.0 if quiet or not root else cfg["progress_s"])
    progress.building(scene.name)
    # a continuation sums as the run it continues: canonical (rank-count independent) if that
    # run was (a continued --canonical run without the flag agreed to round-off only, silently)
    as_saved = state is not None and "r_canonical" in state and bool(state["r_canonical"])
    try:
        if as_saved:
            from fluid.parallel import canonical_sums
            with canonical_sums():
                model = scene.build(cfg)
        else:
            model = scene.build(cfg)
    except MemoryError as exc:  # the solvers' size check, or numpy refusing an allocation
        raise ConfigError(f"scene '{scene.name}' with these parameters does not fit in memory: "
                          f"{exc or 'out of memory while building'}") from None
    except ConfigError:
        raise
    except (ValueError, OverflowError, ZeroDivisionError) as exc:
        # a set-up the parameters' checks let through (a size of 1e300 ended in a traceback
        # from the lattice): one error line before any work, the folder as it was
        raise ConfigError(f"scene '{scene.name}' cannot be built with these parameters: "
                          f"{type(exc).__name__}: {exc}") from None
    if (cfg["restart_dt"] > 0 or state is not None) and not getattr(model, "restartable", True):
        raise ConfigError(f"scene '{scene.name}' cannot be restarted here (restart of coupled runs under "
                          f"mpiexec is not implemented): restart_dt must be 0 (is {cfg['restart_dt']!r}) "
                          f"and no --restart")
    if state is not None:  # before the folder is touched: a damaged file leaves it as it was
        _load_model_state(model, state, restart)
        if clock is None:  # a restart file that names its clock nowhere: checked once loaded
            _check_continuation(cfg, saved, float(model.t), float(model.steps), restart)
    config = {"scene": scene.name, "parameters": cfg, "run_id": run_id}
    files = set(earlier or ()) if same_run else set()  # this run's files, relative to ``out``
    files |= {"config.json", "summary.json"}
    if state is not None and root:  # the series a continuation carries on (they are rewritten)
        files |= set(json.loads(str(state["r_series"])))
        files |= {f"{n}.pvd" for n in json.loads(str(state["r_pvd"]))}
    if root:  # the model exists: the folder is this run's (a refused build left it as it was)
        (out / "summary.json").unlink(missing_ok=True)  # an earlier run's record is not this run's
        if not same_run:
            _remove_earlier_run(out, earlier, keep=Path(restart) if restart is not None else None)
        output.write_json(out / "config.json", config)
    threads = numba.get_num_threads()  # the symmetric pair loops' bits depend on it
    if state is not None and "r_canonical" in state and _fluid(model) is not None:
        if as_saved:
            progress.note(f"{scene.name}: continued with canonical sums, as the saved run (--canonical)")
        elif _canonical(model):
            progress.note(f"{scene.name}: continued with --canonical, the saved run without: the run agrees "
                          f"with the uninterrupted one to round-off, not bit for bit")
    if state is not None and "r_threads" in state and int(state["r_threads"]) != threads and _fluid(model) is not None \
            and not _canonical(model):
        progress.note(f"{scene.name}: continued on {threads} numba thread(s), saved on {int(state['r_threads'])}: "
                      f"the run agrees with the uninterrupted one to round-off, not bit for bit "
                      f"(NUMBA_NUM_THREADS={int(state['r_threads'])} or --canonical for the same bits)")
    short = scene.metrics_from(cfg)
    if cfg["t_end"] < short:
        progress.note(f"{scene.name}: t_end = {cfg['t_end']!r} s ends before {_digits(short, cfg['t_end'])} s, where the "
                      f"metrics' window has enough data: the metrics that need it will be NaN")

    series: dict[str, output.CsvSeries] = {}
    pvd: dict[str, output.PvdSeries] = {}
    next_sample = next_frame = next_restart = 0.0
    if state is not None:
        next_sample, next_frame, next_restart = (float(v) for v in state["r_next"])
        rec = json.loads(str(state["r_series"]))
        if root:
            for name, cols in rec.items():
                series[name] = output.CsvSeries(out / name, rows={c: np.asarray(v) for c, v in cols.items()})
            for name, entries in json.loads(str(state["r_pvd"])).items():
                pvd[name] = output.PvdSeries(out, name, entries=[tuple(e) for e in entries] if same_run else None)

    t_end = cfg["t_end"]
    max_steps = cfg["max_steps"]
    eps = 1e-9 * max(t_end, 1e-30)
    sizes = _sizes(model)  # collective over the ranks (counts are sums): every rank asks
    progress.begin(scene.name, sizes, float(model.t), float(model.dt))

    def wrote(name):
        """``name`` (relative to ``out``) is this run's: the summary lists it at once, so that
        the next run in ``out`` removes it even when this one is killed."""
        if name not in files:
            files.add(name)
            record("running", RUNNING, {}, sizes)

    def sample():
        for name, row in model.sample().items():
            if root:
                if name not in series:
                    series[name] = output.CsvSeries(out / name)
                    wrote(name)
                series[name].append({"t": model.t, **row})

    def frames():
        for fr in model.frames():
            if root:
                if fr.series not in pvd:
                    pvd[fr.series] = output.PvdSeries(out, fr.series)
                    wrote(f"{fr.series}.pvd")
                pvd[fr.series].write(model.t, fr)

    def save_restart(path):
        st = {"m_" + k: v for k, v in model.state().items()}
        st["r_next"] = np.array([next_sample, next_frame, next_restart])
        st["r_clock"] = np.array([float(model.t), float(model.steps)])  # checked before a continuation's build
        st["r_threads"] = np.array(threads)
        st["r_canonical"] = np.array(_canonical(model))
        st["r_config"] = np.array(json.dumps(config, default=output._jsonable))
        st["r_series"] = np.array(json.dumps({n: {c: v for c, v in s.data.items()} for n, s in series.items()}))
        st["r_pvd"] = np.array(json.dumps({n: p.entries for n, p in pvd.items()}))
        if root:
            output.save_npz(path, st)
            wrote(path.name)

    def record(status, message, metrics, counts=None):
        """Write the summary (root); ``counts``: the sizes if known (else collective)."""
        summary = {
            "scene": scene.name,
            "status": status,
            "message": message,
            "parameters": cfg,
            **(_sizes(model) if counts is None else counts),
            "canonical": _canonical(model),
            "threads": threads,
            "steps": int(model.steps),
            "t": float(model.t),
            "wall_s": time.perf_counter() - t_wall0,
            "code": code,
            "run_id": run_id,
            "metrics": metrics,
            "files": sorted(files),
        }
        if root:
            output.write_json(out / "summary.json", summary)
        return summary

    record("running", RUNNING, {}, sizes)

    status, message = "completed", ""
    phase = ["record"]  # "between": the model and the records are at one step's end (a restart may be written)
    sigint = _DeferredInterrupt()
    try:
        with sigint:
            try:
                while True:
                    phase[0] = "record"
                    if model.t >= next_sample - eps:
                        sample()
                        next_sample = _next(next_sample, cfg["sample_dt"], model.t)
                    if model.t >= next_frame - eps:
                        frames()
                        next_frame = _next(next_frame, cfg["output_dt"], model.t) if cfg["output_dt"] > 0 else math.inf
                    if cfg["restart_dt"] > 0 and model.t >= next_restart - eps:
                        next_restart = _next(next_restart, cfg["restart_dt"], model.t)
                        if model.steps > 0:
                            save_restart(out / RESTART_FILE)
                    if model.t >= t_end - eps:
                        break
                    if max_steps and model.steps >= max_steps:
                        message = (f"stopped at max_steps = {max_steps}, t = {model.t:.6g} s of "
                                   f"t_end = {t_end:.6g} s")
                        break
                    phase[0] = "step"
                    model.step()
                    phase[0] = "between"
                    sigint.check()  # a Ctrl-C during the step stops here, at the step's end
                    progress.update(model)
            except Exception as exc:  # the stability guards of every solver end here
                if type(exc).__name__ != "StabilityError":
                    raise
                status, message = "unstable", str(exc)
                if hasattr(model, "last_good_state"):
                    st = {"m_" + k: v for k, v in model.last_good_state().items()}  # collective with ranks
                    if root:
                        output.save_npz(out / "last_good.npz", st)
                        files.add("last_good.npz")
                    message += f"; last good state written to {out / 'last_good.npz'}"
            phase[0] = "end"
            sigint.check()  # a Ctrl-C while recording the last step
            if status == "completed" and hasattr(model, "finalize"):
                model.finalize()  # a coupled model's ranks close their last exchange together
            progress.update(model, force=True, final=True)
            progress.done()
            if not _from_root(_frame_written_at(pvd, model.t)):
                frames()  # the last state, also of an unstable run
            if status == "completed" and not _from_root(_sampled_at(series, model.t)):
                sample()
            for s in series.values():
                s.close()
            arrays = {n: s.arrays() for n, s in series.items()}
            metrics = {}
            if status == "completed" and cfg["t_end"] < short and not message:
                message = (f"t_end = {cfg['t_end']!r} s ends before {_digits(short, cfg['t_end'])} s, where the metrics' "
                           f"window has enough data: the metrics that need it are NaN")
            if status == "completed":
                view = getattr(model, "root_view", None)
                if view is None:  # every rank holds the whole model (a structure alone); only
                    # rank 0 records the series, so its metrics are everyone's
                    metrics = _from_root({k: float(v) for k, v in scene.metrics(model, arrays, cfg).items()}
                                         if root else {})
                else:  # a distributed model: the scene's metrics on rank 0, which holds the series
                    with view() as whole:
                        metrics = {k: float(v) for k, v in scene.metrics(model, arrays, cfg).items()} if whole else {}
                    metrics = _from_root(metrics)
                nan = sorted(k for k, v in metrics.items() if not math.isfinite(v))
                if nan and not message:
                    # (a level gauge that lost the surface, a window with too few samples: NaN
                    # metrics under 'completed' said nothing; a review helper's stress runs).
                    # A metric NaN by the scene's design gets the scene's reason (the elastic
                    # ring's slamming_cw_error_rel was said to lack data in every run)
                    other = [k for k in nan if k not in scene.nan_by_design]
                    parts = [f"{k} is NaN by design: {scene.nan_by_design[k]}" for k in nan
                             if k in scene.nan_by_design]
                    if other:
                        parts.insert(0, f"no value (NaN) for {', '.join(other[:6])}{', ...' if len(other) > 6 else ''}: "
                                        f"the data their windows need is not in this run (the scene's docstring says "
                                        f"what each needs)")
                    message = "; ".join(parts)
    except BaseException as exc:  # Ctrl-C or a bug: keep the record of the run, then re-raise
        if _world_size() > 1:
            # the record needs collective calls (counts, gathers) that the other ranks, still
            # stepping, will not make: this rank marks the record alone, then re-raises at once
            # so that abort_on_error ends every rank
            try:
                _mark_rank_failure(out, run_id, exc, model, t_wall0)
            except Exception:  # the rank's own error is the one to end with
                pass
            raise
        progress.done()
        for s in series.values():
            s.close()
        failed = "interrupted" if isinstance(exc, KeyboardInterrupt) else "failed"
        text = f"{failed} at step {model.steps}, t = {model.t:.6g} s: {type(exc).__name__}"
        text += f": {exc}" if str(exc) else ""
        text += _save_after_failure(model, phase[0], save_restart, out, root)
        if root and (out / "last_good.npz").exists():
            files.add("last_good.npz")
        record(failed, text, {})
        if root:  # what the command line names as this run's record (cases/__main__.py)
            exc.run_record = out / "summary.json"
        raise
    if sigint.hit is not None:  # after the last check: the run had ended, nothing was cut short
        late = f"{_DeferredInterrupt.SIGNALS[sigint.hit][2]} arrived after the last step, not acted on"
        message = f"{message}; {late}" if message else late
    summary = record(status, message, metrics)
    if status != "completed":
        raise RunFailed(message)
    return summary


RUN_CONTROL = tuple(p.name for p in RUN_PARAMS)


def _sizes(model) -> dict:
    """Particles, elements and ranks of a model (collective where the model is distributed)."""
    return {"particles": int(getattr(model, "n_particles", 0)),
            "elements": int(getattr(model, "n_elements", 0)),
            "ranks": int(getattr(model, "ranks", 1))}


def _load_restart(path: Path) -> dict:
    """The arrays of a restart file written by this runner, or a ConfigError saying why not."""
    try:
        state = output.load_npz(path)
    except FileNotFoundError:
        raise ConfigError(f"restart file {path} does not exist") from None
    except EOFError:
        raise ConfigError(f"cannot read restart file {path}: it is empty or cut short") from None
    except ValueError as exc:
        if "pickle" in str(exc):  # numpy's word for any file that is not an .npy/.npz archive
            raise ConfigError(f"cannot read restart file {path}: not an .npz archive of arrays "
                              f"(the {RESTART_FILE} a run writes at restart_dt)") from None
        raise ConfigError(f"cannot read restart file {path}: {exc}") from None
    except (OSError, zipfile.BadZipFile) as exc:
        raise ConfigError(f"cannot read restart file {path}: {exc}") from None
    missing = [k for k in ("r_config", "r_next", "r_series", "r_pvd") if k not in state]
    if missing:
        raise ConfigError(f"{path} is not a restart file of this program (it lacks {', '.join(missing)}; "
                          f"a last_good.npz holds only a model state): use a {RESTART_FILE} written at "
                          f"restart_dt")
    try:
        json.loads(str(state["r_config"]))["parameters"]
    except (ValueError, KeyError, TypeError):
        raise ConfigError(f"{path} is not a restart file of this program (its r_config is not a "
                          f"run configuration)") from None
    return state


def _restart_values(scene: Scene, saved: dict, values: dict, restart) -> dict:
    """The saved parameters with ``values`` laid over them; only run-control parameters
    (RUN_CONTROL: end time, intervals, step limit) may differ from the saved ones, the others
    define the saved state."""
    allp = scene.all_params()
    merged = {k: v for k, v in saved.items() if k not in scene.retired_params}
    for key, val in values.items():
        if key in RUN_CONTROL or key not in allp:  # an unknown key: scene.resolve names it
            merged[key] = val
            continue
        p = allp[key]
        new = p.parse(val) if isinstance(val, str) else p.check(val)
        old = saved.get(key, p.default)
        if new != old:
            raise ConfigError(
                f"parameter '{key}': value {val!r} differs from {old!r} of the saved state in {restart}; "
                f"with --restart only the run-control parameters may change: {', '.join(RUN_CONTROL)}")
        merged[key] = new
    return merged


def make_folder(out: Path) -> None:
    """The output folder ``out``, made if missing; ConfigError when it is a file or cannot be
    made (the runner and the report's one check)."""
    if out.exists() and not out.is_dir():
        raise ConfigError(f"output folder {out} is an existing file, not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"cannot create the output folder {out}: {exc.strerror or exc}") from None


def _check_writable(out: Path) -> None:
    """ConfigError unless a file can be made in the folder ``out`` (before the build)."""
    import tempfile
    try:
        with tempfile.NamedTemporaryFile(dir=out, prefix=".write-test-"):
            pass
    except OSError as exc:
        raise ConfigError(f"cannot write into the output folder {out}: {exc.strerror or exc}") from None


def _ours(out: Path) -> bool:
    """Whether ``out`` holds a run of this program (its config.json names a scene and a run)."""
    try:
        cfg = json.loads((out / "config.json").read_text())
    except (OSError, ValueError):
        return False
    return isinstance(cfg, dict) and "scene" in cfg and "parameters" in cfg


def _earlier_files(out: Path):
    """The files the earlier run in ``out`` wrote, as its summary lists them; None for a run of
    this program that left no list (killed before its first record, or written by a version
    that kept none); () for a folder that holds no run of this program."""
    try:
        summary = json.loads((out / "summary.json").read_text())
        listed = summary.get("files")
    except (OSError, ValueError, AttributeError):
        listed = None
    if not _ours(out):  # another program's summary.json names nothing of ours
        return ()
    if isinstance(listed, list) and all(isinstance(f, str) for f in listed):
        return tuple(listed)
    return None


def _remove_earlier_run(out: Path, files, keep: Path | None = None) -> None:
    """Remove what the earlier run in ``out`` wrote (``files``: :func:`_earlier_files`), so that
    none of it passes for the new run's: every file its summary lists, the frames its .pvd
    series list with them. Nothing outside ``out`` and nothing it did not write: a folder of
    other files loses none of them. In a run's folder restart.npz and last_good.npz go too
    (only this program writes them); without a list (None) also the .pvd series whose frames
    lie in their own folder (NAME.pvd, NAME/NAME_*.vtu). ``keep``: the restart file being
    continued from."""
    base = out.resolve()
    keep = keep.resolve() if keep is not None else None
    if not files and files is not None:  # no run of this program: nothing of it to remove
        return
    files = list(files or [p.name for p in out.glob("*.pvd") if all(
        str(f).startswith(f"{p.stem}/{p.stem}_") for f in _pvd_frames(p))])
    files += [RESTART_FILE, "last_good.npz"]  # in a run's folder, whoever left them
    for rel in files:
        path = (out / rel).resolve()
        if base not in path.parents or path == keep or rel in ("config.json", "summary.json"):
            continue
        if path.suffix == ".pvd":
            for f in _pvd_frames(path):
                frame = (out / str(f)).resolve()
                if f and base in frame.parents:  # only files inside the folder
                    frame.unlink(missing_ok=True)
            try:
                (out / path.stem).rmdir()  # the series' folder, once empty
            except OSError:
                pass
        path.unlink(missing_ok=True)


def _pvd_frames(pvd: Path) -> list[str]:
    """The files a ParaView collection lists ([] when it cannot be read)."""
    import xml.etree.ElementTree as ET
    try:
        return [str(e.get("file")) for e in ET.parse(pvd).getroot().iter("DataSet") if e.get("file")]
    except (ET.ParseError, OSError):
        return []


def _load_model_state(model, state: dict, restart) -> None:
    """The restart file's model state into ``model``, or a ConfigError saying it is damaged."""
    try:
        model.load_state({k[2:]: v for k, v in state.items() if k.startswith("m_")})
    except (KeyError, ValueError, IndexError, TypeError) as exc:
        raise ConfigError(f"restart file {restart} does not hold a whole state of this scene "
                          f"({type(exc).__name__}: {exc}); use a {RESTART_FILE} this run's scene wrote "
                          f"at restart_dt") from None


def _saved_clock(state) -> tuple[float, float] | None:
    """(t, steps) of a restart file's state: its ``r_clock``, or in files written before it
    the model's own t and steps (fluid and structure models), else None."""
    if "r_clock" in state:
        return tuple(float(v) for v in state["r_clock"])
    if "m_t" in state and "m_steps" in state:
        return float(np.ravel(state["m_t"])[0]), float(np.ravel(state["m_steps"])[0])
    return None


def _check_continuation(cfg: dict, saved: dict, t_saved: float, steps_saved: float, restart) -> None:
    """Refuse an end the saved state is already past: ``t_end`` before its time (unless it is
    the saved run's own t_end, which its last step may overshoot) or ``max_steps`` below its
    step count; such a run would take no step and record the saved state as this one's end."""
    old = saved.get("parameters", {})
    t_end, eps = cfg["t_end"], 1e-9 * max(cfg["t_end"], 1e-30)
    if t_end < t_saved - eps and t_end != old.get("t_end"):
        raise ConfigError(
            f"parameter 't_end': value {t_end!r} is before the time of the saved state in {restart} "
            f"(t = {t_saved:.9g} s); allowed: t_end >= {t_saved:.9g}")
    steps = int(steps_saved)
    if 0 < cfg["max_steps"] < steps:
        raise ConfigError(
            f"parameter 'max_steps': value {cfg['max_steps']!r} is below the {steps} steps of the saved "
            f"state in {restart}; allowed: 0 (no limit) or max_steps >= {steps}")


def _continues_folder(out: Path, saved: dict, restart) -> bool:
    """Whether ``out`` holds the records of the run that wrote the restart file: its
    config.json names the same run (older restart files, without a run id: the restart file
    lies in ``out``)."""
    rid = saved.get("run_id")
    if rid is None:
        return Path(restart).resolve().parent == out.resolve()
    try:
        return json.loads((out / "config.json").read_text()).get("run_id") == rid
    except (OSError, ValueError, AttributeError):
        return False


def _world_size() -> int:
    try:
        from mpi4py import MPI
    except ImportError:  # pragma: no cover
        return 1
    return MPI.COMM_WORLD.size if MPI.Is_initialized() else 1


def _mark_rank_failure(out: Path, run_id: str, exc: BaseException, model, t_wall0: float) -> None:
    """Under mpiexec, a rank that fails turns the run's "running" record (rank 0's, with the
    files it lists) into its failure, alone: no collective call, no restart file. A record that
    is not this run's, or already ended (another rank's failure came first), is left alone."""
    from mpi4py import MPI
    path = out / "summary.json"
    try:
        summary = json.loads(path.read_text())
    except (OSError, ValueError):  # not yet written (a failure in the first step), or damaged
        return
    if not isinstance(summary, dict) or summary.get("run_id") != run_id or summary.get("status") != "running":
        return
    failed = "interrupted" if isinstance(exc, KeyboardInterrupt) else "failed"
    text = (f"{failed} on rank {MPI.COMM_WORLD.rank} of {MPI.COMM_WORLD.size} at step {model.steps}, "
            f"t = {model.t:.6g} s: {type(exc).__name__}")
    text += f": {exc}" if str(exc) else ""
    text += "; the other ranks were ended with it (no restart file: writing one needs every rank)"
    summary.update(status=failed, message=text, steps=int(model.steps), t=float(model.t),
                   wall_s=time.perf_counter() - t_wall0, metrics={})
    try:
        output.write_json(path, summary)
    except OSError:  # the folder went away: the message is on stderr all the same
        pass


def _save_after_failure(model, phase: str, save_restart, out: Path, root: bool) -> str:
    """After Ctrl-C or an unexpected error: a restart file of the last state where the model
    and the records are at one step's end, else the model's last good state (when it keeps
    one); with several ranks nothing (a collective write could hang). Returns what was written,
    for the message."""
    if _world_size() > 1:
        return ""
    try:
        if phase == "between" and model.steps > 0 and getattr(model, "restartable", True):
            save_restart(out / RESTART_FILE)
            return f"; restart file of the last state written to {out / RESTART_FILE}"
        if phase == "step" and hasattr(model, "last_good_state"):
            st = {"m_" + k: v for k, v in model.last_good_state().items()}
            if root:
                output.save_npz(out / "last_good.npz", st)
            return f"; last good state written to {out / 'last_good.npz'}"
    except Exception as exc:  # the record of the run comes first
        return f"; writing the last state failed: {type(exc).__name__}: {exc}"
    return ""


class Terminated(KeyboardInterrupt):
    """The run was asked to stop by SIGTERM (``kill``, a batch scheduler's time limit): recorded
    as a Ctrl-C is (status "interrupted", a restart file), exit status 143."""


class _DeferredInterrupt:
    """While active (main thread, one process): a Ctrl-C or a SIGTERM lets the step in progress
    finish and stops the run at its end (``check`` raises KeyboardInterrupt or Terminated), so
    the restart file written then continues the run exactly; a second one interrupts at once
    (the run's record is still written). Only signals left at their default handling are
    taken over."""

    SIGNALS = {signal.SIGINT: (signal.default_int_handler, KeyboardInterrupt, "Ctrl-C"),
               signal.SIGTERM: (signal.SIG_DFL, Terminated, "SIGTERM")}

    def __init__(self):
        self.hit, self.prev = None, {}

    def __enter__(self):
        if threading.current_thread() is threading.main_thread() and _world_size() == 1:
            for sig, (default, _, _) in self.SIGNALS.items():
                if signal.getsignal(sig) is default:
                    self.prev[sig] = signal.signal(sig, self._handler)
        return self

    def _handler(self, signum, frame):
        _, exc, name = self.SIGNALS[signum]
        if self.hit is not None:  # the second: at once
            raise exc(f"{name} (a second signal: stopped inside a step)")
        self.hit = signum

    def check(self) -> None:
        if self.hit is not None:
            _, exc, name = self.SIGNALS[self.hit]
            self.hit = None
            raise exc(f"{name} (stopped at the end of a step)")

    def __exit__(self, *exc):
        for sig, prev in self.prev.items():
            signal.signal(sig, prev)
        self.prev = {}
        return False


def _digits(value: float, other: float) -> str:
    """value with 6 digits, or as many as tell it from other (t_end 1.29524 'ended before
    1.29524 s')."""
    for n in (6, 10, 17):
        if f"{value:.{n}g}" != f"{other:.{n}g}":
            return f"{value:.{n}g}"
    return repr(value)


def _fluid(model):
    """The model's fluid solver, None for a structure alone."""
    fluid = getattr(model, "solver", None)
    if fluid is None:  # a coupled model (cases/scenes/floating_box.py CoupledModel)
        fluid = getattr(getattr(model, "c", None), "fluid_solver", None)
    return fluid if hasattr(fluid, "P") else None


def _canonical(model) -> bool:
    """Whether the distributed fluid summed in global-id order (fluid/parallel.py)."""
    return bool(getattr(_fluid(model), "canonical", False))


def _from_root(value):
    """Rank 0's value on every rank (MPI running with several ranks), else the value."""
    try:
        from mpi4py import MPI
    except ImportError:  # pragma: no cover
        return value
    if not MPI.Is_initialized() or MPI.COMM_WORLD.size == 1:
        return value
    return MPI.COMM_WORLD.bcast(value, root=0)


def _next(prev: float, interval: float, t: float) -> float:
    if interval <= 0:
        return t + 1e-300  # every step
    k = math.floor(t / interval + 1e-9) + 1
    return max(prev + interval, k * interval)


def _frame_written_at(pvd, t) -> bool:
    return any(p.entries and abs(p.entries[-1][0] - t) <= 1e-12 * max(abs(t), 1.0) for p in pvd.values())


def _sampled_at(series, t) -> bool:
    return any(s.data.get("t") and abs(s.data["t"][-1] - t) <= 1e-12 * max(abs(t), 1.0)
               for s in series.values())
