"""hydrostatic: a 2D tank of water at rest, started hydrostatically (paper section 2.3).

Sketch (2D, y up):            |~~~~~~~~~~~~~~~~~~|  y = H (free surface)
                              |      water       |
                              |   o gauge (x=W/2, y=0: the floor) 
                              |__________________|  y = 0, wall particles below and beside
                              x = 0            x = W
Reference: p = rho0 g H at the floor, v = 0 everywhere, surface at y = H (validation.md 2).

Kernel: Wendland C2 with h = 2 dx by default. With the cubic spline at h = 1.3 dx the square
start lattice, compressed by the hydrostatic pressure, is unstable to a shear of the lattice
in the bulk (fastest where the pressure is highest): at dx = 0.01 m the kinetic energy grows
a thousandfold between t = 0.4 and 1.3 s and the spurious speed reaches 2 % of sqrt(g H)
(at dx = 0.02 m the same growth comes later, 1.1 % at t = 2.6 s). The Wendland kernel with
enough neighbours has no such instability (Dehnen & Aly 2012, MNRAS 425): 0.07 % at
dx = 0.01 m, and it stays at rest over 6 s. ``--set kernel=cubic --set h_factor=1.3`` shows
the cubic spline's behaviour.
"""
from __future__ import annotations

import math

import numpy as np

from fluid.eos import EOS
from fluid.gauges import Gauges, LevelGauge, PressureGauge
from fluid.geometry import box_walls, lattice
from fluid.hydrostatic import initialise
from fluid.kernels import KERNELS
from fluid.solver import FluidSolver

from ..fluid_model import FluidModel, check_sound_speed, fluid_config, fluid_params, new_particles
from ..scene import Param, Scene, check_whole_cells


class Hydrostatic(Scene):
    name = "hydrostatic"
    summary = "2D tank at rest from a hydrostatic start: floor pressure, spurious speed, level"
    params = (
        Param("H", 0.5, "water depth [m]", lo=1e-3, hi=1e4),
        Param("W", 1.0, "tank width [m]", lo=1e-3, hi=1e5),
        Param("t_end", 2.0, "simulated end time [s]", lo=0.0),
        Param("output_dt", 0.1, "interval of ParaView frames [s]", lo=0.0),
        Param("sample_dt", 0.01, "interval of gauge samples [s]", lo=0.0),
    ) + fluid_params(dx=0.02, c0=25.0, alpha=0.1, delta=0.1, kernel="wendland", h_factor=2.0)
    report_values = (0.05, 0.025, 0.0125)

    def check(self, cfg):
        check_whole_cells(cfg["dx"], {"H": cfg["H"], "W": cfg["W"]}, min_cells=4)
        # (c0 = 0.001 ran to an 'unstable' stop blaming cfl and alpha; c0 = 1 'completed' with a
        # floor pressure 96 % off: review helper)
        check_sound_speed(cfg["c0"], math.sqrt(9.81 * cfg["H"]), "the column's speed scale sqrt(g H) =")

    def build(self, cfg):
        dx, H, W = cfg["dx"], cfg["H"], cfg["W"]
        fc = fluid_config(cfg, dim=2)
        water = lattice((0, 0), (W, H), dx, 2, fluid=fc)
        walls = box_walls((0, 0), (W, 1.5 * H), dx, 2, cfg["layers"])
        P = new_particles(water, walls)
        initialise(P, dx, fc.up, fc.g, EOS[fc.eos], fc.rho0, fc.c0, fc.gamma, 2)
        gauges = Gauges(
            pressure=[PressureGauge("p_floor", (W / 2, 0.0, 0.0), radius=2 * fc.h)],
            level=[LevelGauge("level", (W / 2, 0.0, 0.0), (0, 1, 0), 1.5 * H)],
            kernel_id=KERNELS[fc.kernel], h=fc.h, dim=2)
        pad = cfg["layers"] * dx   # the wall layers lie outside [0, W] x [0, ...]
        fc.domain = ((-1.0 * W - pad, -1.0 * H - pad, -1.0), (2.0 * W + pad, 3.0 * H, 1.0))
        return HydroModel(FluidSolver(fc, P, gauges=gauges))

    def metrics(self, model, series, cfg):
        g = model.solver.cfg.g
        rho0 = model.solver.cfg.rho0
        H = cfg["H"]
        gz = series["gauges.csv"]
        t = gz["t"]
        late = t >= t[-1] - max(0.1 * t[-1], 1e-12)  # the last 10 % of the run, averaged
        p_ref = rho0 * g * H
        return {
            "pressure_error_rel": abs(np.mean(gz["p_floor"][late]) - p_ref) / p_ref,
            "max_speed_rel": float(np.max(series["speed.csv"]["v_max"])) / math.sqrt(g * H),
            "level_error_dx": abs(np.mean(gz["level"][late]) - H) / cfg["dx"],
        }


class HydroModel(FluidModel):
    def sample(self):
        out = super().sample()
        P = self.solver.P
        n = P.n_local
        f = P.kind[:n] == 0
        out["speed.csv"] = {"v_max": float(np.sqrt(np.max(np.einsum("ij,ij->i", P.v[:n][f], P.v[:n][f])))),
                            "ekin": self.solver.kinetic_energy()}
        return out


SCENES = [Hydrostatic()]
