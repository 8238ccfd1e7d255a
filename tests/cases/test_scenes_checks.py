"""Scene set-up checks: refused configurations (ConfigError naming the parameter), fluid
domains that hold the wall layers, and the particle fields of the coupled scenes' frames."""
import numpy as np
import pytest

from cases.scene import ConfigError
from cases.scenes import get


def test_floating_box_deeper_than_the_water_is_refused():
    sc = get("floating-box")
    with pytest.raises(ConfigError, match=r"parameter 'Hb': value 1\.0 .*allowed: Hb <= about"):
        sc.resolve({"Hb": 1.0, "rho_b": 900.0})
    with pytest.raises(ConfigError, match="'Hb'"):   # the heave (2 d - d0) reaches the floor
        sc.resolve({"Hb": 0.2, "rho_b": 900.0})
    sc.resolve({"Hb": 0.18, "rho_b": 600.0})          # deepest draft 0.166 m of H = 0.3 m, Hb 0.18 m
    # the deck under water at the deepest draft (0.249 m for Hb 0.18: accepted before, the
    # build made a box with a hole in its top; review helper)
    with pytest.raises(ConfigError, match=r"'rho_b': value 900\.0 .*the deck would go under"):
        sc.resolve({"Hb": 0.18, "rho_b": 900.0})


def test_plate_hydrostatic_needs_a_mid_span_node():
    sc = get("plate-hydrostatic")
    with pytest.raises(ConfigError, match=r"parameter 'n_elements': value 7 .*allowed: an even number"):
        sc.resolve({"n_elements": 7})
    sc.resolve({"n_elements": 8})


@pytest.mark.parametrize("name, over", [
    ("plate-hydrostatic", {"dx": 0.2}),
    ("plate-hydrostatic", {"dx": 0.25}),
    ("hydrostatic", {"dx": 0.125, "layers": 8}),
    ("floating-box", {"dx": 0.05, "W": 1.2, "sponge": 0.3, "layers": 8}),
    ("cylinder-drop", {"dx": 0.0375, "layers": 8}),
    ("dam-break-gate", {"dx": 0.019, "layers": 8}),
])
def test_fluid_domain_holds_the_wall_layers(name, over):
    """Coarse allowed spacings / many wall layers: the walls lie inside the fluid's domain
    (they used to leave it at step 1: 'boundary particle left the domain')."""
    sc = get(name)
    model = sc.build(sc.resolve(over))
    S = model.c.fluid_solver if hasattr(model, "c") else model.solver
    P = S.P
    n = P.n_local
    lo, hi = np.asarray(S.cfg.domain[0]), np.asarray(S.cfg.domain[1])
    assert (P.x[:n] > lo).all() and (P.x[:n] < hi).all()
    for _ in range(2):
        model.step()


def test_coupled_particle_frames_have_the_fluid_fields():
    """The coupled scenes' particles.vtu carry what the fluid-only scenes write."""
    plate = get("plate-hydrostatic")
    m = plate.build(plate.resolve({"dx": 0.1, "Hw": 1.0, "n_elements": 6}))
    hydro = get("hydrostatic")
    h = hydro.build(hydro.resolve({"dx": 0.125}))
    pc = [f for f in m.frames() if f.series == "particles"][0]
    pf = [f for f in h.frames() if f.series == "particles"][0]
    assert set(pc.point_data) == set(pf.point_data) == {"velocity", "pressure", "density", "kind", "gid"}
    P = m.c.fluid_solver.P
    n = P.n_local
    assert np.array_equal(pc.point_data["density"], P.rho[:n])
    assert np.array_equal(pc.point_data["gid"], P.gid[:n])
    assert {pc.point_data[k].dtype for k in ("kind", "gid")} == {np.dtype(np.int32), np.dtype(np.int64)}


