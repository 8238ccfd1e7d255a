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
    sc.resolve({"Hb": 0.18, "rho_b": 900.0})          # deepest draft 0.243 m of H = 0.3 m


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
