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
