"""plate-hydrostatic: a water column on a clamped elastic plate (validation.md section 3).

Sketch (2D, y up):   |~~~~~~~~~~|  y = Hw = 2 m
                     |  water   |  side walls: boundary particles, or structure faces (walls = faces)
                     |          |
                     #==========#  y = 0: aluminium plate, span L = 1 m, h = 0.05 m, both ends
                     x = 0    x = L    clamped; its top face (normal up) is the contact surface
Reference (Fourey et al. 2017; Khayyer et al. 2018): static mid-span deflection of the
plane-strain strip w = q L^4 / (384 D), D = E h^3 / (12 (1 - nu^2)), q = rho g Hw + rho_s g h
-> -6.86e-5 m. The water starts hydrostatic, the plate undeflected: the plate (mass damping
``zeta`` of its dry first mode) and the water column settle on the static state.
Metrics: deflection_error_rel (mean mid-span deflection), load_error_rel (mean total contact
force, averaged over each sample interval, against rho g Hw L), both over the last half of the
run; the column's acoustic mode, undamped, swings the load by about +-8 % (the side load by
+-45 %) with a period near T_a = 4 Hw / c0 (0.27-0.33 s), so a run shorter than 2 T_a writes
them as NaN (a run to 0.02 s read 0.127 / 0.174; review helper); coupling_share, substeps.
``v_water`` > 0 starts the column moving down onto the plate (the steel-plate strike at the
real compressibility of water, tests/cases/test_coupled_scenes.py); energy.csv records the
mechanical energies of both sides (Coupled.energies) for the boundedness checks; gauges.csv
load_mean is the contact load averaged over each sample interval.

``walls = faces`` (the paper's way, section 2.2): the side walls are beams of the structure
(own nodes, not joined to the plate) whose faces join the wet face set, one-sided with their
normals into the water, and no wall particles are made. The left wall is fixed; the right one
moves toward the water at the prescribed speed ``wall_speed`` (0: fixed). Extra metric
side_load_error_rel: the mean horizontal contact load on the left wall over the last half of
the run against rho0 g H^2 / 2, H = Hw L / (distance between the walls) (the risen level when
the right wall moves). Measured (tests/cases/test_coupled_scenes.py): dx 0.1 / 0.05:
deflection_error_rel 0.030 / 0.0077 (wall particles: 0.0076 at 0.05), side_load_error_rel
0.045 / 0.0028; the wall at 0.05 m/s: 0.013, no particle passes it.
"""
from __future__ import annotations

import math

import numpy as np

from coupling.contact import ContactConfig
from coupling.coupled import Coupled
from coupling.transport import make_transport
from fluid.eos import EOS
from fluid.geometry import box_walls, lattice
from fluid.hydrostatic import initialise
from fluid.solver import FluidSolver
from structure import BeamSection, Material, Structure, StructureMesh

from ..fluid_model import check_sound_speed, fluid_config, fluid_params, new_particles
from ..scene import ConfigError, Param, Scene, check_whole_cells
from .floating_box import CoupledModel


def plate_deflection_ref(L, Hw, h, E, nu, rho_s, rho=1000.0, g=9.81):
    D = E * h ** 3 / (12.0 * (1.0 - nu ** 2))
    q = rho * g * Hw + rho_s * g * h
    return -q * L ** 4 / (384.0 * D)


def side_wall_faces(mesh: StructureMesh, L: float, height: float, ds: float) -> StructureMesh:
    """The plate's mesh plus two side walls of beams from its ends up to ``height`` (own nodes,
    not joined to the plate), whose faces join the face set 'wet' with normals into the water
    (x = 0: +x, x = L: -x); node sets 'left_wall', 'right_wall'."""
    nw = max(1, round(height / ds))
    y = np.linspace(0.0, height, nw + 1)
    n0 = mesh.n_nodes
    left = n0 + np.arange(nw + 1)
    right = n0 + nw + 1 + np.arange(nw + 1)
    pts = np.vstack([mesh.points, np.column_stack([np.zeros(nw + 1), y]), np.column_stack([np.full(nw + 1, L), y])])
    lw = np.column_stack([left[:-1], left[1:]])        # upward: right-hand normal +x
    rw = np.column_stack([right[1:], right[:-1]])      # downward: right-hand normal -x
    cells = {"line": np.vstack([mesh.cells["line"], lw, rw])}
    nodes = dict(mesh.node_sets, left_wall=left, right_wall=right)
    wet = np.vstack([mesh.face_sets["wet"], lw, rw])
    return StructureMesh(pts, cells, nodes, {"wet": wet})


