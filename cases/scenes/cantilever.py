"""cantilever: a clamped steel beam under a tip load, explicit FE (structure package).

Sketch (2D, y up):   clamp |=================================o  <- P (up) at the tip
                     x = 0                                 x = L
Run: the tip load P is applied at t = 0 and the beam vibrates freely (undamped) until
t_free; then mass-proportional damping (zeta of critical for mode 1, a damping time window)
settles it on the static deflection.
Reference (validation.md section 4): tip deflection P L^3 / (3 E I);
omega_n = (beta_n L)^2 sqrt(E I / (rho A L^4)), beta L = 1.87510, 4.69409.
Metrics: deflection_error_rel (settled tip; NaN with zeta = 0, or where the run ends before
t_free + 10 / sigma, sigma the slowest decay rate of the damped modes: the tip within about
5e-5 of its rest), freq1_error_rel / freq2_error_rel (FFT of the tip motion during the free
phase; NaN where it holds fewer than 5 periods of the mode: t_free >= 5 periods of mode 1,
0.30 s here), and the same frequencies from
the eigenvalues of K and the lumped M (freq1_eig_error_rel, freq2_eig_error_rel).
Dimensions (chosen): 1 m x 20 mm x 20 mm steel, P = 10 N (tip deflection L/1000: linear).

This module also holds :class:`StructureModel`, the runner adapter of a structure-only
scene (the ring scene uses it too).
"""
from __future__ import annotations

import math

import numpy as np

from structure import BeamSection, Material, Structure, StructureMesh
from structure.analysis import cantilever_omega, cantilever_tip_deflection, record_frequency

from ..scene import ConfigError, Frame, Param, Scene


class StructureModel:
    """cases Model of a structure alone: steps with the stable dt; samples ``gauges``
    (a function of the structure returning {column: value}) into gauges.csv and the energy
    account into energy.csv; one ParaView series 'structure'. ``stops``: times a step must
    land on (t_end, a damping switch): the step before one is shortened to end there (a stable
    dt longer than the run, E = 1 Pa, took one step of 4.75 s to t_end = 1.35 s)."""

    n_particles = 0
    ranks = 1

    def __init__(self, structure: Structure, gauges, n_elements: int, stops=()):
        self.s = structure
        self.gauges = gauges
        self.n_elements = n_elements
        self.dt = structure.stable_dt()
        self.stops = sorted(float(t) for t in stops)

    @property
    def t(self) -> float:
        return self.s.t

    @property
    def steps(self) -> int:
        return self.s.steps

    def step(self) -> None:
        t, dt = self.s.t, self.dt
        for stop in self.stops:
            if stop > t * (1.0 + 1e-12) + 1e-300:
                if t + dt > stop:
                    dt = stop - t
                break
        self.s.advance(dt)

    def sample(self) -> dict[str, dict[str, float]]:
        out = {"gauges.csv": {k: float(v) for k, v in self.gauges(self.s).items()}}
        smp = self.s.sample()
        energy = {k: smp[k] for k in ("kinetic", "internal", "external_work", "damping_work", "energy_balance")
                  if k in smp}
        if energy:
            out["energy.csv"] = energy
        return out

    def frames(self) -> list[Frame]:
        d = self.s.frame_data()
        return [Frame("structure", d["points"], d["point_data"], d["cells"], d["cell_data"])]

    def state(self) -> dict[str, np.ndarray]:
        return self.s.state()

    def load_state(self, state: dict[str, np.ndarray]) -> None:
        self.s.load_state(state)


