"""The run contract: files written, bad --set refused, restart bit for bit, every scene steps."""
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cases.runner import run
from cases.scene import ConfigError
from cases.scenes import get, registry

ROOT = Path(__file__).resolve().parents[2]


def cli(*args, cwd=ROOT):
    return subprocess.run([sys.executable, "-m", "cases", *args], cwd=cwd, capture_output=True,
                          text=True, timeout=600)


def test_bad_set_is_refused_before_any_work(tmp_path):
    r = cli("run", "hydrostatic", "--out", str(tmp_path / "o"), "--set", "alpha=-1")
    assert r.returncode == 2
    assert "'alpha'" in r.stderr and "-1" in r.stderr and "allowed" in r.stderr
    assert not (tmp_path / "o").exists()
    r = cli("run", "hydrostatic", "--out", str(tmp_path / "o"), "--set", "no_such=1")
    assert r.returncode == 2 and "no parameter 'no_such'" in r.stderr
    r = cli("run", "hydrostatic", "--set", "eos=steam")
    assert r.returncode == 2 and "one of tait, linear" in r.stderr
    with pytest.raises(ConfigError, match="'dx'.*'fine' is not a number"):
        get("hydrostatic").resolve({"dx": "fine"})


def test_list_and_show():
    r = cli("list")
    assert r.returncode == 0 and "hydrostatic" in r.stdout and "dam-break" in r.stdout
    r = cli("show", "dam-break")
    assert r.returncode == 0 and "c0" in r.stdout


def test_hydrostatic_coarse(tmp_path):
    """The hydrostatic scene at its default spacing meets the issue's targets, and the tank
    stays at rest for 3 s, longer than the issue's 2 s: the cubic spline's lattice instability
    (the scene's docstring) shows at this spacing after about 2.5 s (max_speed_rel 0.011)."""
    s = run(get("hydrostatic"), {"dx": 0.02, "t_end": 3.0, "output_dt": 1.5}, tmp_path, quiet=True)
    m = s["metrics"]
    assert m["pressure_error_rel"] < 0.01
    assert m["max_speed_rel"] < 0.01
    assert m["level_error_dx"] < 0.5
    for f in ("summary.json", "config.json", "gauges.csv", "speed.csv", "particles.pvd"):
        assert (tmp_path / f).exists(), f
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["particles"] > 0 and summary["ranks"] == 1 and summary["steps"] > 0
    cfg = json.loads((tmp_path / "config.json").read_text())
    assert cfg["parameters"]["dx"] == 0.02
    assert open(tmp_path / "gauges.csv").readline().startswith("t,")
    vtus = sorted((tmp_path / "particles").glob("*.vtu"))
    assert len(vtus) == 3  # t = 0, 1.5, 3
    import meshio
    mesh = meshio.read(vtus[-1])
    assert {"velocity", "pressure", "density", "kind"} <= set(mesh.point_data)


def test_restart_bit_for_bit(tmp_path):
    sc = get("dam-break")
    base = {"dx": 0.05715 / 8, "t_end": 0.05, "output_dt": 0.0, "sample_dt": 0.01}
    full = run(sc, dict(base, restart_dt=0.03), tmp_path / "full", quiet=True)
    assert (tmp_path / "full" / "restart.npz").exists()
    # the restart file holds the state at t = 0.03; continue it to 0.05 elsewhere
    cont = run(sc, {}, tmp_path / "cont", restart=tmp_path / "full" / "restart.npz", quiet=True)
    a = np.load(tmp_path / "full" / "restart.npz")
    assert 0.03 <= float(a["m_t"]) < 0.04
    assert cont["steps"] == full["steps"]
    f1 = np.loadtxt(tmp_path / "full" / "front.csv", delimiter=",", skiprows=1)
    f2 = np.loadtxt(tmp_path / "cont" / "front.csv", delimiter=",", skiprows=1)
    assert f1.shape == f2.shape and np.array_equal(f1, f2)
    import meshio
    m1 = meshio.read(sorted((tmp_path / "full" / "particles").glob("*.vtu"))[-1])
    m2 = meshio.read(sorted((tmp_path / "cont" / "particles").glob("*.vtu"))[-1])
    o1 = np.argsort(m1.point_data["gid"])
    o2 = np.argsort(m2.point_data["gid"])
    assert np.array_equal(m1.points[o1], m2.points[o2])
    assert np.array_equal(m1.point_data["velocity"][o1], m2.point_data["velocity"][o2])


