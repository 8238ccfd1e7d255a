"""What a run leaves in its folder and how it ends: only the earlier run's own files are
removed, the summary lists the files as they are written, a SIGTERM is recorded as a Ctrl-C
is, damaged restart files and unwritable folders are refused before the folder is touched,
and runs that cannot give their metrics say so."""
import json
import os
import signal
from pathlib import Path

import meshio
import numpy as np
import pytest

from cases.output import PvdSeries
from cases.report import report
from cases.runner import RunFailed, Terminated, run
from cases.scene import ConfigError, Frame
from cases.scenes import get
from cases.scenes.hydrostatic import Hydrostatic

from case_helpers import BASE, cli


def listing(folder):
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


class Hook(Hydrostatic):
    """The hydrostatic tank calling ``hook(model, out)`` before step number ``at``."""
    name = "hydrostatic"

    def __init__(self, at, hook):
        self.at, self.hook = at, hook

    def build(self, cfg):
        model = super().build(cfg)
        step = model.step

        def hooked():
            if model.steps == self.at:
                self.hook(model)
            step()
        model.step = hooked
        return model


def test_a_run_into_a_folder_of_other_files_removes_none_of_them(tmp_path):
    """A folder that holds no run of this program (no config.json of ours) loses nothing, not
    even a ParaView series of its own (the runner used to remove every .pvd and its frames)."""
    out = tmp_path / "mine"
    (out / "data").mkdir(parents=True)
    (out / "data" / "hull_0.vtu").write_text("mine")
    (out / "hull.pvd").write_text('<?xml version="1.0"?><VTKFile type="Collection"><Collection>'
                                  '<DataSet timestep="0" file="data/hull_0.vtu"/></Collection></VTKFile>')
    (out / "restart.npz").write_text("not ours")
    before = listing(out)
    run(get("hydrostatic"), {**BASE, "restart_dt": 0.0}, out, quiet=True)
    after = listing(out)
    assert set(before) <= set(after)
    assert (out / "data" / "hull_0.vtu").read_text() == "mine"


def test_the_next_run_removes_every_file_the_earlier_one_listed(tmp_path):
    """Another scene into the same folder: the earlier run's CSVs, frames and restart file go
    (hydrostatic's speed.csv used to stay beside a dam break's record); other files stay."""
    out = tmp_path / "o"
    first = run(get("hydrostatic"), BASE, out, quiet=True)
    assert {"gauges.csv", "speed.csv", "particles.pvd", "restart.npz", "config.json",
            "summary.json"} <= set(first["files"])
    (out / "notes.txt").write_text("mine")
    second = run(get("dam-break"), {"dx": 0.05715 / 10, "t_end": 0.01, "output_dt": 0.0,
                                    "progress_s": 0.0}, out, quiet=True)
    assert not (out / "speed.csv").exists() and not (out / "gauges.csv").exists()
    assert not (out / "restart.npz").exists()
    assert (out / "notes.txt").read_text() == "mine"
    assert set(second["files"]) == {"config.json", "summary.json", "front.csv", "particles.pvd"}
    frames = sorted(p.name for p in (out / "particles").iterdir())
    assert len(frames) == 2  # the dam break's first and last frame, none of the tank's


def test_a_continuation_elsewhere_lists_the_series_it_carries(tmp_path):
    """Continued into another folder, a run rewrites the CSV series it carries and starts its
    ParaView series there: its summary lists them, so that the next run there removes them
    (they were left out, and a cantilever run kept the tank's speed.csv and frames)."""
    a, b = tmp_path / "a", tmp_path / "b"
    run(get("hydrostatic"), BASE, a, quiet=True)
    s = run(get("hydrostatic"), {"t_end": 0.06}, b, restart=a / "restart.npz", quiet=True)
    assert {"gauges.csv", "speed.csv", "particles.pvd"} <= set(s["files"])
    run(get("cantilever"), {"t_end": 0.001, "output_dt": 0.0, "progress_s": 0.0}, b, quiet=True)
    assert not (b / "speed.csv").exists() and not (b / "particles.pvd").exists()
    assert not (b / "particles").exists()