@pytest.mark.parametrize("name, over, words", [
    # the FFT modes need their band sampled above its Nyquist rate (review helper: 0.261 / 0.328
    # errors from aliasing, no word)
    ("cantilever", {"sample_dt": 0.006}, r"'sample_dt': value 0\.006 s samples mode 2 .*allowed: sample_dt <= 0\.00367"),
    ("ring", {"sample_dt": 0.0025}, r"'sample_dt': value 0\.0025 s samples mode 3 .*allowed: sample_dt <= 0\.00150"),
    # c0 against the flow: the scenes share one threshold (fluid_model.check_sound_speed)
    ("dam-break-gate", {"c0": 1.0}, r"'c0': value 1\.0 m/s is below 5 x the escape speed .*allowed: c0 >= 8\.29"),
    ("plate-hydrostatic", {"c0": 1.0}, r"'c0': value 1\.0 m/s is below 5 x the column's speeds"),
    ("plate-hydrostatic", {"v_water": 50.0}, r"'c0': value 30\.0 m/s .* = 50 m/s .*allowed: c0 >= 250"),
    # the gate's refusals name the value and the bound (the built column, Hw in whole spacings)
    ("dam-break-gate", {"dx": 0.0125, "L_gate": 0.139}, r"'L_gate': value 0\.139 m .*height 0\.1375 m"),
    ("dam-break-gate", {"dx": 0.02}, r"'dx': value 0\.02 leaves the gate .* fewer than 4 elements; allowed: dx <= 0\.0195"),
    # (review helpers' stress runs) a hydrostatic tank below its sound speed ran to an
    # 'unstable' stop blaming cfl and alpha; one wall layer under a moving floor let the water
    # through; a heading near an axis was refused as 'a larger dx' that no dx could meet
    ("hydrostatic", {"c0": 1.0}, r"'c0': value 1\.0 m/s is below 5 x the column's speed scale"),
    ("stokes-73.5", {"layers": 1}, r"'layers': value 1 wall layer under the moving floor .*layers >= 2"),
    ("stokes-73.5-3d", {"dx": 1.5, "heading": 0.001, "width": 24.0}, r"'heading': value 0\.001 degrees makes "
                                                                        r"the periodic length"),
])
def test_scene_refuses_what_its_metrics_cannot_use(name, over, words):
    with pytest.raises(ConfigError, match=words):
        get(name).resolve(over)


@pytest.mark.parametrize("name, over, keys", [
    ("cantilever", {"t_end": 1.21, "n_elements": 4}, ["deflection_error_rel"]),
    ("cantilever", {"t_free": 0.6, "t_end": 0.03, "n_elements": 4},
     ["deflection_error_rel", "freq1_error_rel", "freq2_error_rel"]),
    ("ring", {"t_end": 0.008, "n_elements": 58}, ["mode2_error_rel"]),
])
def test_a_short_structure_run_writes_nan_and_says_so(name, over, keys, tmp_path):
    """A run that ends before the metrics' window (Scene.metrics_from) writes them as NaN and
    says so in summary.json (review helper: a cantilever to 1.21 s, 0.01 s of damping, read
    0.668; half a period of mode 1 0.873; a ring to 0.008 s 0.258; each without a word)."""
    from cases.runner import run
    s = run(get(name), dict(over, output_dt=0.0, progress_s=0.0), tmp_path, quiet=True)
    assert s["status"] == "completed"
    assert "ends before" in s["message"]
    for k in keys:
        assert s["metrics"][k] is None or np.isnan(s["metrics"][k]), (k, s["metrics"][k])


def test_short_coupled_runs_write_nan(tmp_path):
    """The same for the coupled scenes whose metrics need a window: the plate's acoustic
    period, the rigid hull's s = 0.1 D, the gate's peak (a gate run to 0.05 s read its t_end
    as the peak time)."""
    from cases.runner import run
    cases = [("plate-hydrostatic", {"dx": 0.1, "t_end": 0.02}, ["deflection_error_rel", "load_error_rel"]),
             ("cylinder-drop-rigid", {"dx": 0.0164, "t_end": 0.001}, ["slamming_cw_error_rel", "Cs_mean"]),
             ("dam-break-gate", {"dx": 0.005, "t_end": 0.01}, ["tip_dx_max", "t_tip_dx_max", "tip_dy_max"])]
    for name, over, keys in cases:
        s = run(get(name), dict(over, output_dt=0.0, progress_s=0.0), tmp_path / name, quiet=True)
        assert s["status"] == "completed" and "ends before" in s["message"], name
        for k in keys:
            assert s["metrics"][k] is None or np.isnan(s["metrics"][k]), (name, k, s["metrics"][k])


def test_cantilever_free_phase_too_short_for_its_fft():
    """t_free under 5 periods of mode 1 (0.30 s): freq1 is NaN at any t_end (half a period
    read an 87 % error); mode 2 (21 periods in 0.2 s) and the settled deflection are still
    measured (one mode's failure blanked both before)."""
    from cases.runner import run
    import tempfile
    with tempfile.TemporaryDirectory() as d:
        s = run(get("cantilever"), {"n_elements": 4, "t_free": 0.2, "t_end": 0.35, "output_dt": 0.0,
                                    "progress_s": 0.0}, d, quiet=True)
    m = s["metrics"]
    assert np.isnan(m["freq1_error_rel"])
    assert abs(m["freq2_error_rel"] - m["freq2_eig_error_rel"]) < 2e-3
    assert m["deflection_error_rel"] < 1e-2
    assert s["message"].startswith("no value (NaN) for freq1_error_rel:")  # and why, in words


