"""dam-break-gate: a 2D dam break through an elastic rubber gate (Antoci, Gallati & Sibilla 2007).

Sketch (2D, y up):
        |            |#|  rigid wall (boundary particles) from y = 0.079 m up
  0.14 -|~~~~~~~~~~~~|#|
        |   water    |I|  rubber gate: 0.005 m thick, clamped at y = 0.079 m to the wall
        |  0.1 wide  |I|  above, free end 'clearance' above the floor; water escapes
        |            |I|  under it into the dry tank                           |
        |____________|I|_______________________________________________________|
        x = 0      x = 0.1 (upstream face of the gate)               x = 0.105 + 0.5
Water 0.100 m wide x 0.140 m high, hydrostatic at t = 0; gate rho = 1100 kg/m^3, E = 12 MPa,
nu = 0.4 (plane-strain Euler-Bernoulli beams on its mid-line x = 0.1025 m: a plate wide across
the tank bends cylindrically, D = E t^3 / (12 (1 - nu^2)); ``plane_strain=false`` for E t^3 / 12).
Contact: two-sided faces on the gate mid-line, thickness dx / 2 + 0.0025 m (the fluid sees the
gate's faces); its free end is cut square at the tip node (ContactConfig.end_thickness = dx / 2,
coupling/contact.py): a round vertex region of radius dx / 2 + 0.0025 m made the gate 2.5 mm
longer than it is and closed its 1 mm clearance until the tip had risen by that much. c0 = 25 m/s (chosen: 15 x the
escape speed sqrt(2 g 0.14) = 1.66 m/s), alpha = 0.02, delta-SPH 0.1.
Output: gate_tip.csv (t, dx, dy): displacement of the free end (dx positive downstream).
Reference (for comparison only; no number is asserted): Antoci et al. 2007 (Comput. Struct.
85) measured a horizontal tip displacement peaking near 0.04-0.045 m around t = 0.2 s.
Metrics: tip_dx_max, t_tip_dx_max, tip_dy_max (the tip rises as the gate bends: 0.014 m at
0.116 s at dx = 5 mm), t_tip_dy_max, tip_dy_min (its first sag), each NaN for a run that ends
before 0.25 s (the experiment's peak near 0.2 s); crossings, coupling_share, substeps.
Coupling (2026-12-25): sub-cycled, the linearised contact force of coupling/coupled.py had
its springs' far ends held where the particles were at the window's start, and the gate, which
moves with its water, received too little impulse: at dx = 5 mm the tip's largest dx was
0.0347 m at t = 0.35 s. With the far ends moving with the particles it is 0.0411 m at t =
0.114 s (2,606 steps, 2.9 s wall), coupled at every step (``--set subcycle=false``, the
impulses exchanged exactly) 0.0407 m at t = 0.114 s (34,938 steps, 10 s wall); at dx = 2.5 mm
sub-cycled 0.0388 m at t = 0.102 s (4,903 steps, 18 s wall), coupled at every step 0.0384 m
at t = 0.105 s (131,154 steps, 112 s wall on a shared core).
The experiment: 0.04-0.045 m near t = 0.2 s (the peak comes earlier here: open). The
paragraphs below were measured with the old linearisation.
Stability: the gate's nodes (0.014 kg at dx = 2.5 mm) are lighter than two particles and the
gate sub-cycles ~30 steps per fluid step; with the contact force held over the fluid step
(impulse sub-cycling) the gate flapped (tip dx jumping +-2 mm between 2 ms samples) and a
particle in the outflow under it got a non-finite density (t = 0.21 s at dx = 2.5 mm). The
linearised contact force within the sub-cycles (coupling/coupled.py) removes it: the run
reaches t = 0.4 s. Measured (benchmarks/coupled/README.md): tip dx max 0.0289 m at t = 0.27 s
(dx = 2.5 mm, 3896 particles, 59 s wall; round end: 0.0305 m), 0.0347 m at 0.35 s (dx = 5 mm;
round end 0.0356 m, plane stress 0.0361 m): below the experiment's 0.04-0.045 m, and falling
with refinement (open: see the README).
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
from ..scene import ConfigError, Param, Scene
from .floating_box import CoupledModel


class DamBreakGate(Scene):
    name = "dam-break-gate"
    summary = "2D dam break through an elastic rubber gate (Antoci et al. 2007): gate tip displacement"
    params = (
        Param("A", 0.1, "water column width [m]", lo=0.01, hi=100.0),
        Param("Hw", 0.14, "water column height [m]", lo=0.01, hi=100.0),
        Param("L_gate", 0.079, "height of the clamped end of the gate above the floor [m]", lo=0.005, hi=100.0),
        Param("t_gate", 0.005, "gate thickness [m]", lo=1e-4, hi=1.0),
        Param("clearance", 0.001, "gap between the gate's free end and the floor [m]", lo=0.0, hi=100.0),
        Param("tank", 0.5, "length of the dry tank downstream of the gate [m]", lo=0.05, hi=1e4),
        Param("E", 12e6, "gate Young's modulus [Pa]", lo=1.0, hi=1e13),
        Param("nu", 0.4, "gate Poisson ratio [-]", lo=0.0, hi=0.49),
        Param("rho_s", 1100.0, "gate density [kg/m^3]", lo=1.0, hi=1e5),
        Param("plane_strain", True, "plane-strain bending stiffness E t^3 / (12 (1 - nu^2)) of a wide plate; "
              "false: plane stress E t^3 / 12 (19 % softer at nu = 0.4)"),
        Param("flat_end", True, "the gate's free end is cut square at its end node (contact thickness "
              "dx / 2 along the gate beyond it); false: a round end of radius dx / 2 + t / 2"),
        Param("subcycle", True, "sub-cycle the gate within each fluid step with the linearised contact force "
              "(coupling/coupled.py); false: every gate step is a coupled step (the impulses exchanged "
              "exactly, about 13 x the steps: tip dx max 0.0407 against 0.0411 m at dx = 5 mm)"),
        Param("t_end", 0.4, "simulated end time [s]", lo=0.0),
        Param("output_dt", 0.02, "interval of ParaView frames [s]", lo=0.0),
        Param("sample_dt", 0.002, "interval of samples [s]", lo=0.0),
    ) + fluid_params(dx=0.0025, c0=25.0, alpha=0.02, delta=0.1)
    report_values = (0.005, 0.0025, 0.00125)
    report_overrides = {"output_dt": 0.0}

    def check(self, cfg):
        for name in ("A", "Hw"):  # the build rounds the column to whole cells, at least 4 of them
            if round(cfg[name] / cfg["dx"]) < 4:
                raise ConfigError(f"parameter 'dx': value {cfg['dx']!r} leaves {round(cfg[name] / cfg['dx'])} "
                                  f"cell(s) across {name} = {cfg[name]!r} m; allowed: dx <= {name}/4 = "
                                  f"{cfg[name] / 4!r}")
        if cfg["L_gate"] - cfg["clearance"] < 4 * cfg["dx"]:
            lim = (cfg["L_gate"] - cfg["clearance"]) / 4
            raise ConfigError(f"parameter 'dx': value {cfg['dx']!r} leaves the gate (L_gate - clearance = "
                              f"{cfg['L_gate'] - cfg['clearance']:.6g} m) fewer than 4 elements; allowed: "
                              f"dx <= {lim:.6g}" if lim > 0 else
                              f"parameter 'clearance': value {cfg['clearance']!r} m leaves no gate below "
                              f"L_gate = {cfg['L_gate']!r} m; allowed: clearance < L_gate - 4 dx = "
                              f"{cfg['L_gate'] - 4 * cfg['dx']:.6g}")
        if cfg["t_gate"] > 0.5 * (cfg["L_gate"] - cfg["clearance"]):
            raise ConfigError(f"parameter 't_gate': value {cfg['t_gate']!r} m is not a slender gate of "
                              f"length {cfg['L_gate'] - cfg['clearance']:.6g} m (beams); allowed: t_gate <= "
                              f"(L_gate - clearance) / 2 = {0.5 * (cfg['L_gate'] - cfg['clearance']):.6g}")
        Hw = round(cfg["Hw"] / cfg["dx"]) * cfg["dx"]  # the column the build makes
        if cfg["L_gate"] >= Hw:
            raise ConfigError(f"parameter 'L_gate': value {cfg['L_gate']!r} m is not below the water column's "
                              f"height {Hw:.6g} m (Hw = {cfg['Hw']!r} rounded to whole spacings); allowed: "
                              f"L_gate < {Hw:.6g}")
        check_sound_speed(cfg["c0"], math.sqrt(2 * 9.81 * cfg["Hw"]), "the escape speed sqrt(2 g Hw) =")

    #: the experiment's peak (Antoci et al. 2007: about 0.2 s) and a margin past it
    t_peak = 0.25

    def metrics_from(self, cfg):
        """The tip's peak: the experiment has it near 0.2 s (a run to 0.05 s read its largest
        dx at t_end as the peak)."""
        return self.t_peak

    def build(self, cfg):
        dx, A, Hw, tg = cfg["dx"], cfg["A"], cfg["Hw"], cfg["t_gate"]
        fc = fluid_config(cfg, dim=2)
        A = round(A / dx) * dx
        Hw = round(Hw / dx) * dx
        xg = A + 0.5 * tg                     # gate mid-line
        x_end = A + tg + cfg["tank"]
        top = 2.0 * Hw
        water = lattice((0, 0), (A, Hw), dx, 2, fluid=fc)
        walls = box_walls((0, 0), (x_end, top), dx, 2, cfg["layers"])
        # rigid wall above the gate: boundary particles over [A, A + layers dx] x [L_gate, top]
        nwx = max(cfg["layers"], int(round(tg / dx)))
        wall_hi = lattice((A, 0.0), (A + nwx * dx, top), dx, 2)
        wall_hi = wall_hi[wall_hi[:, 1] > cfg["L_gate"] + 0.5 * dx]
        P = new_particles(water, np.vstack([walls, wall_hi]))
        initialise(P, dx, fc.up, fc.g, EOS[fc.eos], fc.rho0, fc.c0, fc.gamma, 2)
        pad = cfg["layers"] * dx   # the wall layers lie outside [0, x_end] x [0, top]
        fc.domain = ((-0.2 - pad, -0.1 - pad, -1.0), (x_end + 0.2 + pad, 2.0 * top, 1.0))
        solver = FluidSolver(fc, P)
        Lb = cfg["L_gate"] - cfg["clearance"]
        ne = max(4, int(round(Lb / dx)))
        y = cfg["L_gate"] - Lb * np.arange(ne + 1) / ne          # node 0: clamped top; node ne: tip
        pts = np.column_stack([np.full(ne + 1, xg), y])
        conn = np.column_stack([np.arange(ne), np.arange(1, ne + 1)])
        mesh = StructureMesh(pts, {"line": conn}, {"clamp": [0], "tip": [ne], "all": np.arange(ne + 1)},
                             {"gate": conn.copy()})
        s = Structure(mesh, name="gate")
        sec = BeamSection.rectangle(Material(cfg["E"], cfg["nu"], cfg["rho_s"]), 1.0, tg,
                                    plane_strain=bool(cfg["plane_strain"]))
        s.add_beams(sec)
        s.fix("clamp")
        s.set_gravity([0.0, -fc.g])
        s.finalize()
        coupled = Coupled(solver, s, "gate", transport=make_transport(), two_sided=True,
                          subcycle=bool(cfg["subcycle"]),
                          contact=ContactConfig(thickness=0.5 * dx + 0.5 * tg, speed=2.0,
                                                end_thickness=0.5 * dx if cfg["flat_end"] else None))
        k_tip = int(np.searchsorted(coupled.nodes, ne))
        x0 = coupled.interface_positions()[k_tip].copy()

        def sampler(model):
            c = model.c
            xt = c.interface_positions()[k_tip]
            return {"gate_tip.csv": {"dx": float(xt[0] - x0[0]), "dy": float(xt[1] - x0[1])},
                    "gauges.csv": {"substeps": float(model.structure_values["substeps"]),
                                   "Fx_gate": float(c.F.f_nodes[:, 0].sum())}}
        return CoupledModel(coupled, sampler, n_elements=ne)

    def metrics(self, model, series, cfg):
        if "gate_tip.csv" not in series:
            return {}
        g = series["gate_tip.csv"]
        t, dxs, dys = (np.asarray(g[k]) for k in ("t", "dx", "dy"))
        k, j = int(np.argmax(dxs)), int(np.argmax(dys))
        tip = {"tip_dx_max": float(dxs[k]), "t_tip_dx_max": float(t[k]), "tip_dy_min": float(np.min(dys)),
               "tip_dy_max": float(dys[j]), "t_tip_dy_max": float(t[j])}
        if not self.ran_long_enough(model, cfg):
            tip = dict.fromkeys(tip, math.nan)
        return {**tip, "substeps": float(np.max(series["gauges.csv"]["substeps"])),
                "crossings": float(series["coupling.csv"]["crossings"][-1]),
                "coupling_share": float(series["coupling.csv"]["coupling_share"][-1])}


SCENES = [DamBreakGate()]