def test_a_summary_json_of_another_program_names_nothing_to_remove(tmp_path):
    out = tmp_path / "x"
    out.mkdir()
    (out / "data.csv").write_text("1,2\n")
    (out / "summary.json").write_text(json.dumps({"files": ["data.csv"]}))  # no config.json of ours
    run(get("hydrostatic"), {**BASE, "restart_dt": 0.0}, out, quiet=True)
    assert (out / "data.csv").read_text() == "1,2\n"


def test_the_summary_lists_the_files_while_the_run_goes_on(tmp_path):
    """Written as status 'running' before the first step and again as each series starts, so
    that a run killed without a chance to write its record still tells the next run what to
    remove."""
    seen = {}

    def look(model):
        seen.update(json.loads((tmp_path / "r" / "summary.json").read_text()))
    run(Hook(3, look), BASE, tmp_path / "r", quiet=True)
    assert seen["status"] == "running" and seen["steps"] < 3 and seen["metrics"] == {}
    assert {"gauges.csv", "speed.csv", "particles.pvd"} <= set(seen["files"])


def test_sigterm_is_recorded_as_an_interruption_with_a_restart(tmp_path):
    """kill / a batch scheduler's time limit: the step in progress ends, the summary says
    'interrupted', a restart file continues the run (a SIGTERM used to end the process with no
    record at all)."""
    def term(model):
        os.kill(os.getpid(), signal.SIGTERM)
    with pytest.raises(Terminated):
        run(Hook(4, term), BASE, tmp_path / "t", quiet=True)
    summary = json.loads((tmp_path / "t" / "summary.json").read_text())
    assert summary["status"] == "interrupted" and summary["steps"] == 5
    assert "SIGTERM" in summary["message"] and "restart.npz" in summary["message"]
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL  # restored
    assert "restart.npz" in summary["files"]


@pytest.mark.parametrize("damage", ["empty", "text", "no_state"])
def test_a_damaged_restart_file_is_refused_before_the_folder_is_touched(tmp_path, damage):
    good = tmp_path / "good"
    run(get("hydrostatic"), BASE, good, quiet=True)
    bad = tmp_path / "bad.npz"
    if damage == "empty":
        bad.write_bytes(b"")
    elif damage == "text":
        bad.write_text("a text file\n")
    else:  # the runner's records, a model state cut short
        with np.load(good / "restart.npz") as f:
            arrays = {k: f[k] for k in f.files if k != "m_p_x"}
        np.savez(bad, **arrays)
    out = tmp_path / "out"
    run(get("hydrostatic"), BASE, out, quiet=True)
    before = listing(out)
    words = {"empty": "empty or cut short", "text": "not an .npz archive",
             "no_state": "does not hold a whole state"}[damage]
    with pytest.raises(ConfigError, match=words):
        run(get("hydrostatic"), {}, out, restart=bad, quiet=True)
    assert listing(out) == before  # the earlier run's record too


def test_an_unwritable_or_empty_output_folder_is_refused_before_the_build(tmp_path):
    if not Path("/proc/self").is_dir():
        pytest.skip("no /proc here")
    with pytest.raises(ConfigError, match="cannot write into the output folder /proc"):
        run(get("hydrostatic"), BASE, "/proc", quiet=True)
    with pytest.raises(ConfigError, match="empty name"):
        run(get("hydrostatic"), BASE, "", quiet=True)
    r = cli("run", "hydrostatic", "--out", "", "--t-end", "0", cwd=tmp_path)
    assert r.returncode == 2 and "error: --out: an empty folder name" in r.stderr
    assert list(tmp_path.iterdir()) == []