def test_a_continuation_on_another_thread_count_says_its_bits_differ(tmp_path):
    import numba

    import cases.runner as runner
    sc = get("dam-break")
    n0 = numba.get_num_threads()
    other = 1 if n0 > 1 else 2
    if other > numba.config.NUMBA_NUM_THREADS:
        pytest.skip("one numba thread only")
    base = {"dx": 0.05715 / 8, "t_end": 0.02, "output_dt": 0.0, "sample_dt": 0.01, "restart_dt": 0.01}
    full = run(sc, base, tmp_path / "full", quiet=True)
    assert full["threads"] == n0
    assert int(np.load(tmp_path / "full" / "restart.npz")["r_threads"]) == n0
    notes = []
    orig = runner.Progress.note
    runner.Progress.note = lambda self, text: notes.append(text)
    try:
        run(sc, {}, tmp_path / "same", restart=tmp_path / "full" / "restart.npz", quiet=True)
        assert not [n for n in notes if "thread" in n]  # the same thread count: nothing to say
        numba.set_num_threads(other)
        cont = run(sc, {}, tmp_path / "cont", restart=tmp_path / "full" / "restart.npz", quiet=True)
    finally:
        numba.set_num_threads(n0)
        runner.Progress.note = orig
    assert cont["threads"] == other
    notes = [n for n in notes if "thread" in n]  # (the short t_end has its own note)
    assert len(notes) == 1
    assert f"continued on {other} numba thread(s), saved on {n0}" in notes[0]
    assert "round-off, not bit for bit" in notes[0]


def test_coupled_restart_bit_for_bit(tmp_path):
    """A coupled run (fluid, sub-cycled elastic plate, contact) stopped and continued repeats
    the uninterrupted one bit for bit: every sampled series after the restart (the wall-time
    share of the coupling aside)."""
    sc = get("plate-hydrostatic")
    base = {"dx": 0.1, "t_end": 0.1, "output_dt": 0.0, "sample_dt": 0.002}
    full = run(sc, dict(base, restart_dt=0.06), tmp_path / "full", quiet=True)
    st = np.load(tmp_path / "full" / "restart.npz")
    assert 0.06 <= float(st["m_c_.t"]) < 0.07
    cont = run(sc, {}, tmp_path / "cont", restart=tmp_path / "full" / "restart.npz", quiet=True)
    assert cont["steps"] == full["steps"]
    for name in ("gauges.csv", "energy.csv", "coupling.csv"):
        a = np.loadtxt(tmp_path / "full" / name, delimiter=",", skiprows=1)
        b = np.loadtxt(tmp_path / "cont" / name, delimiter=",", skiprows=1)
        if name == "coupling.csv":
            a, b = a[:, :-1], b[:, :-1]          # last column: coupling_share (wall time)
        assert a.shape == b.shape and np.array_equal(a, b), name
    for k, v in full["metrics"].items():  # (0.1 s is short of the plate's window: NaN, alike)
        if k != "coupling_share":
            w = cont["metrics"][k]
            assert w == v or (np.isnan(w) and np.isnan(v)), k


def test_coupled_restart_refused_under_mpi(tmp_path):
    """Under mpiexec (several ranks) a coupled model says it cannot restart, and the runner
    stops before the first step with a message naming restart_dt."""
    from cases.scene import ConfigError
    sc = get("plate-hydrostatic")
    m = sc.build(sc.resolve({"dx": 0.1}))
    assert m.restartable
    m.c.tr.ranks = 2                              # as an MPI transport of two ranks would say
    assert not m.restartable
    with pytest.raises(NotImplementedError, match="mpiexec"):
        m.state()

    class Mpi(type(sc)):
        def build(self, cfg):
            model = super().build(cfg)
            model.c.tr.ranks = 2
            return model
    with pytest.raises(ConfigError, match="restart_dt must be 0"):
        run(Mpi(), {"dx": 0.1, "restart_dt": 0.01, "output_dt": 0.0}, tmp_path, quiet=True)
    assert not (tmp_path / "summary.json").exists()


