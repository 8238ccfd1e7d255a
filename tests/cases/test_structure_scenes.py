"""The structure scenes (cantilever, ring) through the runner: registry, parameter checks,
short runs with their metrics, outputs."""
import json
import math

import pytest

from cases.runner import run
from cases.scene import ConfigError
from cases.scenes import registry


def test_registered_with_report_settings():
    reg = registry()
    for name in ("cantilever", "ring"):
        sc = reg[name]
        assert sc.report_param == "n_elements" and len(sc.report_values) >= 3
        assert "n_elements" in sc.all_params()


def test_bad_parameters_are_named():
    reg = registry()
    with pytest.raises(ConfigError, match="'n_elements'.*out of range"):
        reg["cantilever"].resolve({"n_elements": 1})
    with pytest.raises(ConfigError, match="'P'"):
        reg["cantilever"].resolve({"P": 0.0})
    with pytest.raises(ConfigError, match="'wall'"):
        reg["ring"].resolve({"wall": 0.1})


def test_cantilever_short_run(tmp_path):
    s = run(registry()["cantilever"], {"n_elements": 8, "t_free": 0.6, "t_end": 0.7, "output_dt": 0.35},
            tmp_path, quiet=True)
    m = s["metrics"]
    assert s["status"] == "completed" and s["elements"] == 8
    assert m["deflection_error_rel"] < 1e-2
    # the FFT of the explicit run matches the eigenvalues of the same model
    assert abs(m["freq1_error_rel"] - m["freq1_eig_error_rel"]) < 2e-3
    assert abs(m["freq2_error_rel"] - m["freq2_eig_error_rel"]) < 2e-3
    assert m["freq1_error_rel"] < 1e-2 and m["freq2_error_rel"] < 4e-2  # 8 elements: 0.8 %, 3 %
    assert (tmp_path / "structure.pvd").exists() and (tmp_path / "energy.csv").exists()
    assert json.loads((tmp_path / "summary.json").read_text())["metrics"]["stable_dt"] > 0


def test_ring_short_run_and_few_steps(tmp_path):
    s = run(registry()["ring"], {"n_elements": 58, "t_end": 0.056, "output_dt": 0.0}, tmp_path / "a", quiet=True)
    m = s["metrics"]
    assert m["mode2_error_rel"] < 2e-2 and m["mode3_error_rel"] < 2e-2
    assert m["mode2_eig_error_rel"] < 2e-2 and m["mode3_eig_error_rel"] < 2e-2
    # the default (paper) resolution builds and steps; its stable dt is the reported one
    s = run(registry()["ring"], {"max_steps": 5}, tmp_path / "b", quiet=True)
    assert s["steps"] == 5 and s["elements"] == 232
    assert 2.0e-7 < s["metrics"]["stable_dt"] < 3.5e-7
    assert math.isclose(s["metrics"]["element_size"], 4.1e-3, rel_tol=1e-2)