@pytest.mark.parametrize("over, words", [
    ({"B": 1.7}, r"'B': value 1\.7 m leaves no free surface beside the box .*B <= W/2 - 2 dx = 0\.975"),
    ({"sponge": 0.8}, r"'sponge': value 0\.8 leaves fewer than two columns .*sponge <= W/2 - B - 2 dx = 0\.775"),
    ({"sponge_rate": 2e4}, r"'sponge_rate': value 20000\.0 1/s .*sponge_rate <= c0 / \(cfl h\) = 1758"),
    ({"fit_periods": 1.0}, r"'fit_periods': value 1\.0 is out of range"),
])
def test_floating_box_refusals(over, words):
    """Review helper's cases: a box wider than the level's window (it read 'narrower than 0.8 W'
    with no value, or blamed the sponge with a negative bound), a sponge leaving no level
    columns (draft NaN at the stated bound), a sponge rate beyond its explicit kick's stability
    (2e4 1/s stopped as 'unstable' naming a wall row), a fit window too short to be unbiased."""
    with pytest.raises(ConfigError, match=words):
        get("floating-box").resolve(over)


def test_floating_box_released_at_its_draft_has_no_heave_period(tmp_path):
    """Released at the equilibrium draft (d0_factor 1) the box only creeps (the contact's
    bias): the fit's zeta sat at its bound and the run reported a period of 6.0 s, error 7.4
    (review helper); with fewer than 3 zero crossings the heave metrics are NaN."""
    from cases.runner import run
    s = run(get("floating-box"), {"dx": 0.025, "d0_factor": 1.0, "output_dt": 0.0, "progress_s": 0.0},
            tmp_path, quiet=True)
    m = s["metrics"]
    assert all(np.isnan(m[k]) for k in ("heave_period", "heave_period_error_rel", "heave_zeta",
                                         "heave_period_crossings"))
    assert np.isfinite(m["draft_error_rel"])


def test_a_structure_leaving_the_water_stops_the_run(tmp_path):
    """A gate of E = 1 Pa fell through the tank's floor, 18.5 m in 2 s, and the run
    'completed' (review helper): a structure node outside the fluid's domain stops it as
    unstable, naming the node."""
    from cases.runner import RunFailed, run
    with pytest.raises(RunFailed, match=r"interface node \d+ of the structure .* left the fluid's domain"):
        run(get("dam-break-gate"), {"dx": 0.01, "t_end": 0.3, "E": 1.0, "output_dt": 0.0, "progress_s": 0.0},
            tmp_path, quiet=True)


def test_a_light_plate_whose_contact_sets_a_small_step_runs(tmp_path):
    """rho_s = 1 kg/m^3: the contact's bound makes the coupled step 1/1000 of the fluid's own
    from the first window. The fluid's dt floor is relative to the first step taken, so that
    is no collapse (measured against the fluid's own first step it stopped at step 0)."""
    from cases.runner import run
    s = run(get("plate-hydrostatic"), {"dx": 0.1, "t_end": 0.005, "rho_s": 1.0, "output_dt": 0.0,
                                       "progress_s": 0.0}, tmp_path, quiet=True)
    assert s["status"] == "completed" and s["steps"] > 1000


def test_a_metric_nan_by_design_is_not_called_missing_data(tmp_path):
    """The elastic ring's slamming_cw_error_rel is NaN at any length (it slows down; the fit is
    for a constant speed): the summary's note said the data its window needs was not in the
    run, i.e. that a longer run would give it (review helpers). A whole run's note now gives
    the scene's reason, and the metric stays NaN under its stable name."""
    import math
    from cases.runner import run
    s = run(get("cylinder-drop"), {"dx": "0.0164", "output_dt": "0"}, tmp_path, quiet=True)
    assert s["status"] == "completed", s["message"]
    assert s["message"].startswith("slamming_cw_error_rel is NaN by design: the ring slows down"), s["message"]
    assert "data their windows need" not in s["message"]
    m = s["metrics"]["slamming_cw_error_rel"]
    assert m is None or math.isnan(m)
    assert all(v is not None and math.isfinite(v) for k, v in s["metrics"].items() if k != "slamming_cw_error_rel")