def test_unstable_run_stops_with_message(tmp_path):
    """A run whose state goes bad stops with the guard's message, last good state and summary."""
    from cases.runner import RunFailed
    from cases.scenes.dam_break import DamBreak

    class Poisoned(DamBreak):
        name = "poisoned"

        def build(self, cfg):
            model = super().build(cfg)

            def blow_up(solver):  # runs inside the step, as a real instability would
                if solver.steps == 5:
                    k = int(np.nonzero(solver.P.kind[: solver.P.n_local] == 0)[0][0])
                    solver.P.a[k, 1] = float("inf")
            model.solver.force_hooks.append(blow_up)
            return model

    with pytest.raises(RunFailed, match=r"unstable at step 6.*non-finite.*last good state written"):
        run(Poisoned(), {"dx": 0.05715 / 6, "t_end": 0.05}, tmp_path, quiet=True)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["status"] == "unstable" and summary["steps"] == 6
    good = np.load(tmp_path / "last_good.npz")
    assert np.all(np.isfinite(good["m_p_v"]))
    assert (tmp_path / "particles.pvd").exists()


@pytest.mark.parametrize("name", sorted(registry()))
def test_every_scene_takes_steps(name, tmp_path):
    sc = get(name)
    s = run(sc, dict(getattr(sc, "smoke", {}), max_steps=3, output_dt=0.0, progress_s=0.0),
            tmp_path, quiet=True)
    assert s["steps"] == 3 and s["status"] == "completed"


@pytest.mark.parametrize("setting", [{"xsph": 0.5}, {"eos": "linear"}, {"kernel": "wendland"},
                                     {"shepard_every": 2}, {"p_min": 0.0}, {"layers": 1},
                                     {"h_factor": 2.0}, {"beta": 1.0, "alpha": 0.5}, {"delta": 0.0}])
def test_every_fluid_option_runs_from_the_command_line_settings(setting, tmp_path):
    values = {"dx": 0.05715 / 6, "max_steps": 4, "output_dt": 0.0, "restart_dt": 1e-4}
    values.update({k: str(v) for k, v in setting.items()})  # as --set gives them
    s = run(get("dam-break"), values, tmp_path, quiet=True)
    assert s["status"] == "completed" and s["steps"] == 4
    for k, v in setting.items():
        assert s["parameters"][k] == v


def test_progress_names_the_run_size_before_the_first_step(tmp_path, capsys):
    """A line before the build, then one with rows, ranks and t_end / dt before any step is
    taken (a run of days shows as such at once); the progress lines follow with step, t, dt
    and ETA."""
    s = run(get("hydrostatic"), {"dx": 0.05, "t_end": 0.05, "output_dt": 0.0, "progress_s": 1e-9},
            tmp_path)
    lines = capsys.readouterr().err.strip().splitlines()
    assert lines[0].startswith("hydrostatic: building the scene")
    lines = lines[1:]
    first = lines[0]
    assert first.startswith(f"hydrostatic: {s['particles']} particles, 1 rank(s); t 0 -> 0.05 s")
    dt0 = float(first.split("at dt ")[1].split(" s")[0])
    steps = float(first.split("about ")[1].split(" steps")[0])
    assert steps == pytest.approx(0.05 / dt0, rel=1e-2)
    assert abs(steps - s["steps"]) <= 0.1 * s["steps"]  # the hydrostatic tank keeps its dt
    assert len(lines) >= 2 and all("steps/s" in x and "ETA" in x for x in lines[1:-1])
    assert f"step {s['steps']:8d}" in lines[-1] and "ETA" not in lines[-1]
    assert "ended after" in lines[-1]  # the last line: the run's time, not an ETA of -0.0 s
    run(get("hydrostatic"), {"dx": 0.05, "t_end": 0.05, "output_dt": 0.0, "progress_s": 0.0},
        tmp_path / "q")
    assert capsys.readouterr().err == ""  # progress_s 0: nothing at all


def test_progress_rewrites_one_line_on_a_terminal(monkeypatch):
    """On a terminal the progress line is rewritten in place (carriage return, a newline at the
    end); into a file or pipe every line ends with a newline. The stream is the stderr in use
    when the run starts (what run() gives it)."""
    import io
    from types import SimpleNamespace
    from cases.runner import Progress

    class Terminal(io.StringIO):
        def isatty(self):
            return True

    model = SimpleNamespace(steps=0, t=0.0, dt=0.1)
    for stream, tty in ((Terminal(), True), (io.StringIO(), False)):
        monkeypatch.setattr(sys, "stderr", stream)
        pr = Progress(1.0, 1e-12)
        for k in range(1, 4):
            model.steps, model.t = k, 0.1 * k
            pr.update(model, force=True)
        pr.done()
        text = stream.getvalue()
        assert text.count("steps/s") == 3
        assert (text.startswith("\r") and text.count("\r") == 3 and text.endswith("\n")) if tty \
            else ("\r" not in text and text.count("\n") == 3)
