"""stokes-294 and stokes-73.5: regular second-order Stokes waves in a periodic 2D tank made by
the moving floor (paper section 3; cases.md "Wave generation").

Sketch (2D, y up, periodic in x over one wave length L)::

        y = 0  ~~~~~~~~~~~~~~~~~~~~~~~~~~  still-water level (SWL); wave travels towards +x
               |  o tracers (x = L/2: surface, d/4, d/2 below SWL)        |
               |  | level gauges at x = 0, L/3, 2L/3 (from y = -d/2 up)   |
               |  + pressure gauge (x = L/2, y = -d/2)                     |
        y = -d ==========================================  floor: `layers` rows of wall particles
               x = 0                                  x = L   moved on the undisturbed wave's
                                                              Lagrangian orbit (fluid/wavemaker.py)

Numbers (cases.md): stokes-294: H = 16 m, L = 294 m, d = 24 m, dx = 0.5 m (paper);
stokes-73.5: H = 4 m, L = 73.5 m, d = 6 m (chosen, 1/4 scale), dx = 0.125 m (chosen).
Both H/L = 0.054, deep-water theory (the paper's), T = sqrt(2 pi L/g) = 13.72 s and 6.86 s
at the linear frequency; by default (``amplitude_dispersion``) the floor and the developed
start use Stokes' third-order frequency, T = 13.52 s and 6.76 s (ka = 0.171; the layer
amplifies the 1.5 % detuning of the linear one into 2.6 % higher waves, fluid/wavemaker.py).
t_end and output_dt stay in linear periods.
Chosen here: c0 = 40 m/s at 1/4 scale and 80 m/s at full scale (Froude scaling; about 20 x the
fastest orbital speed, hydrostatic compression g d/c0^2 = 3.7 %), alpha = 0.02, delta-SPH 0.1,
the Wendland C2 kernel at h = 2 dx. With the cubic spline at h = 1.3 dx a free wave (floor
fixed, 24 m deep, H/dx = 8) loses 19 % of its kinetic energy per period, with Wendland C2 at
h = 2 dx 4 % (1.6-1.7 % in a 36 m tank, close to the 2.0 % of nu = alpha h c0/8;
benchmarks/waves/README.md sections 4 and 16): the compressed lattice of the cubic spline turns
noisy (the hydrostatic scene's instability) and the viscosity takes that energy; the floor
then puts it back with momentum that drives a spurious mean current. stokes-73.5, 10 periods,
cubic -> Wendland: height_error_rel developed 0.086 -> 0.068 (H/dx 8), 0.074 -> 0.053 (16);
w_tracer_rms_rel 0.61 -> 0.35, 0.56 -> 0.34; height_decay_rel -0.093 -> -0.034, -0.071 ->
-0.023 (at similar cost: the wider kernel allows a longer time step). At the paper's spacing
(stokes-294 at dx 0.5 m, the same run as stokes-73.5 at 0.125 m by Froude scaling), ramp /
developed: height_error_rel 0.040 / 0.040, height_decay_rel 0.037 / -0.021, w_tracer_rms_rel
0.25 / 0.34 (the top particle row drifts 1.4-1.6 x the Stokes drift; d/4 and d/2: 0.06-0.15,
single particles, not reproducible beyond that level), benchmarks/waves/README.md sections 7,
8 and 11 (24-25 min per run on one core then, 16-20 min now); rerun in the eleventh session
after an EOS change at round-off level: w_tracer_rms_rel 0.251 / 0.333, height_decay_rel 0.040 /
-0.019 (section 16); twelfth session, with the 2D copies of the pair loops: 0.249 / 0.335,
0.034 / -0.021 (section 17); fourteenth: 0.247 / 0.341, 0.038 / -0.019, and with the developed
start's dynamic pressure at the column's density 0.326 / -0.018 (section 19: the developed
start leaves a circulation cell of one wave length, 0.19 m/s at the top, which the ramp does
not make, the cause of its larger tracer error). The ramped height_decay_rel is the beat of the
free wave the ramp leaves (5.5-6.5 % of H, period about 3.1-3.6 T) over the 7-period window;
with the beat fitted out the ramped waves grow 1-4 % per 10 periods like the developed ones
(section 9, ``diagnose.py beat``). That free wave travels with the forced one (4.5-5 % of its
amplitude) at 0.72-0.74 sigma, not at the linear layer's 0.687 sigma (the steep forced wave
shifts it), so the linear spacing of the twin ramp misses it; tuning the halves' spacing and
shares to cancel it leaves as much free wave travelling the other way, and within two periods
no sum of half-cosine ramps cancels both (section 18, ``diagnose.py modes``).

``floor = faces``: the floor is a chain of structure faces instead of wall particles (the
paper's structure-face walls; issue "structure faces with prescribed motion"): nodes every dx
along y = -d over [-L, 2L] (the chain cannot wrap round the periodic box, so it reaches one
wave length past it on each side and t_end is bounded by the floor's Stokes drift), each node
prescribed on its label's Lagrangian orbit under the same ramp, one-sided faces with normals
up, coupled to the water by penalty contact with kernel completion and contact damping 1.0
(coupling/contact.py); with the developed start the faces start with the floor's orbital
velocity. Measured against the particle floor (stokes-73.5, developed start, 3 periods):
H/dx 8: height_error_rel 0.069 / 0.034, w_tracer_rms_rel 0.132 / 0.061, p_deep_error_rel
0.26 / 0.07; H/dx 16: 0.053 / 0.039, 0.092 / 0.056, 0.19 / 0.05 (the deep gauge carries the
penalty contact's acoustic noise; benchmarks/waves/README.md section 13).

``hold_current = true`` (default false, the paper's method alone): a uniform horizontal
acceleration of the water relaxes its mean velocity to the theory's mean drift over T/4
(fluid/mean_current.py), which takes out the mean current the floor feeds while it replaces
the wave's losses (benchmarks/waves/README.md sections 1 and 7). At the paper's spacing
(stokes-294, dx 0.5, 10 periods), ramp / developed, against the default: height_error_rel
0.035 / 0.031 (0.040 / 0.040), height_decay_rel 0.032 / -0.003 (0.035 / -0.021),
w_tracer_rms_rel 0.164 / 0.266 (0.250 / 0.339), the surface tracer's drift error 0.35 / 0.46
(0.45 / 0.59), w_tracer_rms_euler_rel 0.071 / 0.056 (0.073 / 0.044); section 15. With
``alpha = 0`` as well: w_tracer_rms_rel 0.132 / 0.243 (the surface tracer 0.118 / 0.243), but
w_tracer_rms_euler_rel 0.119 / 0.135 (section 16).

Starts: ``developed = false`` ramps the floor over ``ramp_periods`` (default 2, as the paper).
By default (``twin_ramp = true``) the ramp is two half-amplitude half-cosine ramps
pi/(sigma - sigma_d) = 1.55 T apart (0.45 T each), whose free waves of the layer cancel to leading
order; each half lasts T/4 to tau, so ramp_periods must lie in 1.80-3.10 here (a value outside
what the tank allows is refused, not stretched: fluid.wavemaker.twin_ramp_range; a tank of 24 m
under the 73.5 m wave needs 16.6-32.7 T), and 0 (a floor started at full speed) is refused
too. ``twin_ramp = false`` is one half-cosine over ramp_periods: at k d = 0.513 it leaves a
free wave of the layer (0.68 of the forced one) that beats against the forced one (period
2 pi/(sigma - sigma_d), 3.2 T; fluid/wavemaker.py): crests up to 4.7 m instead of 2.2 m,
height_error_rel 0.33 at dx 0.5 (benchmarks/waves/README.md). ``quiet_ramp = true`` ramps over
3 pi/(sigma - sigma_d) = 4.8 T instead, which leaves none in the oscillator model (measured at
the paper's spacing, ``t_end`` 15.8 T for a 10-period window: a beat of 0.02-0.03 H against the
twin ramp's 0.055-0.065 H, height_decay_rel -0.022, but w_tracer_rms_rel 0.36;
benchmarks/waves/README.md section 17). ``developed = true`` starts
every particle on the wave (scene stokes-73.5-developed, for the report).

Metrics (summary.json), over t in [T_ramp + T, t_end] (periods 3 to 10 by default), or
[0, t_end] with the developed start:
* ``height_error_rel`` = max over gauges of |<crest - trough> - H|/H (zero-up-crossing waves);
  per gauge ``height_err_g{i}``; ``period_error_rel`` likewise (|<T_wave> - T|/T), ``period_err_g{i}``;
* ``crest_error_rel``, ``trough_error_rel``: |<crest> - crest_2|/crest_2 and likewise for the
  trough, crest_2 = a + k a^2/2, trough_2 = -a + k a^2/2 (the second-order asymmetry), all gauges;
* ``w_tracer_rms_rel``: max over tracers of RMS(w_SPH - w_L)/(a sigma), w_L the vertical
  Lagrangian velocity of the tracer's label under the same ramp (paper fig. 3; target < 5 %);
  ``w_tracer_rms_euler_rel``: the same against the Eulerian w at the tracer's actual position;
* ``level_lost_fraction``: the share of the window's level samples (all gauges) where a gauge
  found no surface (NaN: a trough below its start at -depth/2, from H = 7.2 m in stokes-73.5's
  tank, or an overturning crest); a gauge that lost it gives no heights, periods, crests or
  troughs (a 10.4 m wave's heights were 56 % off, from the waves the gauges still saw);
* ``height_decay_rel``: -(slope of the linear fit of the wave heights against time) x 10 T / H
  (decay over 10 periods; target < 3 %); NaN for a window of samples shorter than 4 periods
  (the free wave's beat, 3.1-3.6 T, would pass for a decay; the quiet ramp leaves 4.35);
* ``drift_error_rel``: max over tracers of |U - U_s(z0)|/U_s(z0), U the tracer's mean speed
  between its mean positions over the first and the last Lagrangian period of the window;
  per tracer ``drift_err_tr{i}``;
* ``mass_error_rel``: change of the mean water level (all gauges, over one period) from the
  first period of the run to the last, over the depth d. The gauges read the level where the
  fill is 1/2, and the fill inside a column whose particles lose their lattice falls below 1:
  the level then rises while the volume does not (stokes-73.5, dx 0.5, 10 periods: 0.0148,
  while the volume changed by -0.099 %; found by a review helper, 2026-12-25);
* ``volume_error_rel``: |V(t_end) / V(0) - 1|, V = sum of m / rho over the fluid rows (gauges.csv
  column ``volume``): the mass of a row never changes (periodic: none is lost), so this is
  the weakly compressible fluid's loss or gain of water;
* ``p_deep_error_rel``: RMS(p_gauge - p_theory)/(rho g a e^{k y_g}) at the deep gauge, p_theory
  the EOS-consistent hydrostatic pressure plus the second-order dynamic pressure of water of
  density rho (incompressible theory): the weakly compressible column is rho_b / rho =
  1.0176 times denser at the gauge (c0 of the scene), and its dynamic pressure scales with
  rho_b, which alone gives 0.0126 (dx 0.5, review helper, 2026-12-25): the model's
  compressibility is part of this error;
* ``free_wave_rel``, ``counter_wave_rel``: amplitude of the free wave of wave number k that
  travels with the forced one / the other way, over the forced wave's (what a ramp or a start
  leaves; :func:`free_waves`); NaN when the window is shorter than the beat 2 pi/(sigma - sigma_d)
  would need to tell them apart.
"""
from __future__ import annotations

