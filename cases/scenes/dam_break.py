"""dam-break: a water column of width a and height 2a collapses along a dry floor.

Sketch (2D, y up; 3D adds a width in z):

    y=4a |                              |
         |                              |
    y=2a |######                        |
         |######  water                 |
         |######                        |
    y=0  |######________________________|
         x=0   x=a                   x=L = 8a

The column starts hydrostatic at rest against the left wall (Martin & Moyce 1952, Phil. Trans.
R. Soc. A 244; their a = 2.25 in = 0.05715 m). ``front.csv`` records x_front(t): the largest x of
the fluid particles within two spacings of the floor; with a kernel wider than h = 1.3 dx the
band widens with h, to 2 dx h / (1.3 dx), because the surge's tip rides on the wall rows'
repulsion about 1.2 h above the floor (1.6 dx at h = 1.3 dx, 2.5 dx at h = 2 dx: a band of two
spacings then holds only the water behind the tip, and the front lagged, Z = 1.04 for 3.6 at
T = 3, front_error_rel 0.72 at dx = a/10). Metrics: front position at the
dimensionless times T = t sqrt(2 g / a) = 1, 2, 3 in units of a (Z = x_front / a), and
``front_error_rel``, the largest |Z - Z_MM| / Z_MM at those times against Martin & Moyce's
measurements for n^2 = 2, a = 2.25 in (their figure, as digitised in Koshizuka & Oka 1996,
Nucl. Sci. Eng. 123; linear between the points of MM_T, MM_Z). The experiment's front is
known to lag (the column was released by removing a retaining membrane in a finite time), and
the error grows as the spacing shrinks: `python -m cases report dam-break` (one core) gives
front_error_rel 0.024 / 0.091 / 0.123 at dx = a/10 / a/20 / a/40 (698 / 1,778 / 5,138
particles, 1.5 / 4.8 / 25.6 s), with Z = 1.36 / 1.45 / 1.49 at T = 1 and 3.58 / 3.84 / 3.96 at
T = 3 against the experiment's 1.33 and 3.64: the coarse runs' numerical viscosity slows the
front onto the experiment, the finer ones run ahead of it.
"""
from __future__ import annotations

import math

import numpy as np

from fluid.eos import EOS
from fluid.geometry import box_walls, lattice
from fluid.hydrostatic import initialise
from fluid.particles import Kind
from fluid.solver import FluidConfig, FluidSolver

from ..fluid_model import FluidModel, check_sound_speed, fluid_config, fluid_params, new_particles
from ..scene import Param, Scene, check_whole_cells


#: Martin & Moyce 1952, n^2 = 2, a = 2.25 in: T = t sqrt(2 g/a) and Z = x_front/a
MM_T = np.array([0.832, 1.219, 1.997, 2.547, 3.345, 4.034])
MM_Z = np.array([1.217, 1.474, 2.292, 2.995, 4.134, 4.944])


