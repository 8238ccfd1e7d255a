"""ring: free in-plane vibration of the thin aluminium ring of the water-entry scene (2D).

Sketch (2D, y up):        .-""-.       outer diameter 306 mm, wall 3 mm (paper, section 4)
                         /      \\      E = 75 GPa, nu = 0.34 (paper), rho = 2700 (chosen)
                        |   R    |     mean radius R = (D - t) / 2 = 151.5 mm
                         \\      /      plane-strain wall (unit depth): E / (1 - nu^2)
                          '-..-'       element size 4.1 mm (paper) -> 232 elements
Run: released with the radial velocity v_r = V (cos 2 theta + cos 3 theta), free and
undamped. The modal coordinates q_n(t) = sum_i u_r,i cos(n theta_i) give the frequencies of
the modes n = 2, 3 by FFT.
Reference (validation.md section 4): omega_n = sqrt(E I / (rho A R^4)) n (n^2 - 1) / sqrt(n^2 + 1).
Metrics: mode2_error_rel, mode3_error_rel (FFT; NaN where the run holds fewer than 5 periods
of the mode), mode2_eig_error_rel, mode3_eig_error_rel
(eigenvalues of K and the lumped M), stable_dt [s] at this element size, element_size [m].
Gauges: vertical diameter change (the water-entry output) and the outer-fibre stress of the
bottom element.
"""
from __future__ import annotations

import math

import numpy as np

from structure import BeamSection, Material, Structure, StructureMesh
from structure.analysis import record_frequency, ring_omega

from ..scene import ConfigError, Param, Scene
from .cantilever import StructureModel


class RingScene(Scene):
    name = "ring"
    summary = "thin aluminium ring of the water-entry scene: in-plane modes n = 2, 3 and the stable dt"
    params = (
        Param("n_elements", 232, "number of beam elements around the ring (232: 4.1 mm, the paper's size)",
              lo=12, hi=4096),
        Param("D", 0.306, "outer diameter [m]", lo=1e-3, hi=100.0),
        Param("wall", 0.003, "wall thickness [m]", lo=1e-5, hi=1.0),
        Param("E", 75e9, "Young's modulus [Pa]", lo=1.0, hi=1e13),
        Param("nu", 0.34, "Poisson ratio [-]", lo=-0.99, hi=0.49),
        Param("rho", 2700.0, "density [kg/m^3]", lo=1e-3, hi=1e5),
        Param("V", 0.01, "amplitude of the initial radial velocity of each mode [m/s]", lo=1e-9, hi=10.0),
        Param("rotary_scale", 1.0, "scale of the lumped rotary inertia [-] (16: dt set by the axial "
              "frequency, 2.4x larger at 4.1 mm, mode errors < 0.1 %)", lo=1.0, hi=1e6),
        Param("safety", 0.9, "time-step safety factor on 2 / omega_max [-]", lo=0.01, hi=1.0),
        Param("t_end", 0.1, "simulated end time [s] (about 9 periods of mode 2)", lo=0.0),
        Param("output_dt", 0.005, "interval of ParaView frames [s]", lo=0.0),
        Param("sample_dt", 5e-5, "interval of gauge samples [s] (must resolve mode 3)", lo=0.0),
    )
    report_param = "n_elements"
    report_values = (58, 116, 232)
    report_overrides = {"output_dt": 0.0}

    #: periods of a mode its FFT needs, and the band about the reference (record_frequency)
    periods = 5.0
    band = (0.7, 1.3)

    def check(self, cfg):
        if cfg["wall"] >= 0.25 * cfg["D"]:
            raise ConfigError(f"parameter 'wall': value {cfg['wall']!r} is not thin against D = {cfg['D']!r}; "
                              f"allowed: wall < D/4 = {0.25 * cfg['D']!r}")
        f3 = self.frequency(3, cfg)
        dt_max = 0.5 / (self.band[1] * f3)
        if cfg["sample_dt"] > dt_max:
            raise ConfigError(f"parameter 'sample_dt': value {cfg['sample_dt']!r} s samples mode 3 ({f3:.6g} Hz) "
                              f"below the Nyquist rate of its band; allowed: sample_dt <= {dt_max:.6g} s (0: "
                              f"every step)")

    def frequency(self, n, cfg) -> float:
        """The reference frequency [Hz] of mode n (module docstring)."""
        R, sec = self.geometry(cfg)
        return ring_omega(n, R, sec.E_eff, sec.I, cfg["rho"], sec.A) / (2 * math.pi)

    def metrics_from(self, cfg):
        """5 periods of mode 2, the slower of the two FFT modes."""
        return self.periods / self.frequency(2, cfg)

    def geometry(self, cfg):
        R = 0.5 * (cfg["D"] - cfg["wall"])
        sec = BeamSection.rectangle(Material(cfg["E"], cfg["nu"], cfg["rho"]), 1.0, cfg["wall"], plane_strain=True,
                                    rotary_scale=cfg["rotary_scale"])
        return R, sec

    def build(self, cfg):
        n = cfg["n_elements"]
        R, sec = self.geometry(cfg)
        s = Structure(StructureMesh.ring(n, R), name="ring")
        g = s.add_beams(sec)
        s.finalize(cfg["safety"])
        theta = np.arctan2(s.X0[:, 1], s.X0[:, 0])
        er = s.X0 / R
        vr = cfg["V"] * (np.cos(2 * theta) + np.cos(3 * theta))
        V = s.v.reshape(-1, 3)
        V[:, 0], V[:, 1] = vr * er[:, 0], vr * er[:, 1]
        V[:, 2] = 0.0
        top = int(s.mesh.node_sets["top"][0])
        c2, c3 = np.cos(2 * theta) * 2.0 / n, np.cos(3 * theta) * 2.0 / n

        def gauges(st):
            ur = ((st.x - st.X0) * er).sum(axis=1)
            return {"q2": float(c2 @ ur), "q3": float(c3 @ ur),
                    "d_vertical": float((st.x[top, 1] - st.x[0, 1]) - (st.X0[top, 1] - st.X0[0, 1])),
                    "stress_bottom": float(g.stress()[0])}

        model = StructureModel(s, gauges, n, stops=(cfg["t_end"],))
        we, _ = s.modes(7)
        model.omega_eig = we
        model.element_size = 2 * R * math.sin(math.pi / n)
        return model

    def metrics(self, model, series, cfg):
        R, sec = self.geometry(cfg)
        w = {k: ring_omega(k, R, sec.E_eff, sec.I, cfg["rho"], sec.A) for k in (2, 3)}
        we = model.omega_eig
        out = {"mode2_eig_error_rel": float(np.max(np.abs(we[3:5] / w[2] - 1.0))),
               "mode3_eig_error_rel": float(np.max(np.abs(we[5:7] / w[3] - 1.0))),
               "stable_dt": model.dt, "element_size": model.element_size}
        g = series["gauges.csv"]
        t = np.asarray(g["t"])
        for k in (2, 3):
            f = w[k] / (2 * math.pi)
            fk = record_frequency(t, g[f"q{k}"], f, *self.band, self.periods)
            out[f"mode{k}_error_rel"] = abs(fk / f - 1.0)
        return out


SCENES = [RingScene()]
