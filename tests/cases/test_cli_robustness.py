"""Robustness of the run and report front ends: restart parameters, interrupted and failed runs
keep their record, bad input gives one error line, standard JSON, atomic npz, restart frames."""
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cases import output
from cases.report import _variants, report
from cases.runner import run
from cases.scene import ConfigError
from cases.scenes import get
from cases.scenes.hydrostatic import Hydrostatic

ROOT = Path(__file__).resolve().parents[2]
BASE = {"dx": 0.05, "t_end": 0.05, "restart_dt": 0.02, "output_dt": 0.02, "progress_s": 0.0}


def cli(*args):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run([sys.executable, "-m", "cases", *args], cwd=ROOT, capture_output=True,
                          text=True, timeout=120, env=env)


def one_error_line(r, code=2):
    assert r.returncode == code, r.stderr
    assert "Traceback" not in r.stderr, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), r.stderr
    return lines[0]


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    """A tiny finished hydrostatic run with a restart file at t = 0.02 to 0.04."""
    out = tmp_path_factory.mktemp("base")
    summary = run(get("hydrostatic"), BASE, out, quiet=True)
    assert (out / "restart.npz").exists()
    return out, summary


class Breaking(Hydrostatic):
    """The hydrostatic tank whose model does ``what`` in step number ``at``."""
    name = "hydrostatic"

    def __init__(self, at, what):
        self.at, self.what = at, what

    def build(self, cfg):
        model = super().build(cfg)
        step = model.step

        def broken():
            if model.steps == self.at:
                if self.what == "sigint":  # a Ctrl-C arriving while the step runs
                    os.kill(os.getpid(), signal.SIGINT)
                else:
                    raise RuntimeError("injected bug")
            step()
        model.step = broken
        return model


# 1 --restart takes run-control parameters only
def test_restart_refuses_changed_state_parameters(base, tmp_path):
    out, _ = base
    with pytest.raises(ConfigError, match=r"'dx'.*0\.04.*0\.05.*t_end, output_dt"):
        run(get("hydrostatic"), {"dx": "0.04"}, tmp_path / "a", restart=out / "restart.npz", quiet=True)
    assert not (tmp_path / "a").exists()
    s = run(get("hydrostatic"), {"dx": "0.05", "t_end": "0.06", "sample_dt": "0.02"}, tmp_path / "b",
            restart=out / "restart.npz", quiet=True)
    assert s["parameters"]["dx"] == 0.05 and s["parameters"]["t_end"] == 0.06
    assert json.loads((tmp_path / "b" / "config.json").read_text())["parameters"]["dx"] == 0.05


# 2 a Ctrl-C keeps the record and a restart that continues the run exactly
def test_interrupted_run_writes_summary_and_restart(base, tmp_path):
    out, full = base
    with pytest.raises(KeyboardInterrupt):
        run(Breaking(5, "sigint"), BASE, tmp_path / "i", quiet=True)
    summary = json.loads((tmp_path / "i" / "summary.json").read_text())
    assert summary["status"] == "interrupted" and summary["steps"] == 6
    assert "KeyboardInterrupt" in summary["message"] and "restart.npz" in summary["message"]
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # the handler is restored
    cont = run(get("hydrostatic"), {}, tmp_path / "c", restart=tmp_path / "i" / "restart.npz", quiet=True)
    assert cont["status"] == "completed" and cont["steps"] == full["steps"]
    a = np.loadtxt(out / "gauges.csv", delimiter=",", skiprows=1)
    b = np.loadtxt(tmp_path / "c" / "gauges.csv", delimiter=",", skiprows=1)
    assert a.shape == b.shape and np.array_equal(a, b)
    assert cont["metrics"] == full["metrics"]


