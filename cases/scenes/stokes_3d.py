"""stokes-73.5-3d: the stokes-73.5 wave in a 3D tank, heading at an angle to the axes (default
45 degrees: the heading the submarine scene of cases.md meets its waves at).

Sketch (plan view, z up, periodic in x and y)::

        y = Ly +-----------------------------+
               |        /  /  /  /  /        |   crests (lines k . x = const) at 45 degrees
               |   g3 +  /  /  /  /          |   g0, g1, g2: level gauges along the heading,
               |      / g0 + g1 + g2 +       |   L/3 apart (as the 2D scene's three);
               |    /  /  /  /  /            |   g3: on g0's crest line, L/3 across
        y = 0  +-----------------------------+   + p_deep at g0, z = -d/2; tracers under g0
               x = 0                     x = Lx

The wave repeats along x over Lx = L/|cos(heading)| and along y over Ly = L/|sin(heading)|
(``width`` across a heading parallel to an axis): one wave length along the heading, L sqrt 2
along each axis at 45 degrees. The same generator, floor and physics as the 2D scenes
(cases/scenes/stokes.py, fluid/wavemaker.py): the floor, `layers` rows of wall particles under
z = -d, moves on the undisturbed wave's Lagrangian orbit; the twin ramp or the developed start.

Spacing: dx is the spacing along z (depth/dx whole, as in 2D); along x and y the lattice
takes Lx/n_x and Ly/n_y, n = round(L_axis/dx), so that the periodic lengths hold whole cells
(Lx/dx is irrational at 45 degrees). Those differ from dx by at most 1/(2 n) (0.5 % at dx = 1 m);
masses and h use the cell's volume, (dx_x dx_y dx)^(1/3). The summary's ``parameters`` hold
the dx asked for; ``metrics`` add ``dx_x``, ``dx_y``.

Metrics: those of the 2D scenes (height, period, crest, trough, height decay and mass from
g0-g2; the deep pressure; the tracers' vertical velocity and drift along the heading), and
* ``heading_error_deg``: |direction of the measured wave vector - heading|, the wave vector
  from the first-harmonic phases (demodulated at sigma over the metric window) at g0, g1
  (along the heading) and g3 (across it);
* ``wavelength_error_rel``: |2 pi/|k_measured| - L|/L from the same phases;
* ``crest_line_rms_rel``: RMS(eta_g3 - eta_g0)/a: two gauges on one crest line read one
  signal in the theory.

At exactly 45 degrees the square tank is symmetric under x <-> y, and so is the wave, which
keeps it from turning as a whole (the measured heading_error_deg, 1e-4 to 8e-4 degrees, is the
crest lines' own waviness between g0 and g3); headings off the diagonals test the generator
harder (tests/cases/test_stokes_3d.py: 30 degrees).

Cost and accuracy (benchmarks/waves/README.md section 12): dx = 1 m (H/dx 4, the default) holds
97,344 particles, 0.37 s per step on 2 threads, about 2.6 min per period; over 5 periods the
errors lie within or beside those of the 2D scene at dx 0.75 and 1.5 m (developed start:
height 0.030, w_tracer_rms 0.065, drift 0.24).
"""
from __future__ import annotations

import math

import numpy as np

from fluid import eos as eos_mod
from fluid.gauges import Gauges, LevelGauge, PressureGauge
from fluid.hydrostatic import initialise
from fluid.kernels import KERNELS
from fluid.solver import FluidSolver, check_memory

from ..fluid_model import fluid_config, new_particles
from ..scene import ConfigError, Param
from .stokes import (GAUGE_BASE, N_GAUGES, REPORT_VARIANTS, TRACER_DEPTHS, StokesModel,
                     StokesScene, _rms, gauge_eta)

CROSS = N_GAUGES  #: index of the gauge on g0's crest line (L/3 across the heading)
MAX_PERIODS = 100  #: the longest periodic length a heading may make, in wave lengths
#: the least angle between a heading and an axis [degrees] (|sin| >= 1/MAX_PERIODS)
AXIS_GAP_DEG = math.degrees(math.asin(1.0 / MAX_PERIODS))


def _lattice_3d(n, spacing, z0):
    """Cell-centred lattice of n = (nx, ny, nz) cells of ``spacing`` from (0, 0, z0)."""
    axes = [(np.arange(n[a]) + 0.5) * spacing[a] for a in range(3)]
    axes[2] = z0 + axes[2]
    g = np.meshgrid(*axes, indexing="ij")
    return np.column_stack([c.ravel() for c in g])