class PlateHydrostatic(Scene):
    name = "plate-hydrostatic"
    summary = "water column on a clamped elastic plate: mid-span deflection vs -6.86e-5 m"
    params = (
        Param("L", 1.0, "plate span = water width [m]", lo=0.1, hi=1e3),
        Param("Hw", 2.0, "water height [m]", lo=0.1, hi=1e3),
        Param("h", 0.05, "plate thickness [m]", lo=1e-3, hi=100.0),
        Param("E", 67.5e9, "plate Young's modulus [Pa]", lo=1e3, hi=1e13),
        Param("nu", 0.34, "plate Poisson ratio [-]", lo=0.0, hi=0.49),
        Param("rho_s", 2700.0, "plate density [kg/m^3]", lo=1.0, hi=1e5),
        Param("n_elements", 10, "beam elements along the span", lo=2, hi=400),
        Param("rotary_scale", 16.0, "mass scaling of the beam's rotary inertia (the static answer does not "
              "depend on it; it raises the structure's stable dt)", lo=1.0, hi=1e4),
        Param("zeta", 0.5, "plate mass damping, fraction of critical of its dry first mode [-]", lo=0.0, hi=5.0),
        Param("contact_damping", 0.5, "contact damping zeta [-]", lo=0.0, hi=2.0),
        Param("subcycle", True, "sub-cycle the structure (else its stable dt limits the coupled dt)"),
        Param("dt_max", 0.0, "cap of the coupled time step [s]; 0: none", lo=0.0, hi=1e3),
        Param("walls", "particles", "side walls: 'particles' (boundary particles) or 'faces' (fixed structure "
              "faces, one-sided, the paper's way)", choices=("particles", "faces")),
        Param("wall_speed", 0.0, "walls = faces: the right wall moves toward the water at this prescribed "
              "speed [m/s] (0: fixed)", lo=0.0, hi=1e3),
        Param("v_water", 0.0, "initial downward speed of the whole water column [m/s] (0: at rest; > 0: the "
              "column strikes the plate at t = 0, water hammer p = rho0 c0 v_water)", lo=0.0, hi=1e3),
        Param("t_end", 0.6, "simulated end time [s]", lo=0.0),
        Param("output_dt", 0.05, "interval of ParaView frames [s]", lo=0.0),
        Param("sample_dt", 0.002, "interval of samples [s]", lo=0.0),
    ) + fluid_params(dx=0.05, c0=30.0, alpha=0.1, delta=0.1)
    report_values = (0.1, 0.05, 0.025)
    report_overrides = {"output_dt": 0.0}

    def check(self, cfg):
        check_whole_cells(cfg["dx"], {"L": cfg["L"], "Hw": cfg["Hw"]}, min_cells=4)
        if cfg["wall_speed"] > 0 and cfg["walls"] != "faces":
            raise ConfigError(f"parameter 'wall_speed': value {cfg['wall_speed']!r} moves a wall of structure "
                              f"faces, and walls = {cfg['walls']!r}; allowed: 0, or walls = 'faces'")
        if cfg["wall_speed"] * cfg["t_end"] > cfg["L"] / 2:
            raise ConfigError(f"parameter 'wall_speed': value {cfg['wall_speed']!r} m/s moves the wall "
                              f"{cfg['wall_speed'] * cfg['t_end']:.6g} m by t_end = {cfg['t_end']!r} s, more than "
                              f"half the span L = {cfg['L']!r} m; allowed: wall_speed <= L / (2 t_end) = "
                              f"{cfg['L'] / (2 * cfg['t_end']) if cfg['t_end'] > 0 else math.inf:.6g}")
        if cfg["n_elements"] % 2:
            raise ConfigError(f"parameter 'n_elements': value {cfg['n_elements']!r} puts no node at mid-span "
                              f"(the deflection metric is the mid-span one); allowed: an even number in [2, 400]")
        check_sound_speed(cfg["c0"], max(math.sqrt(9.81 * cfg["Hw"]), cfg["v_water"]),
                          "the column's speeds, max(sqrt(g Hw), v_water) =")

    def acoustic_period(self, cfg) -> float:
        """T_a = 4 Hw / c0: the column's quarter-wave mode (a closed floor, a free top)."""
        return 4.0 * cfg["Hw"] / cfg["c0"]

    def metrics_from(self, cfg):
        """The last half of the run holds one period T_a (the means of a shorter window are
        the swing's, not the static load's)."""
        return 2.0 * self.acoustic_period(cfg)

    def build(self, cfg):
        dx, L, Hw = cfg["dx"], cfg["L"], cfg["Hw"]
        fc = fluid_config(cfg, dim=2)
        water = lattice((0, 0), (L, Hw), dx, 2, fluid=fc)
        lay = cfg["layers"]
        faces = cfg["walls"] == "faces"
        walls = np.zeros((0, 3)) if faces else box_walls((0, -lay * dx), (L, 1.2 * Hw), dx, 2, lay,
                                                         sides=[(0, 0), (0, 1)])
        P = new_particles(water, walls)
        initialise(P, dx, fc.up, fc.g, EOS[fc.eos], fc.rho0, fc.c0, fc.gamma, 2)
        if cfg["v_water"] > 0:
            P.v[:P.n_local][P.kind[:P.n_local] == 0, 1] = -cfg["v_water"]
        pad = lay * dx   # the wall layers lie outside [0, L] x [0, ...]
        fc.domain = ((-0.5 * L - pad, -0.5 * Hw - pad, -1.0), (1.5 * L + pad, 2.0 * Hw, 1.0))
        solver = FluidSolver(fc, P)
        ne = cfg["n_elements"]
        base = StructureMesh.line(ne, L)
        conn = base.cells["line"]
        mesh = StructureMesh(base.points, {"line": conn}, dict(base.node_sets), {"wet": conn[:, ::-1].copy()})
        if faces:
            mesh = side_wall_faces(mesh, L, 1.2 * Hw, L / ne)
        s = Structure(mesh, name="plate")
        mat = Material(cfg["E"], cfg["nu"], cfg["rho_s"])
        sec = BeamSection.rectangle(mat, 1.0, cfg["h"], plane_strain=True, rotary_scale=cfg["rotary_scale"])
        s.add_beams(sec)
        s.fix("start")
        s.fix("end")
        if faces:
            s.fix("left_wall")
            s.fix("right_wall", "rotations")
            s.fix("right_wall", "uy")
            u = cfg["wall_speed"]
            s.prescribe("right_wall", "ux", lambda t: -u, kind="velocity")
        s.set_gravity([0.0, -fc.g])
        if cfg["zeta"] > 0:
            # dry clamped-clamped first mode: (4.73004 / L)^2 sqrt(E' I / (rho A))
            w1 = (4.73004 / L) ** 2 * math.sqrt(sec.E_eff * sec.I / (cfg["rho_s"] * sec.A))
            s.add_damping("mass", 2.0 * cfg["zeta"] * w1)
        s.finalize()
        dt_max = cfg["dt_max"] if cfg["dt_max"] > 0 else math.inf
        coupled = Coupled(solver, s, "wet", transport=make_transport(),
                          contact=ContactConfig(damping=cfg["contact_damping"], speed=cfg["v_water"]),
                          subcycle=cfg["subcycle"], dt_max=dt_max)
        mid = ne // 2   # the mid-span node (check: ne is even)
        k_mid = int(np.searchsorted(coupled.nodes, mid))
        plate_k = np.searchsorted(coupled.nodes, np.arange(ne + 1))
        sides = {w: np.searchsorted(coupled.nodes, mesh.node_sets[f"{w}_wall"]) for w in ("left", "right")} \
            if faces else {}

        def sampler(model):
            c = model.c
            g = {"w_mid": float(c.interface_positions()[k_mid, 1]),
                 "load": float(-c.F.f_nodes[plate_k, 1].sum()),
                 "load_mean": float(-model.mean_force()[plate_k, 1].sum()),
                 "substeps": float(model.structure_values["substeps"])}   # from the structure's rank
            if sides:
                f = model.mean_force()
                g["load_left"] = float(-f[sides["left"], 0].sum())    # pushes the wall outward: -x
                g["load_right"] = float(f[sides["right"], 0].sum())
                g["x_right"] = float(c.interface_positions()[sides["right"][0], 0])
            return {"gauges.csv": g, "energy.csv": model.energies()}   # both sides, also under mpiexec
        return CoupledModel(coupled, sampler, n_elements=ne)

    def metrics(self, model, series, cfg):
        if "gauges.csv" not in series:
            return {}
        g = series["gauges.csv"]
        t = np.asarray(g["t"])
        # the last half; a run shorter than metrics_from (the half holds less than one swing
        # of the acoustic mode) writes NaN
        late = t >= 0.5 * t[-1] if self.ran_long_enough(model, cfg) else np.zeros(t.size, dtype=bool)
        w_ref = plate_deflection_ref(cfg["L"], cfg["Hw"], cfg["h"], cfg["E"], cfg["nu"], cfg["rho_s"])

        def mean(col):
            # trapezoidal time mean over the window (the samples need not be evenly spaced)
            tl, y = t[late], np.asarray(g[col])[late]
            return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(tl)) / (tl[-1] - tl[0])) if tl.size > 1 else math.nan
        w = mean("w_mid")
        load_ref = 1000.0 * 9.81 * cfg["Hw"] * cfg["L"]
        load = mean("load_mean")  # the impulse over each sample interval: no contact chatter
        out = {}
        if "load_left" in g:
            # hydrostatic side load rho g H^2 / 2 on the fixed left wall (at x = 0; H from the area)
            H = cfg["Hw"] * cfg["L"] / np.asarray(g["x_right"])[late]
            side_ref = float(np.mean(0.5 * 1000.0 * 9.81 * H ** 2)) if late.any() else math.nan
            out["side_load_error_rel"] = abs(mean("load_left") / side_ref - 1.0)
        return {"deflection": w, "deflection_ref": w_ref, "deflection_error_rel": abs(w / w_ref - 1.0),
                "load_error_rel": abs(load / load_ref - 1.0), **out,
                "substeps": float(np.max(g["substeps"])),
                "coupling_share": float(series["coupling.csv"]["coupling_share"][-1]),
                "crossings": float(series["coupling.csv"]["crossings"][-1])}


SCENES = [PlateHydrostatic()]
