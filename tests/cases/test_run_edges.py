"""Edges of the run contract: a continuation whose end the saved state is already past, where a
continued run writes and which frames its .pvd lists, a parameter given two values, and the
first timed run of a report (numba's first-use cost)."""
import json
import time
import xml.etree.ElementTree as ET

import meshio
import pytest

from cases.report import WARM_UP, report
from cases.runner import run
from cases.scene import ConfigError
from cases.scenes import get, registry
from cases.scenes.hydrostatic import Hydrostatic

from case_helpers import BASE, cli


def one_error_line(r):
    assert r.returncode == 2, (r.stdout, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and "Traceback" not in r.stderr, r.stderr
    return lines[0]


def pvd_frames(folder, name="particles"):
    root = ET.parse(folder / f"{name}.pvd").getroot()
    return [(float(e.get("timestep")), folder / e.get("file")) for e in root.iter("DataSet")]


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    """A finished hydrostatic run whose restart file holds its state at t = 0.04 (of 0.05)."""
    out = tmp_path_factory.mktemp("saved")
    summary = run(get("hydrostatic"), BASE, out, quiet=True)
    return out, summary


def test_restart_refuses_an_end_the_saved_state_is_past(saved, tmp_path):
    """--t-end before the saved state's time (or max_steps below its steps) would take no step
    and record the saved state as the end of a run to an earlier time: refused before work."""
    out, full = saved
    with pytest.raises(ConfigError, match=r"'t_end': value 0\.01 is before .* allowed: t_end >= 0\.04"):
        run(get("hydrostatic"), {"t_end": "0.01"}, tmp_path / "a", restart=out / "restart.npz", quiet=True)
    with pytest.raises(ConfigError, match=r"'max_steps': value 2 is below the \d+ steps .* allowed"):
        run(get("hydrostatic"), {"max_steps": "2"}, tmp_path / "a", restart=out / "restart.npz", quiet=True)
    assert not (tmp_path / "a").exists()
    line = one_error_line(cli("run", "hydrostatic", "--restart", str(out / "restart.npz"), "--t-end", "0.01",
                              "--out", str(tmp_path / "c")))
    assert "'t_end'" in line and "0.01" in line and "allowed" in line
    assert not (tmp_path / "c").exists()
    # the saved run's own end (and any later one) continues
    s = run(get("hydrostatic"), {"t_end": "0.05"}, tmp_path / "b", restart=out / "restart.npz", quiet=True)
    assert s["status"] == "completed" and s["steps"] == full["steps"] and s["run_id"] == full["run_id"]


def test_restart_without_out_continues_in_the_restart_files_folder(tmp_path):
    """`run SCENE --restart DIR/restart.npz` goes on in DIR (README), not in runs/SCENE, where
    it replaced the records of whatever run was there."""
    other = cli("run", "hydrostatic", "--dx", "0.1", "--t-end", "0.02", "--quiet", cwd=tmp_path)
    assert other.returncode == 0, other.stderr
    default = tmp_path / "runs" / "hydrostatic"
    before = (default / "summary.json").read_text()
    args = [f"{k}={v}" for k, v in BASE.items() if k != "t_end"]
    r = cli("run", "hydrostatic", "--t-end", "0.05", "--out", "A", *sum((["--set", a] for a in args), []),
            "--quiet", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    r = cli("run", "hydrostatic", "--restart", "A/restart.npz", "--t-end", "0.06", "--quiet", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert str((tmp_path / "A").resolve()) in r.stdout
    assert (default / "summary.json").read_text() == before  # the other run's record is untouched
    s = json.loads((tmp_path / "A" / "summary.json").read_text())
    assert s["status"] == "completed" and s["t"] >= 0.06 - 1e-12 and s["parameters"]["t_end"] == 0.06
    times = [t for t, _ in pvd_frames(tmp_path / "A")]
    assert times[0] == 0.0 and times == sorted(times) and times[-1] >= 0.06 - 1e-9


def test_restart_into_another_runs_folder_lists_only_its_own_frames(saved, tmp_path):
    """A folder holding another run's frames under the same file names: the continued run's
    .pvd must not list them as its own earlier frames (they are of another spacing)."""
    out, full = saved
    B = tmp_path / "B"
    other = run(get("hydrostatic"), {"dx": 0.1, "t_end": 0.06, "output_dt": 0.02, "progress_s": 0.0}, B,
                quiet=True)
    assert other["particles"] != full["particles"]
    s = run(get("hydrostatic"), {"t_end": "0.06"}, B, restart=out / "restart.npz", quiet=True)
    frames = pvd_frames(B)
    assert frames and all(f.is_file() for _, f in frames)
    counts = {len(meshio.read(f).points) for _, f in frames}
    assert counts == {s["particles"]}, counts
    assert frames[0][0] >= 0.04 - 1e-9  # only what this continuation wrote here
    # continued in its own folder, the run keeps its earlier frames
    A = tmp_path / "A"
    run(get("hydrostatic"), BASE, A, quiet=True)
    run(get("hydrostatic"), {"t_end": "0.06"}, A, restart=A / "restart.npz", quiet=True)
    frames = pvd_frames(A)
    assert frames[0][0] == 0.0 and len(frames) >= 4 and all(f.is_file() for _, f in frames)
    assert len({f for _, f in frames}) == len(frames)


def test_a_parameter_given_two_values_is_refused(tmp_path):
    for args in (["--dx", "0.05", "--set", "dx=0.04"], ["--set", "c0=30", "--set", "c0=40"],
                 ["--t-end", "0.01", "--set", "t-end=0.02"]):
        line = one_error_line(cli("run", "hydrostatic", "--set", "output_dt=0", *args,
                                  "--out", str(tmp_path / "o"), "--quiet"))
        key = args[-1].split("=")[0].replace("-", "_")
        a, b = (x.split("=")[-1] for x in (args[1], args[-1]))
        assert f"'{key}'" in line and a in line and b in line and "one value" in line, line
        assert not (tmp_path / "o").exists()
    r = cli("run", "hydrostatic", "--dx", "0.1", "--set", "dx=0.10", "--t-end", "0.01", "--set", "output_dt=0",
            "--out", str(tmp_path / "same"), "--quiet")
    assert r.returncode == 0, r.stderr  # the same value twice (in any spelling) is no conflict


def test_an_older_restart_file_refused_leaves_its_folder_as_it_was(saved, tmp_path):
    """A restart file written before r_clock and run_id existed: an end its state is past is
    refused from the model's own clock in the file, before the folder's records are touched."""
    import shutil
    import numpy as np
    from cases import output
    out = tmp_path / "old"
    shutil.copytree(saved[0], out)
    st = output.load_npz(out / "restart.npz")
    st.pop("r_clock")
    cfg = json.loads(str(st["r_config"]))
    cfg.pop("run_id")
    st["r_config"] = np.array(json.dumps(cfg))
    output.save_npz(out / "restart.npz", st)
    before = {f: (out / f).read_text() for f in ("summary.json", "config.json")}
    with pytest.raises(ConfigError, match=r"'t_end': value 0\.01 is before"):
        run(get("hydrostatic"), {"t_end": "0.01"}, out, restart=out / "restart.npz", quiet=True)
    assert {f: (out / f).read_text() for f in before} == before


class SlowFirstStep(Hydrostatic):
    """The hydrostatic tank whose first step in the process takes 1.5 s longer, as the first
    call of a numba kernel does while it compiles."""

    def __init__(self):
        self.first, self.builds = True, 0

    def build(self, cfg):
        self.builds += 1
        model = super().build(cfg)
        step = model.step

        def slow():
            if self.first:
                self.first = False
                time.sleep(1.5)
            step()
        model.step = slow
        return model


def test_report_first_timed_run_is_not_charged_the_first_use_cost(tmp_path, capsys):
    sc = SlowFirstStep()
    fixed = {"t_end": "0.02", "output_dt": "0"}
    rows = report(sc, [0.1, 0.05], fixed, tmp_path)
    assert [r["value"] for r in rows] == [0.1, 0.05]
    assert rows[0]["wall_s"] < 1.0, rows  # the coarse run takes milliseconds
    assert not (tmp_path / WARM_UP).exists()
    builds = sc.builds
    capsys.readouterr()
    report(sc, [0.1, 0.05], fixed, tmp_path)  # everything reused: nothing run, no warm-up
    assert capsys.readouterr().out.count("reused") == 2 and sc.builds == builds


def test_interrupted_report_says_how_to_resume(tmp_path, capsys, monkeypatch):
    """Ctrl-C in `cases report` ends like one in `cases run`: a line saying what is kept and
    exit code 130, not a traceback."""
    import cases.report
    from cases.__main__ import main

    def interrupted(*a, **k):
        raise KeyboardInterrupt
    monkeypatch.setattr(cases.report, "report", interrupted)
    try:
        rc = main(["report", "hydrostatic", "--dx", "0.1", "--out", str(tmp_path / "r")])
    except KeyboardInterrupt:
        pytest.fail("the KeyboardInterrupt escaped main (a traceback for the user)")
    assert rc == 130
    err = capsys.readouterr().err
    assert "interrupted" in err and str(tmp_path / "r") in err and "resumes" in err


def test_a_new_run_removes_what_an_earlier_run_left_in_its_folder(saved, tmp_path):
    """A fresh run into a folder that holds another run's restart.npz, last_good.npz and more
    ParaView frames than it writes itself: those would pass for its own, so they go."""
    import shutil
    out = tmp_path / "reused"
    shutil.copytree(saved[0], out)
    (out / "last_good.npz").write_bytes((out / "restart.npz").read_bytes())
    old = sorted(p.name for p in (out / "particles").iterdir())
    assert len(old) >= 3 and (out / "restart.npz").exists()
    (out / "notes.txt").write_text("mine")
    s = run(get("hydrostatic"), {**BASE, "restart_dt": 0.0, "output_dt": 0.0}, out, quiet=True)
    assert s["status"] == "completed"
    assert not (out / "restart.npz").exists() and not (out / "last_good.npz").exists()
    listed = [f.name for _, f in pvd_frames(out)]
    assert sorted(p.name for p in (out / "particles").iterdir()) == sorted(listed)
    assert len(listed) == 2 and len(listed) < len(old)  # first and last frame only
    assert (out / "notes.txt").read_text() == "mine"  # what no run wrote stays


@pytest.mark.parametrize("name", sorted(n for n, sc in registry().items() if "dx" in sc.all_params()))
def test_every_fluid_scene_refuses_a_spacing_too_fine_before_making_its_lattice(name, tmp_path):
    """A thousandth of the default spacing (10^6 to 10^9 times the particles) stops with the
    count and the memory it needs, before the lattice is made (fluid.geometry.lattice checks the
    water's rows first): at most a few MiB allocated and no folder written. Before the check
    moved there, stokes-73.5 at dx = 1 mm (441 million rows) was killed by the system's
    out-of-memory killer while making its arrays, with no message."""
    import tracemalloc
    sc = registry()[name]
    tracemalloc.start()
    try:
        with pytest.raises(ConfigError, match=rf"scene '{name}' with these parameters does not fit in memory: "
                                              r"fluid: \d+ particles at dx = .* need about .* GiB, more than"):
            run(sc, {"dx": sc.all_params()["dx"].default / 1000}, tmp_path / "o", quiet=True)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 64 * 2 ** 20
    assert not (tmp_path / "o" / "config.json").exists()


class TooBig(Hydrostatic):
    """The hydrostatic tank whose build runs out of memory (as a too fine dx does)."""

    def build(self, cfg):
        from fluid.solver import check_memory, FluidConfig
        check_memory(FluidConfig(dim=3, dx=cfg["dx"]), 10 ** 11)


def refused_untouched(saved, tmp_path, scene, match):
    """run(scene) into a copy of an earlier run's folder is a ConfigError matching ``match``,
    and the folder keeps every file it had."""
    import shutil
    out = tmp_path / "o"
    shutil.copytree(saved[0], out)
    before = sorted(p.relative_to(out) for p in out.rglob("*"))
    with pytest.raises(ConfigError, match=match):
        run(scene, {"t_end": "0.01"}, out, quiet=True)
    assert sorted(p.relative_to(out) for p in out.rglob("*")) == before


def test_a_scene_too_big_for_the_memory_is_a_parameter_error(saved, tmp_path):
    """Refused as a parameter error; the folder's earlier run keeps its files, its summary too
    (the record of what it wrote, for the next run there)."""
    refused_untouched(saved, tmp_path, TooBig(), r"scene 'hydrostatic' with these parameters does not fit in "
                                                 r"memory: fluid: 100000000000 particles")


class Unbuildable(Hydrostatic):
    """The hydrostatic tank with water above water: the hydrostatic start refuses it."""

    def build(self, cfg):
        import numpy as np
        from cases.fluid_model import new_particles
        from fluid.geometry import box_walls, lattice
        from fluid.hydrostatic import initialise
        dx = cfg["dx"]
        water = np.vstack([lattice((0, 0), (0.5, 0.1), dx, 2), lattice((0, 0.3), (0.5, 0.4), dx, 2)])
        initialise(new_particles(water, box_walls((0, 0), (0.5, 0.5), dx, 2, 3)), dx, 1, 9.81, 0, 1000.0, 20.0,
                   7.0, 2)


def test_a_scene_its_build_refuses_is_a_parameter_error(saved, tmp_path):
    """A ValueError from a scene's build (a set-up its parameters' checks let through; a size
    of 1e300 ended in a traceback from the lattice, found by a review helper) is one error line
    before any work, the folder as it was."""
    refused_untouched(saved, tmp_path, Unbuildable(), r"scene 'hydrostatic' cannot be built with these parameters: "
                                                      r"ValueError: hydrostatic start: the water in the column")


def test_ctrl_c_while_building_does_not_name_an_earlier_runs_record(tmp_path, capsys, monkeypatch):
    """A Ctrl-C while the scene is built leaves the folder as it was, the earlier run's
    summary.json with it: the command line named that completed record as the interrupted
    run's ("the run's record is in .../summary.json"; review helper). A Ctrl-C during the
    steps still names the record it wrote."""
    from cases.__main__ import main
    out = tmp_path / "o"
    run(get("hydrostatic"), BASE, out, quiet=True)
    earlier = (out / "summary.json").read_text()

    def interrupted(self, cfg):
        raise KeyboardInterrupt
    with monkeypatch.context() as m:
        m.setattr(Hydrostatic, "build", interrupted)
        assert main(["run", "hydrostatic", "--dx", "0.1", "--t-end", "0.02", "--out", str(out), "--quiet"]) == 130
    err = capsys.readouterr().err
    assert "record is in" not in err and "no record of this run" in err and "earlier run's" in err
    assert (out / "summary.json").read_text() == earlier

    build = Hydrostatic.build

    def stops(self, cfg):
        model = build(self, cfg)

        def step():
            raise KeyboardInterrupt
        model.step = step
        return model
    monkeypatch.setattr(Hydrostatic, "build", stops)
    assert main(["run", "hydrostatic", "--dx", "0.1", "--t-end", "0.02", "--out", str(out), "--quiet"]) == 130
    assert f"the run's record is in {out / 'summary.json'}" in capsys.readouterr().err
    assert json.loads((out / "summary.json").read_text())["status"] == "interrupted"


def test_run_prints_the_summarys_message(tmp_path, capsys):
    """A completed run whose summary carries a message (stopped at max_steps long before
    t_end, NaN metrics) printed its metrics as a whole run's, the message only in
    summary.json (review helper)."""
    from cases.__main__ import main
    assert main(["run", "hydrostatic", "--dx", "0.1", "--t-end", "0.5", "--set", "max_steps=2",
                 "--out", str(tmp_path), "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "note: stopped at max_steps = 2" in out and "t_end = 0.5 s" in out
    assert main(["run", "hydrostatic", "--dx", "0.1", "--t-end", "0.02", "--out", str(tmp_path), "--quiet"]) == 0
    assert "note:" not in capsys.readouterr().out
