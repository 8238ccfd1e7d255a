"""floating-box: a 2D rigid box floating in a tank (penalty contact, paper section 2.2).

Sketch (2D, y up):   |        +------+         |   y = H (still water level)
                     |~~~~~~~~|  box |~~~~~~~~~|   box B x Hb, density rho_b; released at
                     |        +------+         |   draft d0, it heaves about the draft d
                     |          water          |
                     |_________________________|   y = 0
                     x = 0                   x = W
Reference (validation.md section 2): equilibrium draft d = rho_b Hb / rho0 (Archimedes);
heave natural period T_n = 2 pi sqrt((d + pi B / 8) / g).
The tank walls are boundary particles; the box is a rigid body of the structure whose hull
(face set 'hull', outward normals) is the contact surface. The water starts hydrostatic
below a flat surface at y = H (the box supported at its initial draft d0).

Contact (coupling/contact.py): penalty, thickness dx / 2. Known bias (the strict xfail in
tests/cases/test_coupled_scenes.py): the box floats too deep, 12.5 / 5.9 / 3.9 / 1.6 % at dx =
25 / 12.5 / 6.25 / 3.125 mm (about dx / 4: the 2 % target holds from 16 spacings over the draft,
benchmarks/coupled/README.md). The fluid's kernel is cut off at the hull; on a lattice the first row under the box
feels a push of 0.90 p_i / dx toward the face instead of p_i / dx (at rest at the exact draft:
1.75 g upward, test_floating_box_kernel_truncation_at_rest), so the penalty of that row carries
only 0.9 of the pressure there and the box sinks until it is balanced (on an ideal lattice 11 %
deep at any dx; the run packs the first row more densely, 26 particles over 16 dx, which halves it at
dx = 0.0125). ``completion=true`` fills the kernel behind the hull (virtual points, contact.py):
it balances the box at rest to 1 %, but in the run the box then floats 8-13 % too shallow with
a noisy first row (experimental, off by default).

Roll (measured by a review helper, no code defect found): the upright box's roll is unstable
at these spacings, against hydrostatics (GM = 0.042 m, rho g V GM = 4.1 N m/rad). Released
at its draft (d0_factor 1, no sponge, dx 0.025) its roll stays at round-off for 2.5 s, then
grows by about 4.5 x per 0.25 s and stops at 3-6e-3 rad; kicked at 0.1 rad/s it settles at
0.035 rad (dx 0.0125: 0.011 rad). Held at 0.01 rad after settling, the water's moment on it
restores at first (-0.071 N m, theory -0.042) and turns over within a second (+0.085 to +0.10
N m): the row of particles under the bottom creeps toward the raised side (0.13 dx in 2 s)
and moves the support's centre with it. The rigid body's torque from nodal forces and the
contact's moment are exact (hydrostatic nodal loads on a tilted box give -0.08177 N m at
0.02 rad for -0.08174). Over 8 s the box also sinks on, to a draft of 0.060 m (20 % deep).
The scene's metrics are of the heave; a user of roll should expect a tilt of about
0.035 rad x (dx / 0.025 m)^1.7 and check it at two spacings.

Absorbing ends (chosen): the heave radiates waves (group speed g / (2 omega) ~ 0.56 m/s at
T_n) that a closed tank reflects back onto the box within about one second, and the
symmetric sloshing mode of a 1.2 m tank (T = 0.92 s) is close to T_n: without absorption the
heave never settles and neither the draft nor the period can be read. Fluid particles
within ``sponge`` of the side walls get the damping acceleration of a sponge layer
(Israeli & Orszag 1981, J. Comput. Phys. 41): a_i -= lambda_max xi^2 v_i, xi in [0, 1] the
relative depth into the layer; zero at rest, so it leaves hydrostatics alone.

Measurements: the box bottom y_b(t) (interface nodes), the water level far from the box
(between the sponges and 0.5 B from the box) as the mean over lattice columns of the highest
particle + dx/2 (``level``), draft = level - y_b. The heave y_b(t) is fitted over its first
``fit_periods`` reference periods by a damped oscillator
y_b = y_eq + A exp(-zeta omega_n t) cos(omega_n sqrt(1 - zeta^2) t + phi) (least squares);
the fitted undamped omega_n is compared with T_n (validation.md gives the undamped period).
Metrics: draft_error_rel (draft averaged over the last quarter of the run, when the heave has
decayed), heave_period_error_rel (2 pi / omega_n of the fit), heave_zeta, heave_fit_rms_rel
(rms residual of the fit / initial amplitude), heave_period_crossings (mean spacing of the
zero crossings of y_b - y_eq over the fit window, x 2: the damped period), coupling_share.
The heave metrics are NaN where the heave does not oscillate (fewer than 3 zero crossings in
the window, or the fit's damping at its bound 0.95: a box released at its equilibrium draft).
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
from numba import njit
from structure import Structure, StructureMesh

from ..fluid_model import fluid_config, fluid_params, new_particles, particles_frame
from ..scene import ConfigError, Frame, Param, Scene, check_whole_cells


def box_mesh(x0, y0, B, Hb, ds):
    """Closed counter-clockwise polygon of the box [x0, x0+B] x [y0, y0+Hb], about ds apart;
    face set 'hull' with outward right-hand normals, node set 'all'."""
    nb, nh = max(1, round(B / ds)), max(1, round(Hb / ds))
    pts = []
    for k in range(nb):
        pts.append((x0 + B * k / nb, y0))
    for k in range(nh):
        pts.append((x0 + B, y0 + Hb * k / nh))
    for k in range(nb):
        pts.append((x0 + B - B * k / nb, y0 + Hb))
    for k in range(nh):
        pts.append((x0, y0 + Hb - Hb * k / nh))
    pts = np.array(pts)
    n = len(pts)
    conn = np.column_stack([np.arange(n), (np.arange(n) + 1) % n])
    # counter-clockwise: t along the boundary, (t_y, -t_x) points out
    return StructureMesh(pts, {"line": conn}, {"all": np.arange(n)}, {"hull": conn.copy()})


class CoupledModel:
    """cases Model of a Coupled run: steps the coupling, samples with ``sampler(model)``.

    Under mpiexec the structure moves on its own rank only (``coupled.S`` is None and
    ``coupled.structure`` stays as built on the fluid ranks, where ``sampler`` runs). Each
    sample therefore first takes the structure's values from the structure rank
    (Coupled.structure_values, collective over every rank): ``self.structure_values`` holds
    its 'energies', 'substeps' and the scene's ``structure_sampler(coupled)`` values (a dict of
    floats, evaluated where the structure moves); ``self.energies()`` gives every side's
    energies. The sampler reads the structure only through them (and the interface
    positions, which the fluid receives every window)."""

    @property
    def restartable(self) -> bool:
        """One process only: the runner refuses restart_dt > 0 and --restart under mpiexec."""
        return self.c.tr.ranks == 1

    def __init__(self, coupled: Coupled, sampler, n_elements: int = 0, structure_sampler=None):
        self.c = coupled
        self.sampler = sampler
        self.structure_sampler = structure_sampler
        self.n_elements = n_elements
        self.structure_values: dict = {}

    t = property(lambda self: self.c.t)
    steps = property(lambda self: self.c.steps)
    dt = property(lambda self: self.c.dt)
    ranks = property(lambda self: self.c.tr.ranks)

    @property
    def n_particles(self):
        """Fluid particles over every fluid rank (collective over them)."""
        return self.c.n_particles

    def step(self):
        self.c.step()
        dt = self.c.last_dt  # the step taken (c.dt before the step is an estimate)
        if self.c.F is not None:  # impulse of the nodal contact forces since the last sample
            if not hasattr(self, "_imp"):
                self._imp, self._tw = np.zeros_like(self.c.F.f_nodes), 0.0
            self._imp += dt * self.c.F.f_nodes
            self._tw += dt

    def finalize(self):
        self.c.finalize()

    def mean_force(self):
        """Nodal contact forces (n_if, 3) averaged over time since the last sample (the
        instantaneous force of a stiff penalty contact chatters from step to step); the
        current forces when no step was taken since."""
        tw = getattr(self, "_tw", 0.0)
        return self._imp / tw if tw > 0 else self.c.F.f_nodes.copy()

    def energies(self) -> dict:
        """Coupled.energies of both sides (the structure's from the last sample's values)."""
        return self.c.energies(self.structure_values.get("energies"))

    def sample(self):
        # collective over every rank, the structure rank included (it sends)
        self.structure_values = self.c.structure_values(self.structure_sampler)
        if self.c.F is None:
            return {}
        out = self.sampler(self)
        if hasattr(self, "_imp"):
            self._imp[:] = 0.0
            self._tw = 0.0
        out["coupling.csv"] = {"crossings": float(self.c.contact.crossings),
                               "contacts": float(self.c.contact.stats[0]),
                               "max_penetration_hc": float(self.c.contact.stats[1]),
                               "net_force_error": self.c.net_force_error(),
                               "coupling_share": self.c.coupling_share()}
        return out

    def frames(self):
        if self.c.F is None:
            return []
        self.c.fluid_solver.update_pressure()
        P = self.c.gathered_fluid()  # every fluid rank's particles (collective over them)
        if P is None:
            return []
        out = [particles_frame(P)]   # the fields of the fluid-only scenes (cases/fluid_model.py)
        out.append(Frame("structure", self.c.interface_positions().copy(),
                         {"force": self.c.F.f_nodes.copy()}, [("line", self.c.faces)]))
        return out

    def state(self):
        st = self.c.state()
        if hasattr(self, "_imp"):
            st["model.imp"], st["model.tw"] = self._imp.copy(), np.array(self._tw)
        return st

    def load_state(self, st):
        self.c.load_state(st)
        if "model.imp" in st:
            self._imp, self._tw = np.array(st["model.imp"], copy=True), float(st["model.tw"])

    def last_good_state(self):
        return self.c.fluid_solver.last_good_state() if self.c.F is not None else {}


@njit(cache=True)
def sponge_layer(x, v, kind, n, x_lo, x_hi, length, rate, a):
    """Sponge layers at both ends of the tank (Israeli & Orszag 1981): fluid rows within
    ``length`` of x_lo or x_hi get a_i -= rate xi^2 v_i, xi the relative depth into the
    layer [0, 1]; rate [1/s]."""
    for i in range(n):
        if kind[i] != 0:
            continue
        xi = max((x_lo + length - x[i, 0]) / length, (x[i, 0] - (x_hi - length)) / length)
        if xi <= 0.0:
            continue
        xi = min(xi, 1.0)
        c = rate * xi * xi
        a[i, 0] -= c * v[i, 0]
        a[i, 1] -= c * v[i, 1]


#: the heave fit's largest damping ratio (a fit that reaches it found no oscillation)
ZETA_MAX = 0.95


def fit_heave(t, y, T_ref):
    """Least-squares fit of y = y_eq + A exp(-zeta w t) cos(w sqrt(1 - zeta^2) t + phi) over
    the samples given; returns (w_n, zeta, y_eq, rms residual / |y0 - y_eq|) or None."""
    import warnings

    from scipy.optimize import OptimizeWarning, curve_fit

    def f(t, yeq, A, w, z, ph):
        z = min(max(z, 0.0), ZETA_MAX)
        return yeq + A * np.exp(-z * w * t) * np.cos(w * math.sqrt(1 - z * z) * t + ph)
    w0 = 2 * math.pi / T_ref
    p0 = (float(np.mean(y[len(y) // 2:])), float(y[0] - np.mean(y[len(y) // 2:])), w0, 0.1, 0.0)
    try:
        with warnings.catch_warnings():
            # a covariance that cannot be estimated: the record does not determine the fit
            warnings.simplefilter("error", OptimizeWarning)
            p, _ = curve_fit(f, t, y, p0=p0, maxfev=20000)
    except (RuntimeError, ValueError, OptimizeWarning):
        return None
    yeq, A, w, z, ph = p
    res = float(np.sqrt(np.mean((f(t, *p) - y) ** 2)))
    return abs(float(w)), float(min(max(z, 0.0), ZETA_MAX)), float(yeq), res / max(abs(y[0] - yeq), 1e-300)


def water_level(P, x_ranges, dx):
    """Mean over lattice columns inside x_ranges of (highest fluid particle + dx/2)."""
    n = P.n_local
    f = P.kind[:n] == 0
    x, y = P.x[:n, 0][f], P.x[:n, 1][f]
    tops = []
    for lo, hi in x_ranges:
        sel = (x >= lo) & (x < hi)
        cols = np.floor(x[sel] / dx).astype(int)
        for c in np.unique(cols):
            tops.append(y[sel][cols == c].max() + 0.5 * dx)
    return float(np.mean(tops))


class FloatingBox(Scene):
    name = "floating-box"
    summary = "2D rigid box floating in a tank: draft vs Archimedes, heave period vs added-mass formula"
    params = (
        Param("W", 2.0, "tank width [m]", lo=0.1, hi=1e4),
        Param("sponge", 0.5, "length of the sponge layer at each end of the tank [m]; 0: off", lo=0.0, hi=1e3),
        Param("sponge_rate", 20.0, "damping rate lambda_max at the wall end of a sponge [1/s] (the explicit "
              "kick is stable for lambda_max dt < 2: at most c0 / (cfl h))", lo=0.0, hi=1e6),
        Param("fit_periods", 2.5, "heave fit window, in reference periods T_n [-] (shorter windows bias "
              "the period: 0.134 at 1, 0.046 at 2.5, dx 0.025)", lo=2.0, hi=100.0),
        Param("H", 0.3, "still water depth [m]", lo=0.02, hi=1e4),
        Param("B", 0.2, "box beam [m]", lo=0.01, hi=1e3),
        Param("Hb", 0.1, "box height [m]", lo=0.01, hi=1e3),
        Param("rho_b", 500.0, "box density [kg/m^3]", lo=1.0, hi=1e5),
        Param("d0_factor", 0.5, "initial draft / equilibrium draft [-] (rounded to the lattice)", lo=0.0, hi=1.9),
        Param("contact_damping", 0.0, "contact damping zeta [-]", lo=0.0, hi=2.0),
        Param("completion", False, "fill the fluid kernel behind the hull with virtual points "
              "(coupling/contact.py; experimental: balanced at rest, 8-13 % too shallow in the run)"),
        Param("t_end", 2.5, "simulated end time [s]", lo=0.0),
        Param("output_dt", 0.05, "interval of ParaView frames [s]", lo=0.0),
        Param("sample_dt", 0.005, "interval of samples [s]", lo=0.0),
    ) + fluid_params(dx=0.0125, c0=20.0, alpha=0.02, delta=0.1)
    report_values = (0.025, 0.0125, 0.00625)
    report_overrides = {"output_dt": 0.0}

    def check(self, cfg):
        if cfg["rho_b"] >= 1000.0:
            raise ConfigError(f"parameter 'rho_b': value {cfg['rho_b']!r} sinks the box; allowed: < 1000 kg/m^3")
        check_whole_cells(cfg["dx"], {"W": cfg["W"], "H": cfg["H"]}, min_cells=4)
        # the level is read beside the box, over [sponge, W/2 - B) at each end: two columns at least
        b_max = 0.5 * cfg["W"] - 2.0 * cfg["dx"]
        if cfg["B"] > b_max + 1e-9 * cfg["W"]:
            raise ConfigError(f"parameter 'B': value {cfg['B']!r} m leaves no free surface beside the box in the "
                              f"tank W = {cfg['W']!r} m (the level is read there); allowed: B <= W/2 - 2 dx = "
                              f"{b_max:.6g}")
        if cfg["dx"] > cfg["B"] / 4 or cfg["dx"] > cfg["H"] / 4:
            lim = min(cfg["B"], cfg["H"]) / 4
            raise ConfigError(f"parameter 'dx': value {cfg['dx']!r} is too coarse for the box and the water; "
                              f"allowed: dx <= min(B, H)/4 = {lim!r}")
        # the box must float with water under it over the whole heave: released at d0, it
        # swings (undamped) between the drafts d0 and 2 d - d0 about the equilibrium draft d
        d, d0 = self.draft(cfg), self.initial_draft(cfg)
        deepest = max(d0, 2.0 * d - d0)
        gap = self.floor_gap(cfg)
        if deepest > cfg["H"] - gap:
            f = max(cfg["d0_factor"], 2.0 - cfg["d0_factor"])
            hb_max = (cfg["H"] - gap) * 1000.0 / (cfg["rho_b"] * f)
            raise ConfigError(
                f"parameter 'Hb': value {cfg['Hb']!r} (with rho_b = {cfg['rho_b']!r} kg/m^3, d0_factor = "
                f"{cfg['d0_factor']!r}) gives the draft d = rho_b Hb / 1000 = {d!r} m and a heave down to the "
                f"draft max(d0, 2 d - d0) = {deepest!r} m, which leaves less than max(2 h, H / 10) = "
                f"{gap!r} m of water under the box (H = {cfg['H']!r} m); allowed: Hb <= about "
                f"{hb_max:.4g} m (the deepest draft <= H - {gap!r} m), or a smaller rho_b or a larger H")
        s_max = 0.5 * cfg["W"] - cfg["B"] - 2.0 * cfg["dx"]
        if cfg["sponge"] > s_max + 1e-9 * cfg["W"]:
            raise ConfigError(f"parameter 'sponge': value {cfg['sponge']!r} leaves fewer than two columns of free "
                              f"surface beside the box (the level is read there; at the bound the draft was "
                              f"NaN); allowed: sponge <= W/2 - B - 2 dx = {s_max:.6g}")
        if deepest > cfg["Hb"] * (1.0 + 1e-9):  # (the undamped swing: the real one is less)
            # (the build takes the water above the box's bottom away: a deck under water was a
            # box with a hole in its top, which popped up; review helper)
            f = max(cfg["d0_factor"], 2.0 - cfg["d0_factor"])
            raise ConfigError(
                f"parameter 'rho_b': value {cfg['rho_b']!r} kg/m^3 (Hb = {cfg['Hb']!r} m, d0_factor = "
                f"{cfg['d0_factor']!r}) heaves the box down to the draft max(d0, 2 d - d0) = {deepest:.6g} m, below "
                f"its deck: the deck would go under; allowed: rho_b max(d0_factor, 2 - d0_factor) <= 1000 (here "
                f"rho_b <= about {1000.0 / f:.4g}), or a d0_factor nearer 1")
        rate_max = cfg["c0"] / (cfg["cfl"] * cfg["h_factor"] * cfg["dx"])
        if cfg["sponge_rate"] > rate_max:
            raise ConfigError(f"parameter 'sponge_rate': value {cfg['sponge_rate']!r} 1/s exceeds 1 / dt of the "
                              f"acoustic step (its explicit kick is stable for lambda_max dt < 2; 2e4 1/s stopped "
                              f"as 'unstable'); allowed: sponge_rate <= c0 / (cfl h) = {rate_max:.6g}")

    def draft(self, cfg):
        return cfg["rho_b"] * cfg["Hb"] / 1000.0

    def initial_draft(self, cfg):
        """The draft d0 at the release: d0_factor d rounded to the lattice."""
        return max(round(cfg["d0_factor"] * self.draft(cfg) / cfg["dx"]), 0) * cfg["dx"]

    @staticmethod
    def floor_gap(cfg):
        """The least water depth [m] under the box bottom over the heave (check): one kernel
        support 2 h, and a tenth of the depth."""
        return max(2.0 * cfg["h_factor"] * cfg["dx"], 0.1 * cfg["H"])

    def build(self, cfg):
        dx, W, H, B, Hb = cfg["dx"], cfg["W"], cfg["H"], cfg["B"], cfg["Hb"]
        fc = fluid_config(cfg, dim=2)
        d0 = self.initial_draft(cfg)
        xb = 0.5 * (W - B)
        yb = H - d0
        water = lattice((0, 0), (W, H), dx, 2, fluid=fc)
        inside = (water[:, 0] > xb) & (water[:, 0] < xb + B) & (water[:, 1] > yb)
        water = water[~inside]
        walls = box_walls((0, 0), (W, H + Hb + 0.1), dx, 2, cfg["layers"])
        P = new_particles(water, walls)
        # the water under the box (its faces are not boundary rows) below the open surface
        initialise(P, dx, fc.up, fc.g, EOS[fc.eos], fc.rho0, fc.c0, fc.gamma, 2, surface=H)
        pad = cfg["layers"] * dx   # the wall layers lie outside [0, W] x [0, ...]
        fc.domain = ((-0.5 * W - pad, -0.5 * H - pad, -1.0), (1.5 * W + pad, 3.0 * H + Hb, 1.0))
        solver = FluidSolver(fc, P)
        Ls, rate = cfg["sponge"], cfg["sponge_rate"]
        if Ls > 0 and rate > 0:
            solver.add_force_hook(lambda S: sponge_layer(S.P.x, S.P.v, S.P.kind, S.P.n_local, 0.0, W, Ls,
                                                         rate, S.P.a))
        mesh = box_mesh(xb, yb, B, Hb, dx)
        s = Structure(mesh, name="box")
        mass = cfg["rho_b"] * B * Hb
        nn = mesh.n_nodes
        s.add_point_mass("all", mass / nn)
        s.set_gravity([0.0, -fc.g])
        s.add_rigid_body("all", mass=mass, inertia=mass * (B ** 2 + Hb ** 2) / 12.0,
                         cg=(xb + 0.5 * B, yb + 0.5 * Hb), name="box")
        s.finalize()
        cc = ContactConfig(damping=cfg["contact_damping"])
        coupled = Coupled(solver, s, "hull", transport=make_transport(), contact=cc)
        if cfg["completion"] and coupled.F is not None:
            coupled.contact.enable_completion(fc, coupled.F.xn)
            # the contact hook already ran once (Coupled's set-up): redo the first step's
            # accelerations with the completion (the structure's first force stays without it)
            n = P.n_local
            P.a[:n] -= coupled.F.a_c[:n]
            coupled.F.hook(solver)

        def sampler(model):
            c = model.c
            xn = c.interface_positions()
            bottom = float(xn[:, 1].min())
            P = c.gathered_fluid()  # collective over the fluid ranks; None but on the first
            if P is None:
                return {}
            lvl = water_level(P, [(Ls, xb - 0.5 * B), (xb + 1.5 * B, W - Ls)], dx)
            vol = P.fluid_volume()
            lvl_v = (vol - B * bottom) / (W - B)  # mean level from the fluid volume
            return {"gauges.csv": {"bottom": bottom, "level": lvl, "draft": lvl - bottom,
                                   "level_volume": lvl_v, "draft_volume": lvl_v - bottom,
                                   "x_box": float(xn[:, 0].mean())}}
        return CoupledModel(coupled, sampler)

    def heave_period_ref(self, cfg) -> float:
        """T_n = 2 pi sqrt((d + pi B / 8) / g): the draft's water column plus the added mass
        rho pi B^2 / 8 of a flat-bottomed 2D body (module docstring)."""
        return 2 * math.pi * math.sqrt((self.draft(cfg) + math.pi * cfg["B"] / 8) / 9.81)

    def metrics_from(self, cfg):
        """The heave fit's window, fit_periods reference periods."""
        return cfg["fit_periods"] * self.heave_period_ref(cfg)

    def metrics(self, model, series, cfg):
        if "gauges.csv" not in series:
            return {}
        g = series["gauges.csv"]
        t, dr = np.asarray(g["t"]), np.asarray(g["draft"])
        d_ref = self.draft(cfg)
        late = t >= 0.75 * t[-1]
        d_mean = float(np.mean(dr[late]))
        out = {"draft": d_mean, "draft_ref": d_ref, "draft_error_rel": abs(d_mean / d_ref - 1.0),
               "draft_volume": float(np.mean(np.asarray(g["draft_volume"])[late])),
               "draft_late_std": float(np.std(dr[late])),
               "coupling_share": float(series["coupling.csv"]["coupling_share"][-1]),
               "crossings": float(series["coupling.csv"]["crossings"][-1])}
        T_ref = self.heave_period_ref(cfg)
        out["heave_period_ref"] = T_ref
        yb = np.asarray(g["bottom"])
        win = t <= cfg["fit_periods"] * T_ref
        nan = math.nan
        out.update(heave_period=nan, heave_period_error_rel=nan, heave_zeta=nan, heave_fit_rms_rel=nan,
                   heave_period_crossings=nan)
        if not self.ran_long_enough(model, cfg) or win.sum() < 20:
            return out
        fit = fit_heave(t[win], yb[win], T_ref)
        if fit is None:
            return out
        wn, zeta, yeq, rms = fit
        y = yb[win] - yeq
        tw = t[win]
        k = np.nonzero(np.sign(y[:-1]) * np.sign(y[1:]) < 0)[0]
        tc = tw[k] - y[k] * (tw[k + 1] - tw[k]) / (y[k + 1] - y[k])
        # a heave that does not oscillate (released at its equilibrium draft, it only creeps:
        # 'period' 6.0 s, error 7.4, zeta at the fit's bound; review helper) has no period
        if len(tc) < 3 or zeta >= ZETA_MAX:
            return out
        T = 2 * math.pi / wn
        out.update(heave_period=T, heave_period_error_rel=abs(T / T_ref - 1.0), heave_zeta=zeta,
                   heave_fit_rms_rel=rms, heave_period_crossings=float(2.0 * np.mean(np.diff(tc))))
        return out


SCENES = [FloatingBox()]
