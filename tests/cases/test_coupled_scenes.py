"""Coupled scenes: every scene runs a few steps through the runner (run contract, no
crossings, interface balance); plate-hydrostatic meets its deflection target at dx = 0.1;
floating-box meets its heave-period target at dx = 0.025 (its draft target does not hold
there: strict xfail); a rigid body entering water at 30 m/s stays bounded."""
import json

import numpy as np
import pytest

from cases.runner import run
from cases.scenes import get

SMOKE = {"floating-box": {"dx": 0.05, "W": 1.2, "sponge": 0.3},
         "plate-hydrostatic": {"dx": 0.1},
         "cylinder-drop": {"dx": 0.0164},
         "cylinder-drop-rigid": {"dx": 0.0164},
         "dam-break-gate": {"dx": 0.005}}


@pytest.mark.parametrize("name", sorted(SMOKE))
def test_coupled_scene_smoke(name, tmp_path):
    sc = get(name)
    s = run(sc, dict(SMOKE[name], max_steps=5, output_dt=0.0, progress_s=0.0), tmp_path)
    assert s["status"] == "completed" and s["steps"] == 5
    rows = (tmp_path / "coupling.csv").read_text().splitlines()
    head = rows[0].split(",")
    last = dict(zip(head, map(float, rows[-1].split(","))))
    assert last["crossings"] == 0
    assert last["net_force_error"] < 1e-13
    assert json.loads((tmp_path / "summary.json").read_text())["scene"] == name
    if name == "dam-break-gate":
        assert (tmp_path / "gate_tip.csv").read_text().splitlines()[0] == "t,dx,dy"


def test_plate_hydrostatic_deflection(tmp_path):
    s = run(get("plate-hydrostatic"), {"dx": 0.1, "t_end": 0.3, "output_dt": 0.0, "progress_s": 0.0}, tmp_path)
    m = s["metrics"]
    print("plate-hydrostatic dx 0.1:", {k: m[k] for k in ("deflection", "deflection_error_rel", "load_error_rel",
                                                         "substeps", "coupling_share")}, "wall", s["wall_s"])
    assert m["deflection_error_rel"] < 0.05
    assert m["load_error_rel"] < 0.01
    assert m["crossings"] == 0


@pytest.fixture(scope="module")
def floating_box_coarse(tmp_path_factory):
    """floating-box at dx = 0.025 (2 particles across the draft), full default run (2.5 s)."""
    out = tmp_path_factory.mktemp("fb")
    return run(get("floating-box"), {"dx": 0.025, "output_dt": 0.0, "progress_s": 0.0}, out)


def test_floating_box_heave_period(floating_box_coarse):
    s = floating_box_coarse
    m = s["metrics"]
    print("floating-box dx 0.025:", {k: m[k] for k in ("draft", "draft_error_rel", "draft_volume", "heave_period",
                                                      "heave_period_ref", "heave_period_error_rel", "heave_zeta",
                                                      "heave_fit_rms_rel", "heave_period_crossings")},
          "particles", s["particles"], "wall", s["wall_s"])
    assert m["crossings"] == 0
    assert m["heave_fit_rms_rel"] < 0.1          # the damped-oscillator fit describes the heave
    assert m["heave_period_error_rel"] < 0.10
    assert 0.05 < m["heave_zeta"] < 0.6          # radiation damping of a wide box, not a stuck body


@pytest.mark.xfail(strict=True, reason="the box floats about 0.25 dx too deep (12 % at dx = 0.025, "
                                       "5.7 % at dx = 0.0125): penalty contact on a truncated kernel")
def test_floating_box_draft(floating_box_coarse):
    assert floating_box_coarse["metrics"]["draft_error_rel"] < 0.02


def test_rigid_entry_at_30_m_s_stays_bounded(tmp_path):
    """A rigid cylinder entering at 30 m/s (c0 = 1480 m/s): no particle crosses the hull, the
    deepest penetration stays a small part of the contact thickness, the force stays finite."""
    s = run(get("cylinder-drop-rigid"), {"dx": 0.0164, "V": 30.0, "t_end": 0.001, "output_dt": 0.0,
                                         "progress_s": 0.0}, tmp_path)
    m = s["metrics"]
    print("rigid entry 30 m/s:", m)
    assert s["status"] == "completed"
    assert m["crossings"] == 0
    assert m["max_penetration_hc"] < 0.5
    assert m["s_D_end"] > 0.09
    assert np.isfinite(m["Cs_mean"]) and 0.5 < m["Cs_mean"] < 20.0