class Stokes3D(StokesScene):
    name = "stokes-73.5-3d"
    summary = ("3D doubly periodic tank, the stokes-73.5 wave (H 4 m, L 73.5 m, depth 6 m) "
               "heading 45 degrees to x")
    dim = 3
    dx_default = 1.0
    whole_cells = ("depth",)
    report_values = (2.0, 1.0)  # H/dx = 2, 4 (H/dx 8 would be 0.6 M particles)
    report_overrides = {"output_dt": 0.0}
    report_variants = REPORT_VARIANTS

    def __init__(self):
        super().__init__()
        self.params = self.params + (
            Param("heading", 45.0, "wave heading, from +x towards +y [degrees]", lo=-180.0, hi=180.0),
            Param("width", self.L_default, "periodic length across a heading along x or y [m]",
                  lo=1e-6, hi=1e5),
        )

    def direction(self, cfg):
        th = math.radians(cfg["heading"])
        c, s = math.cos(th), math.sin(th)
        # exact zeros along the axes (cos 90 degrees is 6e-17, which would make Ly 1e18 m)
        return (0.0 if abs(c) < 1e-12 else c, 0.0 if abs(s) < 1e-12 else s)

    def lengths(self, cfg, wave) -> tuple[float, float]:
        """Periodic lengths along x and y [m]."""
        return tuple(lp if math.isfinite(lp) else cfg["width"]
                     for lp in (wave.periodic_length(0), wave.periodic_length(1)))

    def spacing(self, cfg, wave):
        """Cells along x, y, z and their sizes (module docstring)."""
        dx, d = cfg["dx"], cfg["depth"]
        Lx, Ly = self.lengths(cfg, wave)
        n = (max(int(round(Lx / dx)), 1), max(int(round(Ly / dx)), 1), int(round(d / dx)))
        return n, (Lx / n[0], Ly / n[1], d / n[2])

    def check(self, cfg):
        if cfg["floor"] != "particles":
            raise ConfigError(f"parameter 'floor': value {cfg['floor']!r}; allowed in 3D: 'particles'")
        super().check(cfg)
        wave = self.wave(cfg)
        Lx, Ly = self.lengths(cfg, wave)
        for name, lp in (("x", Lx), ("y", Ly)):
            across = not math.isfinite(wave.periodic_length("xy".index(name)))  # lp is the width
            if across and lp > MAX_PERIODS * cfg["L"]:
                # (heading 0, width 8000 m was refused as "parameter 'heading': value 0.0 ...;
                # allowed: 0, ...": the width's fault, under the heading's name; review helper)
                raise ConfigError(f"parameter 'width': value {cfg['width']!r} m is over {MAX_PERIODS} wave "
                                  f"lengths (L = {cfg['L']!r} m) along {name}, the crests' direction at "
                                  f"heading {cfg['heading']!r}; allowed: 16 dx = {16 * cfg['dx']:.6g} m <= "
                                  f"width <= {MAX_PERIODS} L = {MAX_PERIODS * cfg['L']:.6g} m")
            if not across and lp > MAX_PERIODS * cfg["L"]:
                # a heading near an axis: no dx fits (heading 0.001 degrees, L / sin = 4.2e6 m,
                # was refused as 'does not fit in memory ... a larger dx'; review helper)
                raise ConfigError(f"parameter 'heading': value {cfg['heading']!r} degrees makes the periodic "
                                  f"length along {name} {lp:.6g} m, over {MAX_PERIODS} wave lengths; allowed: "
                                  f"0, +-90 or +-180 (the tank's width along the crests is 'width'), or a "
                                  f"heading at least {AXIS_GAP_DEG:.4f} degrees from each of them (L / |cos| "
                                  f"and L / |sin| under {MAX_PERIODS} L)")
            if lp / cfg["dx"] < 16:
                if across:
                    # the length is the 'width' across a heading along an axis: name it (width 1e-6
                    # was refused as "parameter 'dx' ... allowed: dx <= 6.25e-08", a spacing that
                    # H/dx and the memory then refuse; review helper)
                    raise ConfigError(f"parameter 'width': value {cfg['width']!r} m leaves fewer than 16 "
                                      f"cells along {name} (dx = {cfg['dx']!r} m; {name} runs along the "
                                      f"crests at heading {cfg['heading']!r}); allowed: width >= 16 dx = "
                                      f"{16 * cfg['dx']:.6g} m")
                raise ConfigError(f"parameter 'dx': value {cfg['dx']!r} leaves fewer than 16 cells "
                                  f"along {name} (periodic length {lp:.6g} m); allowed: dx <= "
                                  f"{lp / 16:.6g}")

    def gauge_points(self, wave, Lx, Ly):
        """(x, y) of g0..g2 (along the heading, L/3 apart), g3 (on g0's crest line, L/3 across),
        wrapped into the tank, and their unwrapped offsets from g0."""
        d = np.array(wave.direction)
        perp = np.array([-d[1], d[0]])
        c = np.array([0.5 * Lx, 0.5 * Ly])
        offs = [i * wave.L / N_GAUGES * d for i in range(N_GAUGES)] + [wave.L / N_GAUGES * perp]
        pts = [np.mod(c + o, (Lx, Ly)) for o in offs]
        return pts, offs

    # -- build ------------------------------------------------------------------------------
    def build(self, cfg):
        d, H = cfg["depth"], cfg["H"]
        wave = self.wave(cfg)
        Lx, Ly = self.lengths(cfg, wave)
        n, sp = self.spacing(cfg, wave)
        dx_vol = (sp[0] * sp[1] * sp[2]) ** (1.0 / 3.0)
        fc = fluid_config(cfg, dim=3)
        fc.dx = dx_vol
        periodic = [(0, 0.0, Lx), (1, 0.0, Ly)]
        fc.periodic = periodic
        layers = cfg["layers"]
        check_memory(fc, n[0] * n[1] * n[2])  # before the lattice is made (fluid.geometry.lattice)
        water = _lattice_3d(n, sp, -d)
        floor = _lattice_3d((n[0], n[1], layers), sp, -d - layers * sp[2])
        P = new_particles(water, floor, wall_groups=np.zeros(len(floor), dtype=np.int16))
        eos_id = eos_mod.EOS[fc.eos]
        # the still-water column on the vertical spacing, then the masses of the real cells
        initialise(P, sp[2], fc.up, fc.g, eos_id, fc.rho0, fc.c0, fc.gamma, 3)
        P.m[: P.n_local] *= sp[0] * sp[1] / sp[2] ** 2
        maker, walls = self.wave_floor(cfg, wave, P, fc, 3)
        pts, offs = self.gauge_points(wave, Lx, Ly)
        zg = -0.5 * d
        gauges = Gauges(
            pressure=[PressureGauge("p_deep", (pts[0][0], pts[0][1], zg), radius=2.0 * fc.h)],
            level=[LevelGauge(f"eta_g{i}", (p[0], p[1], GAUGE_BASE * d), (0, 0, 1),
                              -GAUGE_BASE * d + 2.0 * H) for i, p in enumerate(pts)],
            kernel_id=KERNELS[fc.kernel], h=fc.h, dim=3)
        fc.domain = ((-Lx, -Ly, -d - 2.0 * H - (layers + 2) * sp[2]), (2.0 * Lx, 2.0 * Ly, 3.0 * H))
        tracers = []
        for f in TRACER_DEPTHS:
            target = np.array([pts[0][0], pts[0][1], -f * d - 0.5 * sp[2]])
            tracers.append(int(np.argmin(np.sum((water - target) ** 2, axis=1))))
        labels = P.x0[tracers].copy()  # rows are gids until the solver sorts them by cell
        solver = FluidSolver(fc, P, walls=walls, gauges=gauges)
        self.hold_current(cfg, maker, solver, 3)
        model = StokesModel(solver)
        model.up = 2
        model.wave, model.maker, model.tracer_gids, model.tracer_labels = wave, maker, tracers, labels
        model.n_fluid, model.periods = len(water), (Lx, Ly)
        model.p_deep_s = float(wave.s_of(pts[0][0], pts[0][1]))
        model.gauge_offsets, model.spacing = offs, sp
        return model

    # -- metrics ----------------------------------------------------------------------------
    def metrics(self, model, series, cfg):
        out = super().metrics(model, series, cfg)
        wave = model.wave
        out["dx_x"], out["dx_y"] = model.spacing[0], model.spacing[1]
        t0, t1 = self.window(cfg, wave)
        gz = series["gauges.csv"]
        t = np.asarray(gz["t"])
        inw = (t >= t0 - 1e-9) & (t <= t1 + 1e-9)
        nan = float("nan")
        out["heading_error_deg"] = out["wavelength_error_rel"] = out["crest_line_rms_rel"] = nan
        if np.count_nonzero(inw) < 8 or np.ptp(t[inw]) < wave.T:
            return out
        tw = t[inw]
        eta = [gauge_eta(gz, i, cfg["depth"])[inw] for i in range(N_GAUGES + 1)]
        out["crest_line_rms_rel"] = _rms(eta[CROSS] - eta[0]) / wave.a
        # first harmonic of each gauge over whole periods of the window: arg = k . x (+ const)
        nT = max(int(np.ptp(tw) / wave.T), 1)
        sel = tw <= tw[0] + nT * wave.T
        phase = [np.angle(np.trapezoid((e[sel] - np.mean(e[sel])) * np.exp(1j * wave.sigma * tw[sel]),
                                       tw[sel])) for e in eta]

        def dphi(i):
            return math.remainder(phase[i] - phase[0], 2.0 * math.pi)

        d = np.array(wave.direction)
        perp = np.array([-d[1], d[0]])
        k_par = dphi(1) / float(np.dot(model.gauge_offsets[1], d))
        k_perp = dphi(CROSS) / float(np.dot(model.gauge_offsets[CROSS], perp))
        out["heading_error_deg"] = abs(math.degrees(math.atan2(k_perp, k_par)))
        k = math.hypot(k_par, k_perp)
        out["wavelength_error_rel"] = abs(2.0 * math.pi / k - wave.L) / wave.L if k > 0 else nan
        return out


SCENES = [Stokes3D()]