import math

import numpy as np

from coupling.contact import ContactConfig
from coupling.coupled import Coupled
from coupling.transport import make_transport
from fluid import eos as eos_mod
from fluid.boundaries import Walls
from fluid.gauges import Gauges, LevelGauge, PressureGauge
from fluid.geometry import box_walls, lattice
from fluid.hydrostatic import initialise
from fluid.kernels import KERNELS
from fluid.mean_current import MeanCurrentHold
from fluid.solver import FluidSolver
from fluid.stokes import StokesError, StokesWave
from fluid.wavemaker import WaveMaker, developed_start, quiet_ramp_time, twin_ramp_range, twin_ramp_times
from structure import BeamSection, Material, Structure, StructureMesh

from ..fluid_model import FluidModel, check_sound_speed, fluid_config, fluid_params, new_particles
from ..scene import ConfigError, Param, Scene, check_whole_cells
from .floating_box import CoupledModel

G = 9.81
N_GAUGES = 3
GAUGE_BASE = -0.5  # level gauges start at y = GAUGE_BASE * depth and look up
DECAY_MIN_PERIODS = 4.0  # height_decay_rel needs a window of at least this many periods
TRACER_DEPTHS = (0.0, 0.25, 0.5)  # label depth below SWL as a fraction of d (0: the top row)
#: relaxation time of ``hold_current`` [wave periods]: long beside a step, short beside the
#: growth of the floor-fed current (periods)
HOLD_TAU = 0.25