def test_failed_run_writes_summary_and_removes_a_stale_one(tmp_path):
    out = tmp_path / "f"
    out.mkdir()
    (out / "summary.json").write_text(json.dumps({"scene": "hydrostatic", "status": "completed"}))
    with pytest.raises(RuntimeError, match="injected bug"):
        run(Breaking(3, "bug"), BASE, out, quiet=True)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "failed" and summary["steps"] == 3
    assert "RuntimeError: injected bug" in summary["message"]
    assert (out / "last_good.npz").exists()  # stopped inside a step: no restart of a torn state

    class NoBuild(Hydrostatic):
        def build(self, cfg):
            raise RuntimeError("no model")
    earlier = json.dumps({"scene": "hydrostatic", "status": "completed"})
    (out / "summary.json").write_text(earlier)
    with pytest.raises(RuntimeError):
        run(NoBuild(), BASE, out, quiet=True)
    # no model, nothing run: the folder stays as it was, the earlier record and its file list
    # with it (the next run there removes what that list names)
    assert (out / "summary.json").read_text() == earlier


# 3 report lists only the files it wrote
def test_report_names_only_written_files(tmp_path, capsys):
    class NoErrors(Hydrostatic):
        def metrics(self, model, series, cfg):
            return {"steps_taken": float(model.steps)}
    (tmp_path / "report.png").write_bytes(b"old")
    report(NoErrors(), [0.1], {"t_end": "0.02", "output_dt": "0"}, tmp_path)
    last = capsys.readouterr().out.strip().splitlines()[-1]
    assert last.endswith("(report.json)"), last
    assert not (tmp_path / "report.png").exists()


# 4 every report value is checked before the first run
def test_report_checks_every_value_before_any_run(tmp_path):
    with pytest.raises(ConfigError, match="too coarse"):
        report(get("hydrostatic"), ["0.1", "0.9"], {"t_end": "0.02"}, tmp_path / "r")
    assert not (tmp_path / "r").exists()
    line = one_error_line(cli("report", "hydrostatic", "--dx", "0.1,a", "--out", str(tmp_path / "c")))
    assert "'dx'" in line and "'a'" in line and "not a number" in line
    assert not (tmp_path / "c").exists()


# 5 variant names follow the settings that are run
def test_report_variant_named_after_the_set_value(tmp_path):
    sc = get("stokes-73.5")
    assert _variants(sc, {"developed": "true"}) == [("developed", {})]
    assert _variants(sc, {"developed": "false"}) == [("ramp", {})]
    assert [n for n, _ in _variants(sc, {})] == ["ramp", "developed"]

    class Two(Hydrostatic):
        report_variants = {"soft": {"c0": 20.0}, "stiff": {"c0": 40.0}}
    assert _variants(Two(), {"c0": "30"}) == [("c0=30", {})]
    rows = report(Two(), [0.1], {"t_end": "0.02", "output_dt": "0", "c0": "40"}, tmp_path)
    assert [r["variant"] for r in rows] == ["stiff"]
    assert (tmp_path / "stiff_dx_0.1" / "summary.json").exists()


# 6 bad input: one clear error line, no traceback
def test_bad_restart_and_out_give_one_error_line(base, tmp_path):
    out, _ = base
    line = one_error_line(cli("run", "hydrostatic", "--restart", str(tmp_path / "nonexistent.npz"),
                              "--out", str(tmp_path / "a")))
    assert "does not exist" in line
    np.savez(tmp_path / "last_good.npz", m_x=np.zeros(3))
    line = one_error_line(cli("run", "hydrostatic", "--restart", str(tmp_path / "last_good.npz"),
                              "--out", str(tmp_path / "a")))
    assert "not a restart file" in line
    (tmp_path / "file").write_text("x")
    line = one_error_line(cli("run", "hydrostatic", "--dx", "0.05", "--out", str(tmp_path / "file")))
    assert "is an existing file" in line
    line = one_error_line(cli("run", "hydrostatic", "--restart", str(out / "restart.npz"),
                              "--dx", "0.04", "--out", str(tmp_path / "a")))
    assert "'dx'" in line and "run-control" in line
    line = one_error_line(cli("run", "no-such-scene"))
    assert "no scene 'no-such-scene'" in line


