"""Scene stokes-73.5-3d (cases/scenes/stokes_3d.py): the 2D scenes' wave generator, floor and
metrics in a doubly periodic 3D tank, the wave heading at an angle to the axes."""
import math

import numpy as np
import pytest

from cases.runner import run
from cases.scene import ConfigError
from cases.scenes import get
from fluid.particles import Kind

L = 73.5


def test_tank_at_45_degrees_holds_one_wave_length_along_the_heading():
    sc = get("stokes-73.5-3d")
    cfg = sc.resolve({"dx": 2.0})
    w = sc.wave(cfg)
    assert tuple(w.direction) == pytest.approx((math.sqrt(0.5), math.sqrt(0.5)), rel=1e-15)
    Lx, Ly = sc.lengths(cfg, w)
    assert Lx == pytest.approx(L * math.sqrt(2.0), rel=1e-14) and Ly == pytest.approx(Lx, rel=1e-14)
    n, sp = sc.spacing(cfg, w)
    assert n == (52, 52, 3)  # round(103.94/2), depth 6/2
    assert sp[2] == 2.0 and abs(sp[0] / 2.0 - 1.0) <= 0.5 / n[0]
    m = sc.build({**cfg, "developed": True})
    P = m.solver.P
    nl = P.n_local
    fluid = P.kind[:nl] == Kind.FLUID
    assert fluid.sum() == 52 * 52 * 3 and (~fluid).sum() == 52 * 52 * cfg["layers"]
    # masses: the cells' volume at the still-water (EOS column) density, row by row as the
    # 2D tank's at this vertical spacing: the same weight per square metre
    sc2 = get("stokes-73.5")
    P2 = sc2.build(sc2.resolve({"dx": 2.0, "L": 74.0})).solver.P  # L/dx whole in 2D
    f2 = P2.kind[:P2.n_local] == Kind.FLUID
    per_area_2d = P2.m[:P2.n_local][f2].sum() / 74.0
    assert P.m[:nl][fluid].sum() / (Lx * Ly) == pytest.approx(per_area_2d, rel=1e-12)
    assert per_area_2d == pytest.approx(1000.0 * 6.0, rel=0.03)  # 1.8 % compressed on average
    assert P.x0[:nl][~fluid, 2].max() < -6.0 < P.x0[:nl][fluid, 2].min()  # labels
    # the floor moves with the wave maker (full amplitude: the developed start): its rows are
    # where the maker puts their labels
    m.solver.step()
    walls = np.nonzero(P.kind[:nl] != Kind.FLUID)[0]
    X = np.empty((len(walls), 3))
    V = np.empty_like(X)
    m.maker.evaluate(m.solver.t, np.ascontiguousarray(P.x0[walls]), X, V)
    assert np.abs(P.x[walls] - X).max() < 1e-9
    assert np.abs(V).max() > 0.1 and np.abs(P.v[walls] - V).max() < 1e-9


def test_heading_along_an_axis_uses_the_width():
    sc = get("stokes-73.5-3d")
    cfg = sc.resolve({"dx": 2.0, "heading": 90.0, "width": 40.0})
    w = sc.wave(cfg)
    assert sc.lengths(cfg, w) == (40.0, pytest.approx(L, rel=1e-14))


@pytest.mark.parametrize("values, words", [
    ({"heading": 200.0}, "'heading'"),
    ({"dx": 2.0, "heading": 90.0, "width": 20.0}, "fewer than 16 cells along x"),
    ({"dx": 0.7}, "'dx'"),  # does not divide the depth
])
def test_bad_parameters_refused(values, words):
    with pytest.raises(ConfigError, match=words):
        get("stokes-73.5-3d").resolve(values)