#: `cases report`: every spacing with the paper's ramped floor and with the developed start
REPORT_VARIANTS = {"ramp": {"developed": False}, "developed": {"developed": True}}


def _deep_period(L: float) -> float:
    return math.sqrt(2.0 * math.pi * L / G)


class StokesScene(Scene):
    """A periodic 2D tank one wave length long with a moving floor (shared by both scenes)."""

    H_default = 4.0
    L_default = 73.5
    depth_default = 6.0
    dx_default = 0.125
    c0_default = 40.0
    developed_default = False

    def __init__(self):
        T = _deep_period(self.L_default)
        self.params = (
            Param("H", self.H_default, "wave height [m]", lo=1e-6, hi=1e3),
            Param("L", self.L_default, "wave length = tank length (periodic) [m]", lo=1e-6, hi=1e5),
            Param("depth", self.depth_default, "tank depth below the still-water level [m]", lo=1e-6, hi=1e4),
            Param("deep", True, "deep-water Stokes theory (the paper's); false: finite depth "
                  "water_depth (> depth)"),
            Param("amplitude_dispersion", True, "deep water: drive and start the wave at Stokes' "
                  "third-order frequency sqrt(g k)(1 + (ka)^2/2) (T 1.5 % shorter here); false: "
                  "the linear one (2.6 % higher waves, fluid/wavemaker.py); deep = false runs (and "
                  "records) false"),
            Param("water_depth", 0.0, "water depth of the finite-depth theory [m], only with deep = "
                  "false, and then > depth (a floor on the theory's sea bed only slides and makes "
                  "almost no wave)", lo=0.0, hi=1e5),
            Param("ramp_periods", 2.0, "ramp time of the floor motion [wave periods], > 0; with "
                  "twin_ramp within what its halves can make (1.80-3.10 here; the tank sets it); "
                  "ignored with developed or quiet_ramp", lo=0.0, hi=10.0),
            Param("quiet_ramp", False, "ramp over 3 pi/(sigma - sigma_d) instead (about 4.8 T "
                  "here): leaves no free wave of the layer (fluid/wavemaker.py)"),
            Param("twin_ramp", True, "two half-amplitude ramps pi/(sigma - sigma_d) apart, "
                  "ramp_periods in all (1.55 T + 0.45 T here): no free wave of the layer to "
                  "leading order within 2 periods (fluid/wavemaker.py)"),
            Param("developed", self.developed_default, "start every particle on the developed "
                  "wave (position, velocity, density); no ramp"),
            Param("floor", "particles", "the moving floor: 'particles' (`layers` rows of wall "
                  "particles) or 'faces' (a chain of structure faces on the same orbits, penalty "
                  "contact, coupling/; 2D, one process)", choices=("particles", "faces")),
            Param("contact_damping", 1.0, "floor = faces: contact damping zeta [-]", lo=0.0, hi=2.0),
            Param("completion", True, "floor = faces: fill the fluid kernel behind the floor with "
                  "virtual points (coupling/contact.py)"),
            Param("hold_current", False, "hold the water's mean current at the theory's (a uniform "
                  "horizontal acceleration relaxing it over T/4: takes out the current the floor "
                  "feeds; fluid/mean_current.py)"),
            Param("t_end", round(10.0 * T, 6), "simulated end time [s] (10 wave periods)", lo=0.0),
            Param("output_dt", round(T, 6), "interval of ParaView frames [s] (one period)", lo=0.0),
            Param("sample_dt", round(T / 50.0, 6), "interval of gauge and tracer samples [s]", lo=0.0),
        ) + fluid_params(dx=self.dx_default, c0=self.c0_default, alpha=0.02, delta=0.1, cfl=0.4,
                         kernel="wendland", h_factor=2.0)

    # -- parameters -------------------------------------------------------------------------
    #: parameters that the spacing must divide into whole cells
    whole_cells = ("L", "depth")

    def direction(self, cfg) -> tuple[float, float]:
        """Horizontal heading of the wave (2D: along +x)."""
        return (1.0, 0.0)

    def wave(self, cfg) -> StokesWave:
        try:
            if cfg["deep"]:
                w = StokesWave(cfg["H"], L=cfg["L"], depth=cfg["depth"], deep=True, g=G,
                               rho=1000.0, amplitude_dispersion=cfg["amplitude_dispersion"],
                               direction=self.direction(cfg))
            else:
                h = cfg["water_depth"] or cfg["depth"]
                w = StokesWave(cfg["H"], L=cfg["L"], depth=h, g=G, rho=1000.0,
                               direction=self.direction(cfg))
            w.check_tank(cfg["depth"])
        except StokesError as exc:
            # the theory's API switch check_crest is not a scene parameter: not offered here
            text = str(exc).replace(", or check_crest = False", "")
            raise ConfigError(f"scene '{self.name}': {text}") from None
        return w

    def check(self, cfg):
        dx = cfg["dx"]
        if cfg["floor"] == "particles" and cfg["layers"] < 2:
            # one layer under a moving floor lets the water through (stokes-73.5 dx 0.75: a row
            # 'left the domain' below the floor at t = 5.1 s; review helper)
            raise ConfigError(f"parameter 'layers': value {cfg['layers']!r} wall layer under the moving floor "
                              f"lets the water through; allowed: layers >= 2")
        if cfg["H"] / dx < 2.0:
            raise ConfigError(f"parameter 'dx': value {dx!r} is too coarse for H = {cfg['H']!r} m; "
                              f"allowed: dx <= H/2 = {cfg['H'] / 2!r}")
        check_whole_cells(dx, {name: cfg[name] for name in self.whole_cells})
        check_whole_cells(dx, {"depth": cfg["depth"]}, min_cells=3)  # tracers at d/4, d/2 on rows
        if cfg["L"] / dx < 16:
            raise ConfigError(f"parameter 'dx': value {dx!r}; allowed: dx <= L/16 = {cfg['L'] / 16!r}")
        if cfg["deep"] and cfg["water_depth"] != 0.0:
            raise ConfigError(f"parameter 'water_depth': value {cfg['water_depth']!r} is the finite-depth "
                              f"theory's, and deep = true (the deep-water theory has no sea bed); allowed: "
                              f"0 with deep = true, or deep = false")
        if not cfg["deep"]:
            # the finite-depth theory runs at its linear frequency: record what the run uses (it
            # recorded amplitude_dispersion = true while the wave ran without; review helper)
            cfg["amplitude_dispersion"] = False
        wave = self.wave(cfg)
        if not cfg["deep"] and (cfg["water_depth"] or cfg["depth"]) <= cfg["depth"] * (1.0 + 1e-9):
            raise ConfigError(
                f"parameter 'water_depth': value {cfg['water_depth']!r} puts the finite-depth theory's sea bed "
                f"at the tank floor (depth = {cfg['depth']!r} m), where the theory moves the floor only "
                f"along itself: a floor that slides makes almost no wave (height_error_rel 0.80 at H = 0.75, "
                f"dx 0.375); allowed: water_depth > depth (the floor above the sea bed moves up and down), "
                f"or deep = true")

        self._check_ramp(cfg, wave)
        A1s, _, B2s, _, _, Us = wave.orbit_coefficients(0.0)[:, 0]
        u = wave.sigma * (A1s + 2.0 * abs(B2s)) + Us  # the fastest particle of the theory's wave
        check_sound_speed(cfg["c0"], u, "the wave's fastest flow at the crest, a sigma + U_s =")
        if cfg["floor"] == "faces":
            # the face chain spans [-L, 2L] and drifts with the floor's Stokes drift; the water
            # in [0, L) must stay over it (a chain cannot wrap round the periodic box)
            d = cfg["depth"]
            room = cfg["L"] - wave.a * math.exp(-wave.k * d) - 4.0 * cfg["h_factor"] * dx
            drift = float(wave.stokes_drift(-d))
            if drift * cfg["t_end"] > room:
                raise ConfigError(f"parameter 't_end': value {cfg['t_end']!r} lets the floor faces "
                                  f"drift {drift * cfg['t_end']:.4g} m; allowed with floor = faces: "
                                  f"t_end <= {room / drift:.6g} s (the face chain reaches one wave length past "
                                  f"the periodic box)")

    def _check_ramp(self, cfg, wave) -> None:
        """The ramp the settings ask for is the one that runs: no zero ramp (the floor would start
        at full speed under water at rest), and a twin ramp only within the totals it can make
        in this tank (fluid.wavemaker.twin_ramp_range; it would stretch or cut the time silently)."""
        if cfg["developed"] or cfg["quiet_ramp"]:
            return  # ramp_periods is not used
        rp, T = cfg["ramp_periods"], wave.T
        if rp <= 0.0:
            raise ConfigError(f"parameter 'ramp_periods': value {rp!r} starts the floor at full orbit speed "
                              f"under water at rest (an impulse that throws water through the floor); "
                              f"allowed: ramp_periods > 0, or developed = true to start the water on the wave")
        rng = twin_ramp_range(wave, cfg["depth"]) if cfg["twin_ramp"] else None
        hi = self.all_params()["ramp_periods"].hi
        if rng is not None and rng[0] / T > hi:  # (the message offered a range the parameter refuses)
            raise ConfigError(
                f"parameter 'twin_ramp': value True has no ramp in this tank (depth {cfg['depth']!r} m, "
                f"k d = {wave.k * cfg['depth']:.3g}): its shortest twin ramp is {rng[0] / T:.4g} periods, "
                f"beyond ramp_periods' {hi:g}; allowed: twin_ramp = false (one half-cosine of any length), "
                f"or quiet_ramp = true")
        if rng is not None and not rng[0] / T - 1e-9 <= rp <= rng[1] / T + 1e-9:
            raise ConfigError(
                f"parameter 'ramp_periods': value {rp!r} is not a twin ramp of this tank (depth "
                f"{cfg['depth']!r} m, k d = {wave.k * cfg['depth']:.3g}): its two halves are tau = "
                f"pi/(sigma - sigma_d) = {0.5 * rng[1] / T:.4g} T apart and each lasts from T/4 to tau; "
                f"allowed with twin_ramp = true: {rng[0] / T:.4g} <= ramp_periods <= {rng[1] / T:.4g}, "
                f"or twin_ramp = false (one half-cosine of any length), or quiet_ramp = true")

    def t_ramp(self, cfg, wave) -> float:
        return self.ramp_times(cfg, wave)[0]

    def ramp_times(self, cfg, wave) -> tuple[float, float]:
        """(t_ramp, delay) of the wave maker: delay > 0 is the twin ramp."""
        if cfg["developed"]:
            return 0.0, 0.0
        if cfg["quiet_ramp"]:
            return quiet_ramp_time(wave, cfg["depth"]), 0.0
        if cfg["twin_ramp"] and cfg["ramp_periods"] > 0:
            return twin_ramp_times(wave, cfg["depth"], cfg["ramp_periods"] * wave.T)
        return cfg["ramp_periods"] * wave.T, 0.0

    def window(self, cfg, wave) -> tuple[float, float]:
        t0 = 0.0 if cfg["developed"] else self.t_ramp(cfg, wave) + wave.T
        return t0, cfg["t_end"]

    def metrics_from(self, cfg) -> float:
        """Two periods into the window: the heights and periods need whole waves at the gauges."""
        wave = self.wave(cfg)
        return self.window(cfg, wave)[0] + 2.0 * wave.T

    # -- build ------------------------------------------------------------------------------
    def wave_floor(self, cfg, wave, P, fc, dim):
        """The wave maker moving the wall rows (group 0) and, with ``developed``, every row of P
        put on the developed wave; returns (maker, walls)."""
        eos_id = eos_mod.EOS[fc.eos]
        t_ramp, delay = self.ramp_times(cfg, wave)
        maker = WaveMaker(wave, dim=dim, t_ramp=t_ramp, periodic=fc.periodic,
                          tank_depth=cfg["depth"], ramp_delay=delay)
        if cfg["developed"]:
            developed_start(P, wave, dim,
                            lambda p: eos_mod.density(p + fc.p0, eos_id, fc.rho0, fc.c0, fc.gamma, fc.p0),
                            periodic=fc.periodic, p_hydro=lambda depth: eos_hydrostatic_pressure(depth, fc))
        walls = Walls()
        walls.add(0, maker)
        return maker, walls

    def build(self, cfg):
        dx, L, d = cfg["dx"], cfg["L"], cfg["depth"]
        wave = self.wave(cfg)
        fc = fluid_config(cfg, dim=2)
        periodic = [(0, 0.0, L)]
        fc.periodic = periodic
        water = lattice((0.0, -d), (L, 0.0), dx, 2, fluid=fc)
        faces = cfg["floor"] == "faces"
        floor = np.zeros((0, 3)) if faces else box_walls((0.0, -d), (L, 0.0), dx, 2, cfg["layers"],
                                                         sides=[(1, 0)])
        P = new_particles(water, floor, wall_groups=np.zeros(len(floor), dtype=np.int16))
        eos_id = eos_mod.EOS[fc.eos]
        initialise(P, dx, fc.up, fc.g, eos_id, fc.rho0, fc.c0, fc.gamma, 2)  # masses, still water
        maker, walls = self.wave_floor(cfg, wave, P, fc, 2)
        if faces:
            walls = None
        yg = -0.5 * d
        gauges = Gauges(
            pressure=[PressureGauge("p_deep", (0.5 * L, yg, 0.0), radius=2.0 * fc.h)],
            level=[LevelGauge(f"eta_g{i}", (i * L / N_GAUGES, GAUGE_BASE * d, 0.0), (0, 1, 0),
                              -GAUGE_BASE * d + 2.0 * cfg["H"]) for i in range(N_GAUGES)],
            kernel_id=KERNELS[fc.kernel], h=fc.h, dim=2)
        fc.domain = ((-L, -d - 2.0 * cfg["H"] - (cfg["layers"] + 2) * dx, -1.0),
                     (2.0 * L, 3.0 * cfg["H"], 1.0))
        # tracers: fluid labels nearest (L/2, -f d), f in TRACER_DEPTHS (the top row for f = 0)
        nf = len(water)
        tracers = []
        for f in TRACER_DEPTHS:
            target = np.array([0.5 * L, -f * d - 0.5 * dx])
            tracers.append(int(np.argmin(np.sum((water[:, :2] - target) ** 2, axis=1))))
        labels = P.x0[tracers].copy()
        solver = FluidSolver(fc, P, walls=walls, gauges=gauges)
        self.hold_current(cfg, maker, solver, 2)
        model = face_floor_model(cfg, maker, solver) if faces else StokesModel(solver)
        model.wave, model.maker, model.tracer_gids, model.tracer_labels = wave, maker, tracers, labels
        model.n_fluid, model.periods, model.p_deep_s = nf, (L,), 0.5 * L * wave.direction[0]
        return model

    def hold_current(self, cfg, maker, solver, dim) -> None:
        """With ``hold_current``: the force hook holding the mean current (fluid/mean_current.py),
        relaxation time T/4, installed on the serial solver before a distributed one takes over."""
        if cfg["hold_current"]:
            solver.add_force_hook(MeanCurrentHold(maker, solver.P, dim, tau=HOLD_TAU * maker.wave.T))

    # -- metrics ----------------------------------------------------------------------------
    def metrics(self, model, series, cfg):
        wave, maker = model.wave, model.maker
        T, H, d = wave.T, wave.H, cfg["depth"]
        t0, t1 = self.window(cfg, wave)
        gz = series["gauges.csv"]
        t = np.asarray(gz["t"])
        inw = (t >= t0 - 1e-9) & (t <= t1 + 1e-9)
        out: dict[str, float] = {}
        heights, crests, troughs, periods, h_times = [], [], [], [], []
        lost = 0
        for i in range(N_GAUGES):
            eta = gauge_eta(gz, i, d)
            gone = int(np.isnan(eta[inw]).sum())
            lost += gone
            waves = zero_upcrossing_waves(t[inw], eta[inw]) if not gone else {"H": []}
            if len(waves["H"]) == 0:  # no whole wave, or the gauge lost the surface (NaN)
                out[f"height_err_g{i}"] = out[f"period_err_g{i}"] = float("nan")
                continue
            out[f"height_err_g{i}"] = abs(np.mean(waves["H"]) - H) / H
            out[f"period_err_g{i}"] = abs(np.mean(waves["T"]) - T) / T
            heights.append(waves["H"])
            h_times.append(waves["t"])
            crests.append(waves["crest"])
            troughs.append(waves["trough"])
            periods.append(waves["T"])
        nan = float("nan")
        out["level_lost_fraction"] = lost / max(N_GAUGES * int(inw.sum()), 1)
        out["height_error_rel"] = max((out[f"height_err_g{i}"] for i in range(N_GAUGES)), default=nan)
        out["period_error_rel"] = max((out[f"period_err_g{i}"] for i in range(N_GAUGES)), default=nan)
        if heights:
            allc, allt = np.concatenate(crests), np.concatenate(troughs)
            out["crest_error_rel"] = abs(np.mean(allc) - wave.crest) / abs(wave.crest)
            out["trough_error_rel"] = abs(np.mean(allt) - wave.trough) / abs(wave.trough)
            hh, tt = np.concatenate(heights), np.concatenate(h_times)
            # a slope through the waves of a short window is the beat's phase, not a decay
            # (a 2.2-period window gave 1.6-1.8 against 0.015 over the full run)
            span = min(t1, float(t[inw][-1])) - t0 if inw.any() else 0.0  # the samples' (max_steps)
            if len(hh) >= 3 and np.ptp(tt) > 0 and span >= DECAY_MIN_PERIODS * T * (1.0 - 1e-9):
                slope = np.polyfit(tt, hh, 1)[0]
                out["height_decay_rel"] = -slope * 10.0 * T / H
            else:
                out["height_decay_rel"] = nan
        else:
            out["crest_error_rel"] = out["trough_error_rel"] = out["height_decay_rel"] = nan
        fw = free_waves(t[inw], np.array([gauge_eta(gz, i, d)[inw] for i in range(N_GAUGES)]),
                        wave, d)
        out["free_wave_rel"], out["counter_wave_rel"] = fw["same"], fw["other"]
        # mass: mean level over all gauges in the first and the last period of the run
        lev = np.mean([gauge_eta(gz, i, d) for i in range(N_GAUGES)], axis=0)
        first = t <= t[0] + T
        last = t >= t[-1] - T
        out["mass_error_rel"] = abs(np.nanmean(lev[last]) - np.nanmean(lev[first])) / d \
            if len(t) and t[-1] - t[0] >= 2 * T else nan
        vol = np.asarray(gz["volume"]) if "volume" in gz else np.zeros(0)
        out["volume_error_rel"] = abs(vol[-1] / vol[0] - 1.0) if len(vol) > 1 else nan
        # deep pressure gauge
        fc = model.fluid_cfg
        yg = -0.5 * d
        eos_id = eos_mod.EOS[fc.eos]
        rho_h = eos_mod.hydrostatic_density(-yg, fc.g, eos_id, fc.rho0, fc.c0, fc.gamma)
        p_h, c_tmp = np.zeros(1), np.zeros(1)
        eos_mod.pressure(np.array([float(rho_h)]), p_h, c_tmp, 1, eos_id, fc.rho0, fc.c0, fc.gamma,
                         fc.p0, -math.inf)
        tw = t[inw]
        if len(tw):
            p_th = p_h[0] + wave.dynamic_pressure(model.p_deep_s, yg, tw) * maker_amp(maker, tw)
            dp = np.asarray(gz["p_deep"])[inw] - p_th
            out["p_deep_error_rel"] = _rms(dp) / (fc.rho0 * fc.g * wave.a
                                                                           * math.exp(wave.k * yg))
        else:
            out["p_deep_error_rel"] = nan
        # tracers
        tr = series.get("tracers.csv")
        w_rms, w_eu, drift = [], [], []
        if tr is not None:
            tt = np.asarray(tr["t"])
            inw_t = (tt >= t0 - 1e-9) & (tt <= t1 + 1e-9)
            up = model.up
            for j, label in enumerate(model.tracer_labels):
                # s: the unwrapped position along the heading; z: the height
                s = sum(wave.direction[ax] * unwrap_periodic(np.asarray(tr[f"tr{j}_{c}"]), lp)
                        for ax, (c, lp) in enumerate(zip("xy", model.periods)))
                z = np.asarray(tr[f"tr{j}_{'xyz'[up]}"])
                w = np.asarray(tr[f"tr{j}_w"])
                XL = np.array([maker.lagrangian(label[None, :], ti)[1][0, up] for ti in tt[inw_t]])
                scale = wave.a * wave.sigma
                w_rms.append(_rms(w[inw_t] - XL) / scale)
                ue = wave.w(s[inw_t], z[inw_t], tt[inw_t])
                w_eu.append(_rms(w[inw_t] - ue) / scale)
                Us = float(wave.stokes_drift(label[up]))
                TL = 2.0 * math.pi / (wave.sigma - wave.k * Us)
                U = mean_drift_speed(tt[inw_t], s[inw_t], TL)
                drift.append(abs(U - Us) / Us if Us > 0 else nan)
                out[f"w_rms_tr{j}"] = w_rms[-1]
                out[f"drift_err_tr{j}"] = drift[-1]
        out["w_tracer_rms_rel"] = max(w_rms) if w_rms else nan
        out["w_tracer_rms_euler_rel"] = max(w_eu) if w_eu else nan
        out["drift_error_rel"] = max(drift) if drift else nan
        return out