# 7 summary.json is standard JSON: NaN metrics are null
def test_summary_json_has_no_bare_nan(tmp_path):
    class Nan(Hydrostatic):
        def metrics(self, model, series, cfg):
            return {"undefined_rel": float("nan"), "big": float("inf"), "one": 1.0}
    s = run(Nan(), {"dx": 0.1, "t_end": 0.01, "output_dt": 0.0}, tmp_path, quiet=True)
    assert s["status"] == "completed"

    def refuse(token):
        raise ValueError(f"bare {token} in summary.json")
    data = json.loads((tmp_path / "summary.json").read_text(), parse_constant=refuse)
    assert data["metrics"] == {"undefined_rel": None, "big": None, "one": 1.0}
    assert data["status"] == "completed"


# 8 save_npz fsyncs before its atomic rename
def test_save_npz_fsyncs(tmp_path, monkeypatch):
    synced = []
    real = os.fsync
    monkeypatch.setattr(os, "fsync", lambda fd: (synced.append(fd), real(fd)))
    output.save_npz(tmp_path / "s.npz", {"a": np.arange(3)})
    assert synced
    assert np.array_equal(np.load(tmp_path / "s.npz")["a"], np.arange(3))
    assert [p.name for p in tmp_path.iterdir()] == ["s.npz"]


# 9 a restart into another folder lists only the frames that folder holds
def test_restart_elsewhere_lists_only_existing_frames(base, tmp_path):
    out, _ = base
    run(get("hydrostatic"), {"t_end": "0.06"}, tmp_path, restart=out / "restart.npz", quiet=True)
    assert (tmp_path / "particles.pvd").exists()  # output_dt > 0: frames are written here too
    for name in ("particles.pvd", "gauges.pvd"):
        if not (tmp_path / name).exists():
            continue
        files = [line.split('file="')[1].split('"')[0] for line in (tmp_path / name).read_text().splitlines()
                 if 'file="' in line]
        assert files and all((tmp_path / f).is_file() for f in files), (name, files)
        assert len(set(files)) == len(files)


def test_unexpected_error_on_one_rank_ends_every_rank(tmp_path):
    """Under mpiexec a rank that raises something other than a StabilityError must not wait
    for the others in the run record's collective calls: every rank ends with its message."""
    import shutil
    import time
    mpiexec = shutil.which("mpiexec", path=str(Path(sys.executable).parent)) or shutil.which("mpiexec")
    if mpiexec is None:
        pytest.skip("no mpiexec")
    script = Path(__file__).with_name("mpi_cli_failure.py")
    env = dict(os.environ, PYTHONPATH=str(ROOT), NUMBA_NUM_THREADS="1", OMP_WAIT_POLICY="PASSIVE")
    t0 = time.perf_counter()
    r = subprocess.run([mpiexec, "-n", "2", sys.executable, str(script), "run", "dam-break", "--dx",
                        "0.005715", "--out", str(tmp_path / "o"), "--quiet"], cwd=ROOT, env=env,
                       capture_output=True, text=True, timeout=120)
    wall = time.perf_counter() - t0
    assert r.returncode != 0
    assert "injected failure on rank 1" in r.stderr and "rank 1 of 2 failed" in r.stderr
    assert wall < 60  # start-up and compilation included; it hung before
    # the failing rank ended the run's record (it said "running" before), with rank 0's files
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert summary["status"] == "failed"
    assert summary["message"].startswith("failed on rank 1 of 2 at step 3, t = ")
    assert "RuntimeError: injected failure on rank 1" in summary["message"]
    assert summary["steps"] == 3 and summary["metrics"] == {}
    assert {"config.json", "summary.json", "front.csv", "particles.pvd"} <= set(summary["files"])
