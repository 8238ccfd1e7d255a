"""The scene runner: the run contract of every scene.

``run(scene, values, out)`` resolves the parameters, builds the model, advances it to t_end and
writes into ``out``: config.json (rerunnable), summary.json, one CSV per recorded series
(gauges.csv first), ParaView series (NAME.pvd + NAME/*.vtu), restart.npz at restart_dt.
An unstable run writes last_good.npz, a last frame and a summary with status "unstable",
then stops with its message.
"""
from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from . import output
from .provenance import code_digest
from .scene import ConfigError, Scene

RESTART_FILE = "restart.npz"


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

    def __init__(self, t_end: float, every_s: float, stream=sys.stderr):
        self.t_end, self.every, self.stream = t_end, every_s, stream
        self.t0 = self.last = time.perf_counter()
        self.tty = hasattr(stream, "isatty") and stream.isatty()
        self.steps0 = None

    def update(self, model, force: bool = False) -> None:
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
        line = (f"step {model.steps:8d}  t {model.t:10.5g} s  dt {model.dt:9.3e} s  "
                f"{rate:8.1f} steps/s  ETA {eta:8.1f} s")
        self.stream.write(("\r" + line) if self.tty else (line + "\n"))
        self.stream.flush()

    def done(self) -> None:
        if self.every > 0 and self.tty:
            self.stream.write("\n")


def run(scene: Scene, values: dict | None = None, out: str | Path = "runs/out",
        restart: str | Path | None = None, quiet: bool = False) -> dict:
    """Run ``scene`` with parameter ``values`` into ``out``; returns the summary dict."""
    values = dict(values or {})
    state = None
    if restart is not None:
        state = output.load_npz(Path(restart))
        saved = json.loads(str(state["r_config"]))
        if saved["scene"] != scene.name:
            raise ConfigError(f"restart file {restart} is of scene '{saved['scene']}', not '{scene.name}'")
        merged = dict(saved["parameters"])
        merged.update(values)  # e.g. a later t_end
        values = merged
    cfg = scene.resolve(values)
    out = Path(out)
    root = _is_root()
    if root:
        out.mkdir(parents=True, exist_ok=True)
    t_wall0 = time.perf_counter()
    code = code_digest()  # the sources as the run starts (an edit during a long run is not its code)
    model = scene.build(cfg)
    if (cfg["restart_dt"] > 0 or state is not None) and not getattr(model, "restartable", True):
        raise ConfigError(f"scene '{scene.name}' cannot be restarted here (restart of coupled runs under "
                          f"mpiexec is not implemented): restart_dt must be 0 (is {cfg['restart_dt']!r}) "
                          f"and no --restart")
    config = {"scene": scene.name, "parameters": cfg}
    if root:
        output.write_json(out / "config.json", config)

    series: dict[str, output.CsvSeries] = {}
    pvd: dict[str, output.PvdSeries] = {}
    next_sample = next_frame = next_restart = 0.0
    if state is not None:
        model.load_state({k[2:]: v for k, v in state.items() if k.startswith("m_")})
        next_sample, next_frame, next_restart = (float(v) for v in state["r_next"])
        rec = json.loads(str(state["r_series"]))
        if root:
            for name, cols in rec.items():
                series[name] = output.CsvSeries(out / name, rows={c: np.asarray(v) for c, v in cols.items()})
            for name, entries in json.loads(str(state["r_pvd"])).items():
                pvd[name] = output.PvdSeries(out, name, entries=[tuple(e) for e in entries])

    t_end = cfg["t_end"]
    max_steps = cfg["max_steps"]
    eps = 1e-9 * max(t_end, 1e-30)
    progress = Progress(t_end, 0.0 if quiet or not root else cfg["progress_s"])

    def sample():
        for name, row in model.sample().items():
            if root:
                if name not in series:
                    series[name] = output.CsvSeries(out / name)
                series[name].append({"t": model.t, **row})

    def frames():
        for fr in model.frames():
            if root:
                if fr.series not in pvd:
                    pvd[fr.series] = output.PvdSeries(out, fr.series)
                pvd[fr.series].write(model.t, fr)

    def save_restart(path):
        st = {"m_" + k: v for k, v in model.state().items()}
        st["r_next"] = np.array([next_sample, next_frame, next_restart])
        st["r_config"] = np.array(json.dumps(config, default=output._jsonable))
        st["r_series"] = np.array(json.dumps({n: {c: v for c, v in s.data.items()} for n, s in series.items()}))
        st["r_pvd"] = np.array(json.dumps({n: p.entries for n, p in pvd.items()}))
        if root:
            output.save_npz(path, st)

    status, message = "completed", ""
    try:
        while True:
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
            if model.t >= t_end - eps or (max_steps and model.steps >= max_steps):
                break
            model.step()
            progress.update(model)
    except Exception as exc:  # the stability guards of every solver end here
        if type(exc).__name__ != "StabilityError":
            raise
        status, message = "unstable", str(exc)
        if hasattr(model, "last_good_state"):
            st = {"m_" + k: v for k, v in model.last_good_state().items()}  # collective with ranks
            if root:
                output.save_npz(out / "last_good.npz", st)
            message += f"; last good state written to {out / 'last_good.npz'}"
    if status == "completed" and hasattr(model, "finalize"):
        model.finalize()  # a coupled model's ranks close their last exchange together
    progress.update(model, force=True)
    progress.done()
    if not _from_root(_frame_written_at(pvd, model.t)):
        frames()  # the last state, also of an unstable run
    if status == "completed" and not _from_root(_sampled_at(series, model.t)):
        sample()
    for s in series.values():
        s.close()
    arrays = {n: s.arrays() for n, s in series.items()}
    metrics = {}
    if status == "completed":
        view = getattr(model, "root_view", None)
        if view is None:
            metrics = {k: float(v) for k, v in scene.metrics(model, arrays, cfg).items()}
        else:  # a distributed model: the scene's metrics on rank 0, which holds the series
            with view() as whole:
                metrics = {k: float(v) for k, v in scene.metrics(model, arrays, cfg).items()} if whole else {}
            metrics = _from_root(metrics)
    wall = time.perf_counter() - t_wall0
    summary = {
        "scene": scene.name,
        "status": status,
        "message": message,
        "parameters": cfg,
        "particles": int(getattr(model, "n_particles", 0)),
        "elements": int(getattr(model, "n_elements", 0)),
        "ranks": int(getattr(model, "ranks", 1)),
        "canonical": _canonical(model),
        "steps": int(model.steps),
        "t": float(model.t),
        "wall_s": wall,
        "code": code,
        "metrics": metrics,
    }
    if root:
        output.write_json(out / "summary.json", summary)
    if status != "completed":
        raise RunFailed(message)
    return summary


def _canonical(model) -> bool:
    """Whether the distributed fluid summed in global-id order (fluid/parallel.py)."""
    fluid = getattr(model, "solver", None)
    if fluid is None:  # a coupled model (cases/scenes/floating_box.py CoupledModel)
        fluid = getattr(getattr(model, "c", None), "fluid_solver", None)
    return bool(getattr(fluid, "canonical", False))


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