def eos_hydrostatic_pressure(depth, fc) -> np.ndarray:
    """Gauge pressure [Pa] at ``depth`` [m] below the surface of the solver's still-water
    column (eos.hydrostatic_density, the state the masses are set from), p0 removed."""
    depth = np.atleast_1d(np.asarray(depth, dtype=float))
    eos_id = eos_mod.EOS[fc.eos]
    rho = np.ascontiguousarray(eos_mod.hydrostatic_density(depth, fc.g, eos_id, fc.rho0, fc.c0, fc.gamma))
    p, c = np.empty(rho.size), np.empty(rho.size)
    eos_mod.pressure(rho, p, c, rho.size, eos_id, fc.rho0, fc.c0, fc.gamma, fc.p0, -math.inf)
    return p - fc.p0


def _rms(x) -> float:
    x = np.asarray(x, dtype=float)
    return float(np.sqrt(np.mean(x * x))) if x.size else float("nan")


def free_waves(t: np.ndarray, eta: np.ndarray, wave: StokesWave, depth: float) -> dict[str, float]:
    """The forced wave and the free waves of wave number k in the level gauges g0..g2.

    The gauges stand L/3 apart along the heading, so C(t) = (1/3) sum_g eta_g e^{-2 pi i g/3}
    is the amplitude of e^{i k s} exactly (the 2k wave aliases into it as e^{-2iks}; the mean
    and 3k drop out). The forced wave a cos(k s - sigma t) gives (a/2) e^{-i sigma t}; a free
    wave travelling the same way at sigma_f adds e^{-i sigma_f t}, one travelling the other
    way at sigma_b adds e^{+i sigma_b t}. C is fitted by least squares with these, the bound
    second harmonic's alias (e^{+-2 i sigma t}) and a constant; sigma_f and sigma_b are
    scanned within 0.1 sigma of the layer's sigma_d = sqrt(g k tanh(k d)) (a steep forced wave
    shifts them: benchmarks/waves/README.md section 18), the pair with the smallest residual
    kept. eta: (3, n) elevations at the times t (the window). Returns the amplitudes over a
    (``forced``, ``same``, ``other``: the free ones over the forced one), the two frequencies
    over sigma and the rms residual over a; NaN where the window is shorter than one beat
    2 pi/(sigma - sigma_d)."""
    nan = float("nan")
    out = {"forced": nan, "same": nan, "other": nan, "sigma_f": nan, "sigma_b": nan,
           "residual": nan}
    t = np.asarray(t, dtype=float)
    s = wave.sigma
    r_d = math.sqrt(wave.g * wave.k * math.tanh(wave.k * depth)) / s
    if len(t) < 16 or not np.all(np.isfinite(eta)):
        return out
    span = float(t[-1] - t[0])
    hi = min(r_d + 0.1, 1.0 - 2.0 * math.pi / (s * span))  # resolvable from the forced wave
    if hi < r_d - 0.1 or (1.0 - r_d) * s * span < 2.0 * math.pi:
        return out
    C = (np.asarray(eta) * np.exp(-2j * math.pi * np.arange(3) / 3)[:, None]).mean(axis=0)
    best = None
    for rf in np.linspace(r_d - 0.1, hi, 21):
        for rb in np.linspace(r_d - 0.1, r_d + 0.1, 21):
            A = np.exp(1j * np.outer(t, s * np.array([-1.0, -rf, rb, 2.0, -2.0, 0.0])))
            c = np.linalg.lstsq(A, C, rcond=None)[0]
            res = float(np.linalg.norm(A @ c - C))
            if best is None or res < best[0]:
                best = (res, rf, rb, c)
    res, rf, rb, c = best
    f = abs(c[0])
    out.update(forced=2.0 * f / wave.a, same=abs(c[1]) / f, other=abs(c[2]) / f,
               sigma_f=float(rf), sigma_b=float(rb), residual=2.0 * res / math.sqrt(len(t)) / wave.a)
    return out