def test_report_ending_with_no_run_is_an_error_and_leaves_no_stale_report(tmp_path):
    """Every run unstable: exit 3 and the earlier report's files gone (they described runs
    whose summaries now say 'unstable'); an --out that is a file is a parameter error."""
    out = tmp_path / "rep"
    report(get("hydrostatic"), [0.1], {"t_end": "0.05", "output_dt": "0"}, out)
    assert (out / "report.json").exists()
    r = cli("report", "hydrostatic", "--dx", "0.1", "--set", "t_end=0.2", "--set", "p_min=1e12",
            "--out", str(out), "--rerun")
    assert r.returncode == 3, r.stderr
    assert "every run of the report failed" in r.stderr
    assert not (out / "report.json").exists() and not (out / "report.png").exists()
    (tmp_path / "afile").write_text("x")
    with pytest.raises(ConfigError, match="is an existing file"):
        report(get("hydrostatic"), [0.1], {"t_end": "0.05"}, tmp_path / "afile")


def test_a_run_too_short_for_its_metrics_says_so(tmp_path):
    """stokes-73.5 to 3 s (its metric window opens after the ramp and a period, ~21 s): the
    summary's message says why the metrics are NaN, and `cases report` refuses the setting."""
    sc = get("stokes-73.5")
    s = run(sc, {"dx": 0.75, "t_end": 0.5, "output_dt": 0.0, "progress_s": 0.0}, tmp_path / "s",
            quiet=True)
    assert s["status"] == "completed"
    assert "metrics that need it are NaN" in s["message"] and f"{sc.metrics_from(s['parameters']):.6g}" in s["message"]
    with pytest.raises(ConfigError, match=r"'t_end': value 0\.5 s ends before .*allowed: t_end >="):
        report(sc, [0.75], {"t_end": "0.5"}, tmp_path / "r")
    assert not (tmp_path / "r").exists()


def test_a_dam_break_too_short_for_its_front_times_says_so(tmp_path):
    """dam-break to 0.05 s (T = t sqrt(2 g / a) = 0.93 < 1): the front's metrics at T = 1, 2, 3
    are there, NaN, and the message says why (they were left out, with no word, found by a
    review helper); `cases report` refuses the setting. floating-box names its heave window."""
    import math
    sc = get("dam-break")
    s = run(sc, {"dx": 0.05715 / 4, "t_end": 0.05, "output_dt": 0.0, "progress_s": 0.0},
            tmp_path / "d", quiet=True)
    m = s["metrics"]
    assert s["status"] == "completed" and "metrics that need it are NaN" in s["message"]
    assert all(math.isnan(m[k]) for k in ("front_Z_at_T1", "front_Z_at_T2", "front_Z_at_T3",
                                          "front_error_rel"))
    assert math.isfinite(m["front_final_Z"])
    with pytest.raises(ConfigError, match=r"'t_end': value 0\.1 s ends before 0\.16"):
        report(sc, [0.05715 / 4], {"t_end": "0.1"}, tmp_path / "r")
    fb = get("floating-box")
    cfg = fb.resolve({})
    assert fb.metrics_from(cfg) == cfg["fit_periods"] * fb.heave_period_ref(cfg) < cfg["t_end"]


def test_a_max_steps_stop_says_so(tmp_path):
    s = run(get("hydrostatic"), {**BASE, "max_steps": 3}, tmp_path / "m", quiet=True)
    assert s["status"] == "completed" and s["steps"] == 3
    assert s["message"].startswith("stopped at max_steps = 3")


