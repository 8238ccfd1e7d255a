"""`cases report`: one row per resolution with wall time, count and every metric; a PNG."""
import json

from cases.report import report
from cases.scenes import get


def test_report_rows_and_plot(tmp_path, capsys):
    rows = report(get("hydrostatic"), [0.1, 0.05], {"t_end": "0.2", "output_dt": "0"}, tmp_path)
    assert [r["value"] for r in rows] == [0.1, 0.05]
    assert rows[1]["particles"] > 2 * rows[0]["particles"]  # walls grow slower than the water
    for r in rows:
        assert r["wall_s"] > 0 and "pressure_error_rel" in r
    out = capsys.readouterr().out
    assert "pressure_error_rel" in out and "wall_s" in out
    data = json.loads((tmp_path / "report.json").read_text())
    assert data["param"] == "dx" and len(data["rows"]) == 2
    assert (tmp_path / "report.png").stat().st_size > 1000


def test_report_variants_and_collapse(tmp_path, capsys):
    """A scene with start variants runs each value once per variant; a --set of the parameter
    a variant sets runs that setting once."""
    import copy
    sc = copy.copy(get("hydrostatic"))
    sc.report_variants = {"soft": {"c0": 20.0}, "stiff": {"c0": 40.0}}
    fixed = {"t_end": "0.1", "output_dt": "0"}
    rows = report(sc, [0.1], fixed, tmp_path / "a")
    assert [(r["variant"], r["value"]) for r in rows] == [("soft", 0.1), ("stiff", 0.1)]
    assert rows[1]["steps"] > rows[0]["steps"]  # the stiffer fluid takes shorter steps
    out = capsys.readouterr().out
    assert "variant" in out and "soft" in out and "stiff" in out
    assert (tmp_path / "a" / "soft_dx_0.1" / "summary.json").exists()
    assert (tmp_path / "a" / "report.png").stat().st_size > 1000
    rows = report(sc, [0.1], {**fixed, "c0": "30"}, tmp_path / "b")
    assert len(rows) == 1 and rows[0]["variant"] == "c0=30"  # named after what is run


def test_wave_scenes_report_ramp_and_developed():
    for name in ("stokes-73.5", "stokes-294"):
        v = get(name).report_variants
        assert v["ramp"]["developed"] is False and v["developed"]["developed"] is True


def test_report_reuses_finished_runs(tmp_path, capsys):
    """A finished run with the same parameters (output intervals aside) is reused, not rerun;
    a changed physical parameter, an unfinished run or ``rerun`` runs it again."""
    sc = get("hydrostatic")
    fixed = {"t_end": "0.1", "output_dt": "0"}
    first = report(sc, [0.1], fixed, tmp_path)
    summary = tmp_path / "dx_0.1" / "summary.json"
    stamp = summary.stat().st_mtime_ns
    capsys.readouterr()
    again = report(sc, [0.1], {**fixed, "output_dt": "0.05", "progress_s": "0"}, tmp_path)
    assert "reused" in capsys.readouterr().out
    assert summary.stat().st_mtime_ns == stamp
    assert again[0]["wall_s"] == first[0]["wall_s"] and again[0]["steps"] == first[0]["steps"]
    report(sc, [0.1], {**fixed, "c0": "30"}, tmp_path)
    assert "reused" not in capsys.readouterr().out
    report(sc, [0.1], {**fixed, "c0": "30"}, tmp_path, rerun=True)
    assert "reused" not in capsys.readouterr().out
    data = json.loads(summary.read_text())
    data["status"] = "unstable"
    summary.write_text(json.dumps(data))
    report(sc, [0.1], {**fixed, "c0": "30"}, tmp_path)
    assert "reused" not in capsys.readouterr().out