def gauge_eta(gz, i: int, depth: float) -> np.ndarray:
    """Surface elevation above SWL at level gauge i (its reading is the distance from its
    base at y = -depth/2, upward)."""
    return np.asarray(gz[f"eta_g{i}"], dtype=float) + GAUGE_BASE * depth


def maker_amp(maker: WaveMaker, t) -> np.ndarray:
    """Amplitude factor r(t) of the wave maker's ramp (1 after the ramp)."""
    return np.array([maker.ramp(float(ti))[0] for ti in np.atleast_1d(t)])


def unwrap_periodic(x: np.ndarray, L: float) -> np.ndarray:
    """Undo the periodic wrapping of a sampled coordinate (jumps of about L between samples)."""
    jumps = np.round(np.diff(x) / L)
    return x - L * np.concatenate([[0.0], np.cumsum(jumps)])


def mean_drift_speed(t: np.ndarray, x: np.ndarray, TL: float) -> float:
    """Mean speed from the mean positions over the first and the last full orbit period TL."""
    if len(t) < 4 or t[-1] - t[0] < 2.0 * TL:
        return float("nan")
    a = t <= t[0] + TL
    b = t >= t[-1] - TL
    xa = np.trapezoid(x[a], t[a]) / (t[a][-1] - t[a][0])
    xb = np.trapezoid(x[b], t[b]) / (t[b][-1] - t[b][0])
    ta = 0.5 * (t[a][0] + t[a][-1])
    tb = 0.5 * (t[b][0] + t[b][-1])
    return float((xb - xa) / (tb - ta))


