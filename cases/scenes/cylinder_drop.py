"""cylinder-drop: 2D water entry of the aluminium ring (paper section 4), and its rigid variant.

Sketch (2D, y up):            .-""-.        ring: outer diameter D = 306 mm, wall 3 mm,
                             /      \\       E = 75 GPa, nu = 0.34 (paper), rho = 2700 (chosen);
                             \\      /       beams on the mean radius R = (D - wall) / 2
                      |~~~~~~~'-..-'~~~~~~~|  y = H: calm water; the bottom of the ring
                      |       water        |  touches it at t = 0 moving down at
                      |____________________|  V = sqrt(2 g h_drop) (h_drop = 1 m: 4.43 m/s)
                      x = 0               x = W
Water (paper): linear EOS p = c0^2 (rho - rho0) with the real speed of sound c0 = 1480 m/s,
alpha = 0.005, beta = 0, no air; spacing 4.1 mm (the paper's size near the impact; uniform
here), hydrostatic start. W and H are rounded to whole spacings (the lattice fills exactly
[0, W] x [0, H], so its top particles lie dx / 2 below the surface y = H). delta-SPH 0.1 (chosen: the acoustic noise of c0 = 1480 with
alpha = 0.005 is otherwise large). Tank W x H = 0.75 x 0.4 m (chosen: 2.5 D wide, 1.3 D deep).
Contact (coupling/contact.py): the faces are the beam mid-line, so the contact thickness is
dx / 2 + wall / 2 (the fluid sees the outer surface of the wall); contact 'speed' = V.

Variants:
- ``cylinder-drop``: the elastic ring (plane-strain beams, rotary inertia scaled by 16,
  structure/__init__.py) falling freely under gravity from V, sub-cycled (``subcycle``; the
  linearised contact force of coupling/coupled.py, whose springs' far ends were held where the
  particles were at the window's start until 2026-12-25, gave the ring 37.8 N s/m in the first
  10 ms at dx = 16.4 mm while the fluid gave 20.7, and the ring moved up at 0.38 m/s; with the
  far ends moving with the particles 32.1 against 30.9, the ring moving down at 0.36 m/s;
  coupled at every step 31.7 against 31.7, down at 0.42 m/s, 3,797 steps instead of 1,208).
  Outputs (paper):
  the change of the vertical diameter d_vertical(t) (top node minus bottom node) and the
  outer-fibre stress of the bottom element stress_bottom(t). No reference number is
  available for them (the paper gives figures only); metrics report their extremes.
- ``cylinder-drop-rigid``: the same cylinder, rigid, at the constant speed V (every node's
  velocity prescribed). Slamming coefficient Cs = F_y / (rho0 V^2 D / 2) against the
  penetration s = V t (validation.md section 5): von Karman Cs = pi, Wagner Cs = 2 pi at
  first contact, and the Campbell & Weynberg fit (DNV-RP-C205)
  Cs_CW(s) = 5.15 / (1 + 19 s / D) + 0.55 s / D.
  Metric slamming_cw_error_rel = |<Cs> / <Cs_CW> - 1|, means over 0 < s <= 0.1 D
  (<Cs_CW> = (5.15 / 1.9) ln 2.9 + 0.0275 = 2.913 for the full window); NaN (with every Cs
  window mean) for a run that ends before s = 0.1 D. The elastic ring reports the same Cs
  means (on its initial V, over the depth it reaches, up to 0.1 D) for comparison, and its
  slamming_cw_error_rel is NaN: it slows down, and the fit is for a constant speed.

First contact is the geometric touch: the top particles lie dx / 2 below y = H and the contact
thickness dx / 2 + wall / 2 is measured from the mid-line, so the first force comes in the
first step (t = 2e-5 s, s = 9e-5 m at dx = 8.2 mm) and s = V t counts from t = 0. Measured
(benchmarks/coupled/README.md): slamming_cw_error_rel 0.535 / 0.332 / 0.140 at dx = 16.4 / 8.2 /
4.1 mm, Cs above the fit in every window and falling with dx in every window; at 4.1 mm the
mean over 0.05 < s/D <= 0.1 is within 5.4 % of the fit, the first 0.02 D still 23 % above it
(5.38 against 4.37; Wagner's 2D value at first contact is 2 pi = 6.28).

The force is the sum of the nodal contact reactions (the exact reaction of the particle
forces, coupling/contact.py), averaged over each sample interval (the penalty force of single
particles chatters from step to step; the impulse over the interval does not).

Zero-force samples (a review helper's measurement, no code defect): the elastic ring's Fy is 0
in 86 / 79 / 36 % of the samples at dx 16.4 / 8.2 / 4.1 mm (first 8 ms: 66 / 50 / 10 %). In
those intervals no particle is within the contact layer (checked against an independent
projection; the sampled impulse equals the steps' sum): the first row of water bounces off the
layer's edge in episodes of about half the contact spring's period, shorter than a sample at
coarse spacings (sample_dt >= 1e-4 s at 16.4 mm: 34 %); and from about 8 ms the ring, slowed
from 1.3-1.5 to 0.4-0.7 m/s between 6 and 8 ms (2.5-5 x Wagner's momentum estimate; cause
not pinned down), falls slower than the water it pushed (-0.36 against -1.75 m/s at 16.4 mm),
which separates: the contact only pushes, p0 = 0 and there is no air, so nothing holds the
water to the ring, and the ring falls freely. The impulse the ring takes is that of the water
to 4-6 % with sub-cycling (0.05 % without: coupling/coupled.py's open item).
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


def cs_campbell_weynberg(s_over_D):
    """Campbell & Weynberg slamming coefficient (DNV-RP-C205): 5.15 / (1 + 19 s/D) + 0.55 s/D."""
    x = np.asarray(s_over_D, dtype=float)
    return 5.15 / (1.0 + 19.0 * x) + 0.55 * x


def cs_campbell_weynberg_mean(x1: float) -> float:
    """Mean of Cs_CW over 0 <= s/D <= x1: (5.15 / 19) ln(1 + 19 x1) / x1 + 0.275 x1."""
    return 5.15 / 19.0 * math.log1p(19.0 * x1) / x1 + 0.275 * x1


class CylinderDrop(Scene):
    name = "cylinder-drop"
    summary = "2D water entry of the elastic aluminium ring (paper section 4): bottom deformation and stress"
    rigid = False
    nan_by_design = {"slamming_cw_error_rel": "the ring slows down and the Campbell-Weynberg fit is for a constant "
                                              "entry speed (cylinder-drop-rigid measures it)"}
    params = (
        Param("D", 0.306, "outer diameter [m]", lo=0.01, hi=100.0),
        Param("wall", 0.003, "wall thickness [m]", lo=1e-5, hi=1.0),
        Param("E", 75e9, "Young's modulus of the ring [Pa]", lo=1.0, hi=1e13),
        Param("nu", 0.34, "Poisson ratio of the ring [-]", lo=0.0, hi=0.49),
        Param("rho_s", 2700.0, "density of the ring [kg/m^3]", lo=1.0, hi=1e5),
        Param("rotary_scale", 16.0, "scale of the beams' lumped rotary inertia (structure/__init__.py)", lo=1.0,
              hi=1e6),
        Param("drop_height", 1.0, "drop height [m]: V = sqrt(2 g h) at the surface", lo=1e-4, hi=1e4),
        Param("V", 0.0, "entry speed [m/s]; 0: sqrt(2 g drop_height)", lo=0.0, hi=1e3),
        Param("W", 0.75, "tank width [m]", lo=0.05, hi=1e4),
        Param("H", 0.4, "water depth [m]", lo=0.02, hi=1e4),
        Param("subcycle", True, "sub-cycle the ring within each fluid step with the linearised contact force "
              "(coupling/coupled.py: 32.1 N s/m received against 30.9 given in the first 10 ms at dx = "
              "16.4 mm); false: every ring step is a coupled step (the same impulses; about 3 x the steps)"),
        Param("t_end", 0.02, "simulated end time [s]", lo=0.0),
        Param("output_dt", 0.002, "interval of ParaView frames [s]", lo=0.0),
        Param("sample_dt", 2e-5, "interval of samples [s]", lo=0.0),
    ) + fluid_params(dx=0.0041, c0=1480.0, alpha=0.005, beta=0.0, delta=0.1, eos="linear")
    report_values = (0.0164, 0.0082, 0.0041)
    report_overrides = {"output_dt": 0.0}

    def check(self, cfg):
        if cfg["wall"] >= 0.25 * cfg["D"]:
            raise ConfigError(f"parameter 'wall': value {cfg['wall']!r} is not thin; allowed: < D / 4")
        if cfg["D"] > 0.9 * cfg["W"]:
            raise ConfigError(f"parameter 'W': value {cfg['W']!r} must exceed D / 0.9 = {cfg['D'] / 0.9!r}")
        lim = min(cfg["D"], cfg["H"]) / 8
        if cfg["dx"] > lim:
            raise ConfigError(f"parameter 'dx': value {cfg['dx']!r} is too coarse for the cylinder and the "
                              f"water; allowed: dx <= min(D, H)/8 = {lim!r}")
        if cfg["V"] > 0 and cfg["drop_height"] != self.all_params()["drop_height"].default:
            raise ConfigError(f"parameter 'drop_height': value {cfg['drop_height']!r} is not used when the entry "
                              f"speed V = {cfg['V']!r} m/s is given; allowed: one of V > 0 or drop_height")
        check_sound_speed(cfg["c0"], self.speed(cfg), "the entry speed")

    def speed(self, cfg):
        return cfg["V"] if cfg["V"] > 0 else math.sqrt(2.0 * 9.81 * cfg["drop_height"])

    #: the windows of s/D the mean slamming coefficient is also given over
    windows = ((0.0, 0.02), (0.02, 0.05), (0.05, 0.1))

    def metrics_from(self, cfg):
        """The rigid hull: s = V t reaches the window's 0.1 D. The elastic ring's extremes have
        no window (it slows down, and no reference says when they come)."""
        return 0.1 * cfg["D"] / self.speed(cfg) if self.rigid else 0.0

    def build(self, cfg):
        dx, D = cfg["dx"], cfg["D"]
        W, H = round(cfg["W"] / dx) * dx, round(cfg["H"] / dx) * dx  # the lattice's own extent
        V = self.speed(cfg)
        fc = fluid_config(cfg, dim=2)
        water = lattice((0, 0), (W, H), dx, 2, fluid=fc)
        walls = box_walls((0, 0), (W, H + 1.2 * D), dx, 2, cfg["layers"])
        P = new_particles(water, walls)
        initialise(P, dx, fc.up, fc.g, EOS[fc.eos], fc.rho0, fc.c0, fc.gamma, 2)
        pad = cfg["layers"] * dx   # the wall layers lie outside [0, W] x [0, ...]
        fc.domain = ((-0.5 * W - pad, -0.5 * H - pad, -1.0), (1.5 * W + pad, 2.0 * H + 3.0 * D, 1.0))
        solver = FluidSolver(fc, P)
        R = 0.5 * (D - cfg["wall"])
        n_el = max(12, int(round(2 * math.pi * R / dx)))
        yc = H + 0.5 * D  # outer surface touches the calm surface at t = 0
        mesh = StructureMesh.ring(n_el, R, center=(0.5 * W, yc))
        s = Structure(mesh, name="ring")
        mass = cfg["rho_s"] * math.pi * (0.25 * D ** 2 - (0.5 * D - cfg["wall"]) ** 2)
        if self.rigid:
            s.add_point_mass("all", mass / n_el)
            s.fix("all", "rz")
            s.prescribe("all", "ux", lambda t: 0.0, kind="velocity")
            s.prescribe("all", "uy", lambda t: -V, kind="velocity")
        else:
            sec = BeamSection.rectangle(Material(cfg["E"], cfg["nu"], cfg["rho_s"]), 1.0, cfg["wall"],
                                        plane_strain=True, rotary_scale=cfg["rotary_scale"])
            beams = s.add_beams(sec)
            s.set_gravity([0.0, -fc.g])
        s.finalize()
        if not self.rigid:
            vv = s.v.reshape(-1, s.ndn)
            vv[:, 1] = -V
        hc = 0.5 * dx + 0.5 * cfg["wall"]
        coupled = Coupled(solver, s, "outer", transport=make_transport(),
                          subcycle=bool(cfg.get("subcycle", True)),  # the rigid variant: no param
                          contact=ContactConfig(thickness=hc, speed=V))
        bottom = int(np.searchsorted(coupled.nodes, 0))
        top = int(np.searchsorted(coupled.nodes, int(mesh.node_sets["top"][0])))
        x0 = coupled.interface_positions().copy()
        diam0 = x0[top, 1] - x0[bottom, 1]
        yc0 = float(x0[:, 1].mean())
        q = 0.5 * fc.rho0 * V ** 2 * D

        def sampler(model):
            c = model.c
            xn = c.interface_positions()
            Fy = float(model.mean_force()[:, 1].sum())  # averaged over the sample interval
            pen = yc0 - float(xn[:, 1].mean())
            row = {"s": pen, "s_D": pen / D, "Fy": Fy, "Cs": Fy / q,
                   "Cs_CW": float(cs_campbell_weynberg(max(pen, 0.0) / D))}
            if not self.rigid:
                row["d_vertical"] = float(xn[top, 1] - xn[bottom, 1] - diam0)
                sv = model.structure_values   # from the structure's rank (it moves there only)
                row["stress_bottom"] = sv["stress_bottom"]
                row["v_ring"] = sv["v_ring"]
            return {"gauges.csv": row}

        def structure_sampler(c):   # runs where the structure moves
            return {"stress_bottom": float(beams.stress()[0]),
                    "v_ring": float(c.structure.velocities()[:, 1].mean())}
        return CoupledModel(coupled, sampler, n_elements=n_el,
                            structure_sampler=None if self.rigid else structure_sampler)

    def metrics(self, model, series, cfg):
        if "gauges.csv" not in series:
            return {}
        g = series["gauges.csv"]
        sD = np.asarray(g["s_D"])
        Cs = np.asarray(g["Cs"])
        out = {"V": self.speed(cfg), "s_D_end": float(sD[-1]),
               "crossings": float(series["coupling.csv"]["crossings"][-1]),
               "coupling_share": float(series["coupling.csv"]["coupling_share"][-1]),
               "max_penetration_hc": float(np.max(series["coupling.csv"]["max_penetration_hc"]))}
        # the rigid hull's window is 0 < s <= 0.1 D; a shorter run's metrics are NaN (its
        # window had shrunk to the run without a word: 0.283 over s/D <= 0.0145)
        nan = math.nan
        out.update(Cs_mean=nan, Cs_CW_mean=nan, slamming_cw_error_rel=nan, slamming_window_s_D=nan,
                   Cs_max=nan, **{f"Cs_mean_{a:g}_{b:g}": nan for a, b in self.windows})
        x1 = 0.1 if self.rigid else min(0.1, float(sD[-1]))
        win = (sD > 0) & (sD <= x1)
        if win.sum() >= 5 and x1 > 0 and self.ran_long_enough(model, cfg):
            out["Cs_mean"] = float(np.mean(Cs[win]))
            out["Cs_CW_mean"] = cs_campbell_weynberg_mean(x1)
            # the fit is for a constant entry speed: the elastic ring slows down (4.43 -> 0.4-0.8
            # m/s by 0.02 s), so its Cs (on the initial V) has no reference to be an error against
            if self.rigid:
                out["slamming_cw_error_rel"] = abs(out["Cs_mean"] / out["Cs_CW_mean"] - 1.0)
            out["slamming_window_s_D"] = x1
            for a, b in self.windows:
                sel = (sD > a) & (sD <= b)
                if sel.sum() >= 3:
                    out[f"Cs_mean_{a:g}_{b:g}"] = float(np.mean(Cs[sel]))
            out["Cs_max"] = float(np.max(Cs[win]))
        if not self.rigid:
            dv = np.asarray(g["d_vertical"])
            out["d_vertical_min"] = float(np.min(dv))
            out["d_vertical_max"] = float(np.max(dv))
            out["stress_bottom_max"] = float(np.max(g["stress_bottom"]))
        return out


class CylinderDropRigid(CylinderDrop):
    name = "cylinder-drop-rigid"
    summary = "rigid cylinder at constant speed into water: slamming coefficient vs von Karman, Wagner, Campbell-Weynberg"
    rigid = True
    nan_by_design = {}
    retired_params = ("E", "nu", "rotary_scale")  # the elastic ring's, ignored here until 2026-12-22
    #: the elastic ring's parameters are not this scene's (a rigid hull at a prescribed speed):
    #: a --set of one is refused by name instead of being recorded and ignored
    params = tuple(p for p in CylinderDrop.params
                   if p.name not in ("t_end", "output_dt", "E", "nu", "rotary_scale", "subcycle")) + (
        Param("t_end", 0.0075, "simulated end time [s] (V t_end = 0.108 D at 4.43 m/s: covers s <= 0.1 D)", lo=0.0),
        Param("output_dt", 0.001, "interval of ParaView frames [s]", lo=0.0),
    )


SCENES = [CylinderDrop(), CylinderDropRigid()]