class DamBreak(Scene):
    name = "dam-break"
    summary = "2D dam break (Martin & Moyce column a x 2a); front position over time"
    dim = 2
    params = (
        Param("a", 0.05715, "column width [m]; height 2a", lo=1e-3, hi=100.0),
        Param("length", 8.0, "tank length in units of a", lo=2.0, hi=100.0),
        Param("t_end", 0.4, "simulated end time [s]", lo=0.0),
        Param("output_dt", 0.02, "interval of ParaView frames [s]", lo=0.0),
        Param("sample_dt", 0.002, "interval of front samples [s]", lo=0.0),
    ) + fluid_params(dx=0.05715 / 40, c0=20.0, alpha=0.02, delta=0.1)
    report_values = (0.05715 / 10, 0.05715 / 20, 0.05715 / 40)

    def check(self, cfg):
        a = cfg["a"]
        lengths = {"a": a, "length x a": cfg["length"] * a}
        if self.dim == 3:
            lengths["width x a"] = cfg["width"] * a
        check_whole_cells(cfg["dx"], lengths, min_cells=4)
        check_sound_speed(cfg["c0"], math.sqrt(2 * 9.81 * 2 * cfg["a"]), "the front speed sqrt(2 g 2a) =")

    def geometry(self, cfg, fluid=None):
        """(water, walls, tank length); ``fluid``: the solver's FluidConfig, whose memory check
        then comes before the lattice is made (fluid.geometry.lattice)."""
        a, dx, dim = cfg["a"], cfg["dx"], self.dim
        L = cfg["length"] * a
        width = cfg.get("width", 0.0) * a
        hi_w = (a, 2 * a, width) if dim == 3 else (a, 2 * a)
        hi_t = (L, 4 * a, width) if dim == 3 else (L, 4 * a)
        lo = (0.0,) * dim
        return lattice(lo, hi_w, dx, dim, fluid=fluid), box_walls(lo, hi_t, dx, dim, cfg["layers"]), L

    def build(self, cfg):
        fc = fluid_config(cfg, dim=self.dim)
        water, walls, L = self.geometry(cfg, fc)
        P = new_particles(water, walls)
        initialise(P, cfg["dx"], fc.up, fc.g, EOS[fc.eos], fc.rho0, fc.c0, fc.gamma, self.dim)
        m = cfg["layers"] * cfg["dx"] + 1e-9
        a = cfg["a"]
        hi = [L + m, 4 * a + 4 * a, 1.0]
        lo = [-m, -m, -1.0]
        if self.dim == 3:
            lo[2], hi[2] = -m, cfg["width"] * a + m
        fc.domain = (tuple(lo), tuple(hi))
        return DamBreakModel(FluidSolver(fc, P), front_band(cfg["dx"], cfg["h_factor"]))

    def metrics_from(self, cfg):
        """T = t sqrt(2 g / a) = 3, the last of the front's reference times."""
        return 3.0 / math.sqrt(2.0 * FluidConfig.g / cfg["a"])

    def metrics(self, model, series, cfg):
        fr = series["front.csv"]
        a, g = cfg["a"], model.solver.cfg.g
        T = fr["t"] * math.sqrt(2 * g / a)
        out = {"front_final_Z": float(fr["x_front"][-1] / a)}
        errs = []
        for Tk in (1.0, 2.0, 3.0):
            # NaN where the run ended before T = Tk (the key is there all the same)
            # (the run's end decides: the last sample may fall up to sample_dt before t_end)
            Z = float(np.interp(Tk, T, fr["x_front"]) / a) if model.t * math.sqrt(2 * g / a) >= Tk * (1 - 1e-9) \
                else math.nan
            out[f"front_Z_at_T{int(Tk)}"] = Z
            Z_mm = float(np.interp(Tk, MM_T, MM_Z))
            errs.append(abs(Z - Z_mm) / Z_mm)
        out["front_error_rel"] = max(errs) if all(math.isfinite(e) for e in errs) else math.nan
        return out


def front_band(dx: float, h_factor: float) -> float:
    """Height [m] of the band above the floor whose fluid rows make the front: two spacings,
    widened in proportion to h beyond h = 1.3 dx (the tip's stand-off on the wall rows scales
    with h)."""
    return 2.0 * dx * max(1.0, h_factor / 1.3)


class DamBreakModel(FluidModel):
    def __init__(self, solver, band):
        super().__init__(solver)
        self.band = band

    def sample(self):
        P = self.solver.P
        n = P.n_local
        up = self.solver.cfg.up
        f = (P.kind[:n] == Kind.FLUID) & (P.x[:n, up] < self.band)
        x_front = float(P.x[:n, 0][f].max()) if f.any() else float("nan")
        return {"front.csv": {"x_front": x_front, "ekin": self.solver.kinetic_energy()}}


class DamBreak3D(DamBreak):
    name = "dam-break-3d"
    summary = "3D dam break in a box (the 2D column extruded over a width); for timing"
    dim = 3
    params = DamBreak.params + (
        Param("width", 1.0, "box width in z in units of a", lo=0.1, hi=100.0),
        Param("dx", 0.05715 / 12, "particle spacing [m]", lo=1e-6),
        Param("t_end", 0.2, "simulated end time [s]", lo=0.0),
    )
    report_values = (0.05715 / 6, 0.05715 / 10, 0.05715 / 14)


SCENES = [DamBreak(), DamBreak3D()]