def zero_upcrossing_waves(t: np.ndarray, eta: np.ndarray) -> dict[str, np.ndarray]:
    """Individual waves between zero up-crossings of eta - mean(eta): height, crest, trough,
    period and mid time. Extremes refined by a parabola through the sample and its neighbours."""
    ok = np.isfinite(eta)
    t, eta = t[ok], eta[ok]
    out = {k: np.zeros(0) for k in ("H", "crest", "trough", "T", "t")}
    if len(t) < 8:
        return out
    e = eta - np.mean(eta)
    idx = np.nonzero((e[:-1] < 0.0) & (e[1:] >= 0.0))[0]
    tc = t[idx] - e[idx] * (t[idx + 1] - t[idx]) / (e[idx + 1] - e[idx])
    Hs, cs, trs, Ts, tm = [], [], [], [], []
    for a, b, ta, tb in zip(idx[:-1], idx[1:], tc[:-1], tc[1:]):
        seg = slice(a + 1, b + 1)
        crest = _peak(eta, a + 1 + int(np.argmax(eta[seg])), +1)
        trough = _peak(eta, a + 1 + int(np.argmin(eta[seg])), -1)
        Hs.append(crest - trough)
        cs.append(crest)
        trs.append(trough)
        Ts.append(tb - ta)
        tm.append(0.5 * (ta + tb))
    return {"H": np.array(Hs), "crest": np.array(cs), "trough": np.array(trs),
            "T": np.array(Ts), "t": np.array(tm)}