class CantileverScene(Scene):
    name = "cantilever"
    summary = "clamped beam, tip load: static deflection (damped settling) and first two frequencies (FFT)"
    params = (
        Param("n_elements", 16, "number of beam elements", lo=2, hi=512),
        Param("L", 1.0, "beam length [m]", lo=1e-3, hi=1e4),
        Param("b", 0.02, "section width [m]", lo=1e-5, hi=1e3),
        Param("h", 0.02, "section height in the bending plane [m]", lo=1e-5, hi=1e3),
        Param("E", 210e9, "Young's modulus [Pa]", lo=1.0, hi=1e13),
        Param("nu", 0.3, "Poisson ratio [-]", lo=-0.99, hi=0.49),
        Param("rho", 7850.0, "density [kg/m^3]", lo=1e-3, hi=1e5),
        Param("P", 10.0, "tip load, upward [N]", lo=-1e9, hi=1e9),
        Param("t_free", 1.2, "end of the undamped free vibration [s] (about 20 periods of mode 1)", lo=0.0),
        Param("zeta", 1.0, "damping after t_free, fraction of critical for mode 1 [-]", lo=0.0, hi=10.0),
        Param("safety", 0.9, "time-step safety factor on 2 / omega_max [-]", lo=0.01, hi=1.0),
        Param("t_end", 1.35, "simulated end time [s] (t_free + settling)", lo=0.0),
        Param("output_dt", 0.05, "interval of ParaView frames [s]", lo=0.0),
        Param("sample_dt", 2e-4, "interval of gauge samples [s] (must resolve mode 2)", lo=0.0),
    )
    report_param = "n_elements"
    report_values = (4, 8, 16, 32)
    report_overrides = {"output_dt": 0.0}

    #: periods of a mode its FFT needs (structure.analysis.record_frequency)
    periods = 5.0
    #: the spectral band of each mode about its reference frequency
    bands = ((0.5, 1.5), (0.7, 1.3))

    def check(self, cfg):
        if cfg["P"] == 0.0:
            raise ConfigError("parameter 'P': value 0.0 gives nothing to measure; allowed: a nonzero force in "
                              "[-1e9, 1e9]")
        f2 = self.references(cfg)[1][1] / (2 * math.pi)
        dt_max = 0.5 / (self.bands[1][1] * f2)
        if cfg["sample_dt"] > dt_max:
            raise ConfigError(f"parameter 'sample_dt': value {cfg['sample_dt']!r} s samples mode 2 ({f2:.6g} Hz) "
                              f"below the Nyquist rate of its band; allowed: sample_dt <= {dt_max:.6g} s (0: "
                              f"every step)")

    def _settle(self, cfg) -> float:
        """10 / sigma: sigma the slowest decay rate under the mass damping 2 zeta omega_1 (every
        underdamped mode decays at zeta omega_1; mode 1, overdamped, at omega_1 (zeta -
        sqrt(zeta^2 - 1)))."""
        w1 = self.references(cfg)[1][0]
        z = cfg["zeta"]
        return 10.0 / (w1 * (z - math.sqrt(max(z * z - 1.0, 0.0))))

    def metrics_from(self, cfg):
        """The settled deflection's t_free + 10 / sigma (with zeta > 0); the free window's 5
        periods of mode 1 (where t_free holds them: a shorter free phase gives NaN frequencies
        at any t_end)."""
        need = cfg["t_free"] + self._settle(cfg) if cfg["zeta"] > 0 else 0.0
        T5 = self.periods * 2 * math.pi / self.references(cfg)[1][0]
        return max(need, T5) if cfg["t_free"] >= T5 else need

    def section(self, cfg):
        return BeamSection.rectangle(Material(cfg["E"], cfg["nu"], cfg["rho"]), cfg["b"], cfg["h"])

    def references(self, cfg):
        sec = self.section(cfg)
        E, rho = cfg["E"], cfg["rho"]
        w = [cantilever_omega(k, cfg["L"], E, sec.I, rho, sec.A) for k in (1, 2)]
        return sec, w, cantilever_tip_deflection(cfg["P"], cfg["L"], E, sec.I)

    def build(self, cfg):
        n = cfg["n_elements"]
        sec, w, _ = self.references(cfg)
        s = Structure(StructureMesh.line(n, cfg["L"]), name="cantilever")
        s.add_beams(sec)
        s.fix("start")
        s.add_load("end", [0.0, cfg["P"]])
        if cfg["zeta"] > 0:
            s.add_damping("mass", 2.0 * cfg["zeta"] * w[0], t_start=cfg["t_free"])
        s.finalize(cfg["safety"])
        model = StructureModel(s, lambda st: {"tip_x": st.x[n, 0] - cfg["L"], "tip_y": st.x[n, 1]}, n,
                               stops=(cfg["t_free"], cfg["t_end"]))
        we, _ = s.modes(2)
        model.omega_eig = we
        return model

    def metrics(self, model, series, cfg):
        sec, w, d_ref = self.references(cfg)
        g = series["gauges.csv"]
        t, y = np.asarray(g["t"]), np.asarray(g["tip_y"])
        # the settled deflection needs the damped settling after t_free (1.21 s, 0.01 s of
        # damping, read 0.668)
        # (the run's end, not the last sample, which may fall up to sample_dt before it)
        settled = cfg["zeta"] > 0 and model.t >= (cfg["t_free"] + self._settle(cfg)) * (1.0 - 1e-12)
        out = {"deflection_error_rel": abs(y[-1] / d_ref - 1.0) if settled else math.nan,
               "freq1_eig_error_rel": abs(model.omega_eig[0] / w[0] - 1.0),
               "freq2_eig_error_rel": abs(model.omega_eig[1] / w[1] - 1.0),
               "stable_dt": model.dt}
        free = t <= cfg["t_free"]
        for k, (wk, (lo, hi)) in enumerate(zip(w, self.bands), start=1):
            f = wk / (2 * math.pi)
            fk = record_frequency(t[free], y[free], f, lo, hi, self.periods) if free.sum() else math.nan
            out[f"freq{k}_error_rel"] = abs(fk / f - 1.0)
        return out


SCENES = [CantileverScene()]