@pytest.mark.parametrize("scene, setting, words", [
    ("hydrostatic", {"dx": 0.03}, "does not divide H = 0.5 m into whole cells"),
    ("hydrostatic", {"dx": 0.05, "W": 0.06}, "too coarse for W"),
    ("dam-break", {"dx": 0.005}, "does not divide a = 0.05715 m"),
    ("dam-break", {"length": 7.31}, "does not divide length x a"),
    ("dam-break-3d", {"width": 0.1, "dx": 0.0142875}, "too coarse for width x a"),
    ("plate-hydrostatic", {"dx": 0.15}, "does not divide L = 1.0 m"),
    ("plate-hydrostatic", {"dx": 0.1, "wall_speed": 0.5}, "walls = 'particles'"),
    ("plate-hydrostatic", {"dx": 0.1, "walls": "faces", "wall_speed": 1000}, "half the span"),
    ("floating-box", {"dx": 0.03}, "does not divide W = 2.0 m"),
    ("dam-break-gate", {"A": 0.01, "L_gate": 0.13, "dx": 0.03}, r"leaves 0 cell\(s\) across A"),
    ("hydrostatic", {"H": 1e300}, r"'H': value 1e\+300 is out of range"),
    ("hydrostatic", {"c0": 1e200}, r"'c0': value 1e\+200 is out of range"),
    ("stokes-73.5", {"H": 1e300}, r"'H': value 1e\+300 is out of range"),
    ("cylinder-drop", {"E": 1e300}, r"'E': value 1e\+300 is out of range"),
    ("cantilever", {"b": 1e300}, r"'b': value 1e\+300 is out of range"),
])
def test_a_spacing_or_size_the_scene_cannot_build_is_refused(scene, setting, words):
    """The lattice rounds a length to whole cells while the walls stay put: hydrostatic at
    dx = 0.03 was a 0.51 m deep tank with a gap at a wall, and a tank narrower than a few cells
    had no water or NaN levels; sizes beyond any float's reach gave OverflowError tracebacks."""
    with pytest.raises(ConfigError, match=words):
        get(scene).resolve(setting)


def test_the_memory_check_names_a_count_beyond_any_float():
    from fluid.solver import FluidConfig, check_memory
    with pytest.raises(MemoryError, match="more than 1e300 particles"):
        check_memory(FluidConfig(dim=2, dx=0.02), 10 ** 400)


def test_a_structure_of_points_alone_writes_a_readable_frame(tmp_path):
    """A rigid body or point masses have no cells: their frames get vertex cells (a file of no
    cells made meshio.read exit with 'Inconsistent data!')."""
    from structure import BeamSection, Material, Structure, StructureMesh
    s = Structure(StructureMesh.line(4, 1.0))
    s.add_beams(BeamSection.rectangle(Material(210e9, 0.3, 7850.0), 0.02, 0.02))
    s.add_rigid_body("all")
    s.finalize()
    s.advance(1e-3)
    d = s.frame_data()
    p = PvdSeries(tmp_path, "structure")
    p.write(0.0, Frame("structure", d["points"], d["point_data"], d["cells"], d["cell_data"]))
    m = meshio.read(tmp_path / p.entries[0][1])
    assert len(m.points) == 5 and m.cells[0].type == "vertex" and len(m.cells[0].data) == 5


def test_a_structure_alone_lands_on_t_end_and_its_switch(tmp_path):
    """A stable step longer than the run (E = 1 Pa: 4.75 s against t_end 1.35 s) ended at
    4.75 s, past the damping switch; zeta = 0 reported an undamped beam's last sample as the
    settled deflection."""
    s = run(get("cantilever"), {"E": 1.0, "output_dt": 0.0, "progress_s": 0.0}, tmp_path / "a", quiet=True)
    assert s["t"] == pytest.approx(1.35, abs=1e-12) and s["steps"] == 2
    s = run(get("cantilever"), {"zeta": 0.0, "n_elements": 4, "t_end": 0.2, "output_dt": 0.0,
                                "progress_s": 0.0}, tmp_path / "b", quiet=True)
    assert np.isnan(s["metrics"]["deflection_error_rel"]) and s["t"] == pytest.approx(0.2, abs=1e-12)


def test_a_structure_too_stiff_for_the_fluid_step_stops_with_a_message(tmp_path):
    """The sub-cycle count had no cap: E = 1e300 hung in the first step. Now more than
    MAX_SUBSTEPS sub-steps per fluid step stop the run as unstable, with the ratio."""
    with pytest.raises(RunFailed, match=r"times shorter than the fluid's .* at most 10000 sub-steps"):
        run(get("plate-hydrostatic"), {"dx": 0.1, "h": 100.0, "t_end": 0.01, "output_dt": 0.0,
                                       "progress_s": 0.0}, tmp_path / "p", quiet=True)