def _peak(y, i, sign):
    if 0 < i < len(y) - 1:
        y0, y1, y2 = y[i - 1], y[i], y[i + 1]
        den = y0 - 2.0 * y1 + y2
        if den * sign < 0.0:
            return y1 - 0.125 * (y2 - y0) ** 2 / den
    return y[i]


class StokesModel(FluidModel):
    """FluidModel plus tracer paths (tracers.csv, per tracer: 2D x, y, u, w with y up; 3D x,
    y, z, u, v, w with z up).

    The scene sets: wave, maker, tracer_gids, tracer_labels, n_fluid; ``up`` (the vertical
    axis), ``periods`` (periodic length along x, and y in 3D [m]), ``p_deep_s`` (position of
    the deep pressure gauge along the heading [m])."""

    up = 1
    fluid_cfg = property(lambda self: self.solver.cfg)

    def sample(self):
        out = super().sample()
        out.setdefault("gauges.csv", {})["volume"] = self.solver.fluid_volume()
        out["tracers.csv"] = tracer_record(self.solver.P, self.tracer_gids, self.up)
        return out


def tracer_record(P, gids, up: int) -> dict[str, float]:
    """One row of tracers.csv: position and velocity of the rows with global ids ``gids``
    (2D: x, y, u, w; 3D: x, y, z, u, v, w; ``up`` the vertical axis)."""
    n = P.n_local
    row = np.empty(n, dtype=np.int64)
    row[P.gid[:n]] = np.arange(n)
    rec = {}
    pos, vel = ("x", "y", "z")[: up + 1], ("u", "v", "w")[: up + 1]
    if up == 1:
        vel = ("u", "w")
    for j, gid in enumerate(gids):
        i = row[gid]
        for ax, c in enumerate(pos):
            rec[f"tr{j}_{c}"] = float(P.x[i, ax])
        for ax, c in enumerate(vel):
            rec[f"tr{j}_{c}"] = float(P.v[i, ax])
    return rec