def test_report_reruns_a_run_made_by_other_code(tmp_path, capsys):
    """The summary records a digest of the solver's sources; a finished run whose digest differs
    (other code, or a summary from before digests) is run again, not mixed into the report."""
    from cases.provenance import code_digest
    sc = get("hydrostatic")
    fixed = {"t_end": "0.1", "output_dt": "0"}
    report(sc, [0.1], fixed, tmp_path)
    summary = tmp_path / "dx_0.1" / "summary.json"
    data = json.loads(summary.read_text())
    assert data["code"] == code_digest() and len(data["code"]) == 16
    capsys.readouterr()
    report(sc, [0.1], fixed, tmp_path)
    assert "reused" in capsys.readouterr().out
    for stale in ("0123456789abcdef", None):
        data["code"] = stale
        summary.write_text(json.dumps(data))
        report(sc, [0.1], fixed, tmp_path)
        out = capsys.readouterr().out
        assert "made by other code" in out and "reused" not in out
        assert json.loads(summary.read_text())["code"] == code_digest()
        data = json.loads(summary.read_text())


def test_report_table_columns_stay_aligned_with_long_metric_names():
    """A metric name longer than the 14-character cells (pressure_error_rel) widens its
    column instead of pushing its header past the values (found by a review helper)."""
    from cases.report import format_table
    row = {"variant": "ramp", "value": 0.5, "particles": 10, "elements": 0, "steps": 5, "wall_s": 1.0,
           "pressure_error_rel": 0.1, "x": 2.0}
    head, line = format_table([row], "dx", ["pressure_error_rel", "x"]).splitlines()
    assert len(head) == len(line)
    assert head.index("pressure_error_rel") + len("pressure_error_rel") == line.index("0.1") + 3


def test_report_keeps_the_other_runs_when_one_is_refused_or_unstable(tmp_path, capsys):
    """A run refused at its build (the memory check, after the parameters' checks passed) or
    gone unstable leaves the other runs in the table, and the report says which failed and
    why, also in report.json (a refused build ended the whole report with no table and no
    report.json, an older report's report.json left in place; review helper)."""
    from fluid.solver import StabilityError
    from cases.scenes.hydrostatic import Hydrostatic

    class Flaky(Hydrostatic):
        def build(self, cfg):
            if cfg["dx"] == 0.05:
                raise MemoryError("injected: does not fit")
            model = super().build(cfg)
            if cfg["dx"] == 0.125:
                def unstable():
                    raise StabilityError("injected blow-up")
                model.step = unstable
            return model

    (tmp_path / "report.json").write_text('{"rows": ["an older report"]}')
    rows = report(Flaky(), [0.1, 0.125, 0.05], {"t_end": "0.02", "output_dt": "0", "progress_s": "0"}, tmp_path)
    assert [r["value"] for r in rows] == [0.1]
    out = capsys.readouterr().out
    assert "dx_0.125 (unstable)" in out and "injected blow-up" in out
    assert "dx_0.05 (refused)" in out and "does not fit" in out
    data = json.loads((tmp_path / "report.json").read_text())
    assert [r["value"] for r in data["rows"]] == [0.1]
    assert [(f["value"], f["status"]) for f in data["failed"]] == [(0.125, "unstable"), (0.05, "refused")]


def test_report_refuses_a_value_given_twice(tmp_path):
    """--dx 0.1,0.10 ran 0.1 once and tabled its reused copy as a second row, a copy passing
    for a second measurement (review helper): refused before any run, naming the value."""
    import pytest
    from cases.scene import ConfigError
    with pytest.raises(ConfigError, match=r"parameter 'dx': value 0\.1 is given 2 times; allowed: each value once"):
        report(get("hydrostatic"), ["0.1", "0.05", "0.10"], {"t_end": "0.02"}, tmp_path / "r")
    assert not (tmp_path / "r").exists()


def test_report_with_a_missing_run_exits_nonzero(tmp_path):
    """A report whose table lacks a run (here dx 1e-5, refused by the memory check at its build)
    ends with exit status 3 and says so on stderr (it ended with 0: a script could not tell a
    partial report from a whole one); the other run's row and report.json are written."""
    from case_helpers import cli
    r = cli("report", "hydrostatic", "--dx", "0.1,1e-5", "--set", "t_end=0.02", "--set", "output_dt=0",
            "--out", tmp_path / "r", cwd=tmp_path)
    assert r.returncode == 3, (r.returncode, r.stderr[-2000:])
    assert "Traceback" not in r.stderr
    assert "1 of 2 runs of the report gave no row" in r.stderr
    data = json.loads((tmp_path / "r" / "report.json").read_text())
    assert [row["value"] for row in data["rows"]] == [0.1] and data["failed"][0]["status"] == "refused"