def test_developed_wave_at_30_degrees_travels_along_its_heading(tmp_path):
    """H/dx = 2 (dx 2 m; 18,648 particles), developed start, one period at a heading of 30
    degrees (no mirror symmetry of the tank forces the heading, as it would at 45). Measured
    (this code): heading 0.0022 degrees off, wave length 1.2 % off, the gauge on the crest line
    L/3 across reads the same elevation to 1e-4 a; tracers' vertical velocity 6.2 % of a sigma
    from the Lagrangian and 6.9 % from the Eulerian theory. Bounds 2-5 times these."""
    sc = get("stokes-73.5-3d")
    cfg = {"dx": 2.0, "developed": True, "heading": 30.0, "output_dt": 0.0, "progress_s": 0.0}
    T = sc.wave(sc.resolve(cfg)).T
    s = run(sc, {**cfg, "t_end": 1.05 * T}, tmp_path, quiet=True)
    assert s["status"] == "completed" and s["particles"] == 18648
    m = s["metrics"]
    bounds = {"heading_error_deg": 0.01, "wavelength_error_rel": 0.03, "crest_line_rms_rel": 5e-4,
              "w_tracer_rms_rel": 0.15, "w_tracer_rms_euler_rel": 0.15}
    for name, bound in bounds.items():
        assert m[name] < bound, (name, m[name])
    cols = (tmp_path / "tracers.csv").read_text().splitlines()[0].split(",")
    assert cols[:7] == ["t", "tr0_x", "tr0_y", "tr0_z", "tr0_u", "tr0_v", "tr0_w"]


@pytest.mark.parametrize("heading, width, axis", [(90.0, 3.0, "x"), (0.0, 1e-6, "y"), (-180.0, 10.0, "y")])
def test_a_narrow_width_is_refused_by_its_own_name(heading, width, axis):
    """Along the crests of a heading parallel to an axis the periodic length is 'width': a width
    under 16 cells names it and the width allowed (it named 'dx' and offered dx <= width/16, for
    width 1e-6 'dx <= 6.25e-08', a spacing H/dx and the memory check then refuse)."""
    with pytest.raises(ConfigError) as exc:
        get("stokes-73.5-3d").resolve({"dx": 1.0, "heading": heading, "width": width})
    msg = str(exc.value)
    assert msg.startswith(f"parameter 'width': value {width!r}"), msg
    assert f"fewer than 16 cells along {axis}" in msg and "allowed: width >= 16 dx = 16 m" in msg, msg


@pytest.mark.parametrize("heading", [0.3, -0.5, 90.5, 179.6, -89.5])
def test_a_heading_near_an_axis_is_refused_with_the_headings_allowed(heading):
    """A heading whose periodic length along an axis exceeds 100 L is refused with the allowed
    headings in degrees (it said 'allowed: 0 or 90 ... or a heading whose L/|cos| and L/|sin|
    stay under 100 L': no angle, and -90 and 180, which run, left out); the bound itself:
    0.5730 degrees from an axis (|sin| = 1/100) runs, just inside it is refused."""
    sc = get("stokes-73.5-3d")
    with pytest.raises(ConfigError) as exc:
        sc.resolve({"dx": 2.0, "heading": heading})
    msg = str(exc.value)
    assert msg.startswith(f"parameter 'heading': value {heading!r} degrees"), msg
    assert "allowed: 0, +-90 or +-180" in msg and "at least 0.5730 degrees from each of them" in msg, msg
    gap = math.degrees(math.asin(0.01))
    for h in (-180.0, -90.0, 0.0, 90.0, 180.0, gap + 1e-9, 90.0 - gap - 1e-9, -180 + gap + 1e-9):
        sc.resolve({"dx": 2.0, "heading": h})
    with pytest.raises(ConfigError, match="'heading'"):
        sc.resolve({"dx": 2.0, "heading": gap - 1e-6})


@pytest.mark.parametrize("heading, axis", [(0.0, "y"), (90.0, "x"), (180.0, "y")])
def test_a_width_over_100_wave_lengths_is_refused_as_the_width(heading, axis):
    """Heading 0, width 8000 m (over 100 L) was refused as "parameter 'heading': value 0.0
    degrees makes the periodic length along y 8000 m ...; allowed: 0, ..." (the value it
    refused among those it allowed): it is the width's, and says so with the widths allowed."""
    sc = get("stokes-73.5-3d")
    with pytest.raises(ConfigError) as exc:
        sc.resolve({"dx": 2.0, "heading": heading, "width": 8000.0})
    msg = str(exc.value)
    assert msg.startswith("parameter 'width': value 8000.0 m is over 100 wave lengths"), msg
    assert f"along {axis}" in msg and "allowed: 16 dx = 32 m <= width <= 100 L = 7350 m" in msg, msg
    sc.resolve({"dx": 2.0, "heading": heading, "width": 7350.0})