#: the face floor's beams carry no load (every DOF is prescribed): soft and heavy, so that
#: their stable dt (bending of 1 dx long elements) stays well above the fluid's
FLOOR_E, FLOOR_RHO, FLOOR_THICKNESS = 1.0e6, 1.0e4, 0.1


def face_floor_model(cfg, maker: WaveMaker, solver: FluidSolver) -> CoupledModel:
    """The floor as structure faces (``floor = faces``): nodes every dx along y = -d over
    [-L, 2L] at their t = 0 positions, each moved on the undisturbed wave's Lagrangian orbit of
    its label (the same ramp as the wall rows of ``floor = particles``), one-sided faces with
    their normals up, coupled to the water by penalty contact (coupling/contact.py) with
    ``contact_damping`` and, with ``completion``, the fluid kernel filled behind the floor.
    The beams' stiffness and mass play no part (every DOF is prescribed)."""
    tr = make_transport()
    if tr.ranks > 1:
        raise ConfigError("parameter 'floor': value 'faces' runs in one process; allowed under "
                          "mpiexec: 'particles'")
    dx, L, d = cfg["dx"], cfg["L"], cfg["depth"]
    nn = int(round(3.0 * L / dx)) + 1
    X0 = np.zeros((nn, 3))
    X0[:, 0] = -L + dx * np.arange(nn)
    X0[:, 1] = -d
    start, v_start = maker.lagrangian(X0, 0.0)    # developed start: the floor on the wave
    conn = np.column_stack([np.arange(nn - 1), np.arange(1, nn)])
    mesh = StructureMesh(start[:, :2], {"line": conn}, {"floor": np.arange(nn)},
                         {"wet": conn[:, ::-1].copy()})       # (b, a): right-hand normal +y
    s = Structure(mesh, name="floor")
    sec = BeamSection.rectangle(Material(FLOOR_E, 0.3, FLOOR_RHO), 1.0, FLOOR_THICKNESS,
                                plane_strain=True)
    s.add_beams(sec)
    s.fix("floor", "rotations")
    # u(t) of every node, once per time (two DOFs ask), into kept buffers: no per-step arrays
    memo = {"t": None, "X": np.empty_like(X0), "V": np.empty_like(X0), "u": np.empty_like(X0)}

    def u(t, axis):
        if memo["t"] != t:
            maker.lagrangian(X0, t, out=(memo["X"], memo["V"]))
            np.subtract(memo["X"], start, out=memo["u"])
            memo["t"] = t
        return memo["u"][:, axis]
    s.prescribe("floor", "ux", lambda t: u(t, 0), kind="displacement")
    s.prescribe("floor", "uy", lambda t: u(t, 1), kind="displacement")
    s.finalize()
    # the nodes' velocity at t = 0 (the developed start's orbital velocity, 0 with a ramp):
    # Coupled reads it as the faces' first velocity, which the first contact forces (damping,
    # completion) use; the structure's first step sets it from the prescription itself
    s.v.reshape(-1, s.ndn)[:, :2] = v_start[:, :2]
    v_floor = maker.wave.a * maker.wave.sigma * math.exp(-maker.wave.k * d)
    coupled = Coupled(solver, s, "wet", transport=tr,
                      contact=ContactConfig(damping=cfg["contact_damping"], speed=v_floor),
                      subcycle=True)
    if cfg["completion"]:
        coupled.contact.enable_completion(solver.cfg, coupled.F.xn)
        # the contact hook already ran once (Coupled's set-up): redo the first step's
        # accelerations with the completion (as floating-box does)
        P = solver.P
        P.a[:P.n_local] -= coupled.F.a_c[:P.n_local]
        coupled.F.hook(solver)

    def sampler(model):
        S = model.c.fluid_solver
        out = {}
        g = S.sample_gauges()
        if g:
            out["gauges.csv"] = g
        out["tracers.csv"] = tracer_record(S.P, model.tracer_gids, 1)
        return out
    model = CoupledModel(coupled, sampler, n_elements=nn - 1)
    model.up, model.fluid_cfg = 1, solver.cfg
    return model


class Stokes294(StokesScene):
    name = "stokes-294"
    summary = "2D periodic tank, second-order Stokes wave H 16 m, L 294 m, depth 24 m (paper fig. 2)"
    H_default, L_default, depth_default, dx_default, c0_default = 16.0, 294.0, 24.0, 0.5, 80.0
    report_values = (2.0, 1.0, 0.5)  # H/dx = 8, 16, 32
    report_overrides = {"output_dt": 0.0}
    report_variants = REPORT_VARIANTS


class Stokes735(StokesScene):
    name = "stokes-73.5"
    summary = "2D periodic tank, second-order Stokes wave H 4 m, L 73.5 m, depth 6 m (paper fig. 3)"
    report_values = (0.5, 0.25, 0.125)  # H/dx = 8, 16, 32
    report_overrides = {"output_dt": 0.0}
    report_variants = REPORT_VARIANTS


class Stokes735Developed(Stokes735):
    name = "stokes-73.5-developed"
    summary = "stokes-73.5 started on the developed wave field (no ramp), for the report"
    developed_default = True
    report_variants = {"developed": {}}  # its own start only (it ran the ramped one too)


SCENES = [Stokes294(), Stokes735(), Stokes735Developed()]