def test_stiffness_damping_keeps_a_positive_stable_step():
    """(2/omega)(sqrt(1 + xi^2) - xi) cancelled to 0 at beta = 1e4 (advance then allowed only
    (0, 0]); the form without the cancellation is ~ 1/(omega xi) there."""
    from structure import BeamSection, Material, Structure, StructureMesh
    dts = []
    for beta in (0.0, 1e-6, 1e4):
        s = Structure(StructureMesh.line(8, 1.0))
        s.add_beams(BeamSection.rectangle(Material(210e9, 0.3, 7850.0), 0.02, 0.02))
        s.fix("start")
        if beta:
            s.add_damping("stiffness", beta)
        s.finalize()
        dts.append(s.stable_dt())
    safety = 0.9  # finalize's default
    w = safety * 2.0 / dts[0]
    xi = 0.5 * 1e-6 * w  # small: the textbook form is exact enough
    assert dts[1] == pytest.approx(safety * 2.0 / w * (np.sqrt(1.0 + xi * xi) - xi), rel=1e-9)
    xi = 0.5 * 1e4 * w   # ~1e9: sqrt(1 + xi^2) - xi = 1/(2 xi) to 1e-18
    assert dts[2] > 0 and dts[2] == pytest.approx(safety * 2.0 / w / (2.0 * xi), rel=1e-9)


def test_a_rigid_drop_saved_with_the_elastic_parameters_continues(tmp_path):
    """cylinder-drop-rigid recorded E, nu and rotary_scale (ignored) until they were taken out
    of its parameters; a restart file of such a run continues (retired_params)."""
    sc = get("cylinder-drop-rigid")
    a = tmp_path / "a"
    run(sc, {"dx": 0.0375, "t_end": 2e-4, "restart_dt": 1e-4, "output_dt": 0.0, "progress_s": 0.0},
        a, quiet=True)
    with np.load(a / "restart.npz") as f:
        arrays = {k: f[k] for k in f.files}
    cfg = json.loads(str(arrays["r_config"]))
    cfg["parameters"].update({"E": 75e9, "nu": 0.33, "rotary_scale": 16.0})
    arrays["r_config"] = np.array(json.dumps(cfg))
    np.savez(tmp_path / "old.npz", **arrays)
    s = run(sc, {"t_end": 3e-4}, tmp_path / "b", restart=tmp_path / "old.npz", quiet=True)
    assert s["status"] == "completed" and "E" not in s["parameters"]


def test_a_signal_after_the_last_step_is_named_in_the_summary(tmp_path, monkeypatch):
    """A Ctrl-C while the metrics are computed is not acted on (the run has ended); the summary
    says it came, so that a 'completed' after a Ctrl-C is not a puzzle."""
    sc = get("hydrostatic")
    metrics = sc.metrics

    def late(model, series, cfg):
        os.kill(os.getpid(), signal.SIGINT)
        return metrics(model, series, cfg)
    monkeypatch.setattr(sc, "metrics", late)
    s = run(sc, BASE, tmp_path / "l", quiet=True)
    assert s["status"] == "completed" and "Ctrl-C arrived after the last step" in s["message"]


def test_an_open_end_of_a_range_is_written_open():
    """A range without an upper bound reads [lo, inf): infinity itself is refused as not
    finite, and the message said "allowed: a number in [0.0, inf]" (a review helper)."""
    from cases.scene import Param
    assert Param("t_end", 1.0, "", lo=0.0).allowed() == "a number in [0.0, inf)"
    assert Param("x", 1.0, "").allowed() == "a number in (-inf, inf)"
    assert Param("n", 1, "", lo=1, hi=9).allowed() == "an integer in [1, 9]"
    with pytest.raises(ConfigError, match=r"'t_end': value inf is not finite; allowed: a number in \[0\.0, inf\)"):
        get("hydrostatic").resolve({"t_end": "inf"})
