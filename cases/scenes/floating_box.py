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
Metrics: draft_error_rel (mean of the last half of the run, water level measured away from
the box), heave_period_error_rel (mean spacing of the first up-crossings of the heave
about the final draft), coupling_share (wall time share of contact + exchange).
"""
from __future__ import annotations

import math

import numpy as np

from coupling.contact import ContactConfig
from coupling.coupled import Coupled
from coupling.transport import make_transport
from fluid.eos import EOS, hydrostatic_density
from fluid.geometry import box_walls, lattice
from fluid.solver import FluidSolver
from structure import Structure, StructureMesh

from ..fluid_model import fluid_config, fluid_params, new_particles
from ..scene import ConfigError, Frame, Param, Scene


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
    """cases Model of a Coupled run: steps the coupling, samples with ``sampler(model)``."""

    def __init__(self, coupled: Coupled, sampler, n_elements: int = 0):
        self.c = coupled
        self.sampler = sampler
        self.n_elements = n_elements

    t = property(lambda self: self.c.t)
    steps = property(lambda self: self.c.steps)
    dt = property(lambda self: self.c.dt)
    ranks = property(lambda self: self.c.tr.ranks)

    @property
    def n_particles(self):
        return self.c.fluid_solver.P.n_local if self.c.F is not None else 0

    def step(self):
        self.c.step()

    def sample(self):
        if self.c.F is None:
            return {}
        out = self.sampler(self)
        out["coupling.csv"] = {"crossings": float(self.c.contact.crossings),
                               "contacts": float(self.c.contact.stats[0]),
                               "max_penetration_hc": float(self.c.contact.stats[1]),
                               "net_force_error": self.c.net_force_error(),
                               "coupling_share": self.c.coupling_share()}
        return out

    def frames(self):
        if self.c.F is None:
            return []
        S = self.c.fluid_solver
        S.update_pressure()
        P = S.P
        n = P.n_local
        out = [Frame("particles", P.x[:n].copy(), {"velocity": P.v[:n].copy(), "pressure": P.p[:n].copy(),
                                                    "kind": P.kind[:n].astype(np.int32)})]
        out.append(Frame("structure", self.c.interface_positions().copy(),
                         {"force": self.c.F.f_nodes.copy()}, [("line", self.c.faces)]))
        return out

    def state(self):
        if self.c.tr.ranks > 1:
            raise NotImplementedError("restart of a coupled MPI run is not implemented")
        st = {"f_" + k: v for k, v in self.c.fluid_solver.state().items()}
        st.update({"s_" + k: v for k, v in self.c.structure.state().items()})
        return st

    def load_state(self, st):
        raise NotImplementedError("restart of a coupled run is not implemented")

    def last_good_state(self):
        return self.c.fluid_solver.last_good_state() if self.c.F is not None else {}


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
        Param("W", 1.2, "tank width [m]", lo=0.1),
        Param("H", 0.3, "still water depth [m]", lo=0.02),
        Param("B", 0.2, "box beam [m]", lo=0.01),
        Param("Hb", 0.1, "box height [m]", lo=0.01),
        Param("rho_b", 500.0, "box density [kg/m^3]", lo=1.0),
        Param("d0_factor", 0.5, "initial draft / equilibrium draft [-] (rounded to the lattice)", lo=0.0, hi=1.9),
        Param("contact_damping", 0.0, "contact damping zeta [-]", lo=0.0, hi=2.0),
        Param("t_end", 2.0, "simulated end time [s]", lo=0.0),
        Param("output_dt", 0.05, "interval of ParaView frames [s]", lo=0.0),
        Param("sample_dt", 0.005, "interval of samples [s]", lo=0.0),
    ) + fluid_params(dx=0.0125, c0=20.0, alpha=0.02, delta=0.1)
    report_values = (0.025, 0.0125, 0.00625)
    report_overrides = {"output_dt": 0.0}

    def check(self, cfg):
        if cfg["rho_b"] >= 1000.0:
            raise ConfigError(f"parameter 'rho_b': value {cfg['rho_b']!r} sinks the box; allowed: < 1000 kg/m^3")
        if cfg["B"] > 0.8 * cfg["W"]:
            raise ConfigError("parameter 'B': the box must be narrower than 0.8 W")

    def draft(self, cfg):
        return cfg["rho_b"] * cfg["Hb"] / 1000.0

    def build(self, cfg):
        dx, W, H, B, Hb = cfg["dx"], cfg["W"], cfg["H"], cfg["B"], cfg["Hb"]
        fc = fluid_config(cfg, dim=2)
        d = self.draft(cfg)
        d0 = max(round(cfg["d0_factor"] * d / dx), 0) * dx
        xb = 0.5 * (W - B)
        yb = H - d0
        water = lattice((0, 0), (W, H), dx, 2)
        inside = (water[:, 0] > xb) & (water[:, 0] < xb + B) & (water[:, 1] > yb)
        water = water[~inside]
        walls = box_walls((0, 0), (W, H + Hb + 0.1), dx, 2, cfg["layers"])
        P = new_particles(water, walls)
        n = P.n_local
        depth = np.maximum(H - P.x[:n, 1], 0.0)
        P.rho[:n] = hydrostatic_density(depth, fc.g, EOS[fc.eos], fc.rho0, fc.c0, fc.gamma)
        P.m[:n] = P.rho[:n] * dx ** 2
        fc.domain = ((-0.5 * W, -0.5 * H, -1.0), (1.5 * W, 3.0 * H + Hb, 1.0))
        solver = FluidSolver(fc, P)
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
        self._ref = dict(xb=xb, B=B, W=W, dx=dx)

        def sampler(model):
            c = model.c
            xn = c.interface_positions()
            bottom = float(xn[:, 1].min())
            lvl = water_level(c.fluid_solver.P, [(0.1 * W, xb - 0.1 * B), (xb + 1.1 * B, 0.9 * W)], dx)
            return {"gauges.csv": {"bottom": bottom, "level": lvl, "draft": lvl - bottom,
                                   "x_box": float(xn[:, 0].mean())}}
        return CoupledModel(coupled, sampler)

    def metrics(self, model, series, cfg):
        if "gauges.csv" not in series:
            return {}
        g = series["gauges.csv"]
        t, dr = np.asarray(g["t"]), np.asarray(g["draft"])
        d_ref = self.draft(cfg)
        late = t >= 0.5 * t[-1]
        d_mean = float(np.mean(dr[late]))
        out = {"draft": d_mean, "draft_ref": d_ref, "draft_error_rel": abs(d_mean / d_ref - 1.0),
               "coupling_share": float(series["coupling.csv"]["coupling_share"][-1]),
               "crossings": float(series["coupling.csv"]["crossings"][-1])}
        T_ref = 2 * math.pi * math.sqrt((d_ref + math.pi * cfg["B"] / 8) / 9.81)
        out["heave_period_ref"] = T_ref
        # heave: the box bottom about its late mean; crossings both ways are half periods
        yb = np.asarray(g["bottom"])
        y = yb - float(np.mean(yb[late]))
        k = np.nonzero(np.sign(y[:-1]) * np.sign(y[1:]) < 0)[0]
        tc = t[k] - y[k] * (t[k + 1] - t[k]) / (y[k + 1] - y[k])
        tc = tc[np.concatenate([[True], np.diff(tc) > 0.1 * T_ref])] if len(tc) else tc  # drop noise
        if len(tc) >= 3:
            T = float(2.0 * np.mean(np.diff(tc[:5])))
            out["heave_period"] = T
            out["heave_period_error_rel"] = abs(T / T_ref - 1.0)
        else:
            out["heave_period_error_rel"] = math.nan
        return out


SCENES = [FloatingBox()]
