"""Diagnostics of the wave scenes behind benchmarks/waves/README.md (small runs, one core).

    PYTHONPATH=. NUMBA_NUM_THREADS=1 python benchmarks/waves/diagnose.py surface dx=0.5 developed=true periods=3
    ... surface ... relax=1        # each label row's mean u relaxed to the Stokes drift (no current)
    ... surface ... linear=1       # the floor at the linear frequency (amplitude_dispersion=false)
    ... free dx=0.5 depth=24 periods=3   # free wave: floor fixed, deep tank (decay, period)
    python benchmarks/waves/diagnose.py layer                        # potential-flow amplifier
    python benchmarks/waves/diagnose.py beat RUN_DIR   # height trend with the free-wave beat removed
    ... modes RUN_DIR [RUN_DIR ...]   # free waves travelling each way (free_wave_rel, counter_wave_rel)
    ... profile dx=0.5 developed=true periods=4 [alpha=...]   # the drift of every label row
    ... profile ... hold=1         # the water's mean u held at the theory's (no floor-fed current)
    ... cell dx=0.5 developed=true periods=5 [from=P] [start options]   # section 19's cell
    ... accel dx=0.5 developed=true [start options]   # the first step's accelerations vs theory
    ... unity dx=0.5 developed=true [t_run=PERIODS] [start options]   # partition of unity by row
    start options (profile, orbit, cell, accel, unity): hold=1 euler_start=1 nudge=PERIODS [fade=F]
    [snap=1] wall_rho=1 t_start=PERIODS fixed_floor=1 settle=PERIODS phase=RAD balance=N
    ellipse=F [ellipse_u=G] ellipse_z=E   # the start's horizontal displacement (F), horizontal
                                   # velocity (G) and vertical displacement (E) scaled
    hold_top=N                     # the top N label rows held on the theory's velocities all run
    ... orbit dx=0.5 developed=true periods=5 [from=1] [along=1]   # first-harmonic orbit of every
                                   # label row (along=1: its variation along the tank)

``profile`` follows every water particle and prints, per label depth, the mean drift over
windows of two periods (mean x over the window's first and last period) against the Stokes
drift U_s(z0), the vertical orbit height against the theory's 2 a e^{k z0}, and how the top
row's drift varies with the label x0 (amplitude of its first harmonic in k x0); beside it the
surface excess that viscous streaming would give (Longuet-Higgins 1953, Phil. Trans. A 245:
the Lagrangian mean shear at a free surface is twice the Stokes drift's, the excess vorticity
2 k U_s(0) diffusing down over sqrt(nu t): excess at the surface 4 k U_s(0) sqrt(nu t / pi)),
with nu = alpha h c0 / 8 (2D Monaghan viscosity).

``beat`` reads a finished stokes run (summary.json, config.json, gauges.csv) and fits the
zero-up-crossing wave heights of the metric window (all gauges) with a line (what
``height_decay_rel`` is) and with a line plus a beat at the free wave of the layer, period
2 pi/(sigma - sigma_d) (fluid/wavemaker.py), and at the beat period that fits best (scanned
over 2-5 T): the decay over 10 periods once the beat is removed, and the beat's amplitude.

``modes`` reads a finished run as ``beat`` does and splits the gauges' signal at the wave
number k into the forced wave, a free wave travelling the same way and one travelling the
other way (the layer's free waves a ramp leaves; their frequencies fitted), relative to the
forced wave.

``surface`` prints per period, at each level gauge: the gauge's height (max - min), the
theory's, the height of the top particle row interpolated at the gauge, the theory's for that
row (its orbit is e^{-k dx/2} smaller); then kinetic and potential energy of the water, the
mean u of all water, the Eulerian mean u in the bands -5 < y < -4 and -3.5 < y < -2.5 (zero
in theory: below the troughs the second-order deep-water wave has no mean current).
"""
from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from cases.scenes import get  # noqa: E402
from cases.scenes.stokes import (eos_hydrostatic_pressure, free_waves, gauge_eta,  # noqa: E402
                                  unwrap_periodic, zero_upcrossing_waves)
from fluid import eos as eos_mod  # noqa: E402
from fluid.particles import Kind  # noqa: E402
from fluid.wavemaker import layer_detuning  # noqa: E402


def relax_drift(model, cfg, tau_periods=0.25):
    """Force hook: relax each label row's mean horizontal velocity to r^2 U_s(z0) over tau."""
    S, P, w, dx, d = model.solver, model.solver.P, model.wave, cfg["dx"], cfg["depth"]
    tau = tau_periods * w.T

    def hook(solver):
        n = P.n_local
        f = np.nonzero(P.kind[:n] == Kind.FLUID)[0]
        rows = np.round((P.x0[f, 1] + d) / dx - 0.5).astype(np.int64)
        nr = rows.max() + 1
        um = np.bincount(rows, weights=P.v[f, 0], minlength=nr) / np.maximum(np.bincount(rows, minlength=nr), 1)
        z0 = -d + (np.arange(nr) + 0.5) * dx
        us = model.maker.ramp(solver.t)[0] ** 2 * w.stokes_drift(z0)
        P.a[f, 0] -= (um - us)[rows] / tau
    S.add_force_hook(hook)


def hold_transport(model, cfg, tau_periods=0.25):
    """Force hook: one uniform horizontal acceleration of all water that relaxes its mean u to
    the depth mean of r^2 U_s(z0) over tau (constant-flux forcing of a periodic channel): takes
    out the floor-fed mean current and nothing else (profile keeps its shape)."""
    S, P, w, dx, d = model.solver, model.solver.P, model.wave, cfg["dx"], cfg["depth"]
    tau = tau_periods * w.T
    z0 = -d + (np.arange(int(round(d / dx))) + 0.5) * dx
    us_mean = float(np.mean(w.stokes_drift(z0)))

    def hook(solver):
        n = P.n_local
        f = P.kind[:n] == Kind.FLUID
        um = np.sum(P.m[:n][f] * P.v[:n][f, 0]) / np.sum(P.m[:n][f])
        P.a[:n][f, 0] -= (um - model.maker.ramp(solver.t)[0] ** 2 * us_mean) / tau
    S.add_force_hook(hook)


def nudge_start(model, t_nudge_periods, tau_periods=0.05, fade_periods=0.0, snap=False):
    """Force hook: over the first ``t_nudge_periods`` every water particle's velocity is relaxed
    to its label's Lagrangian velocity in the theory, over tau (full strength for the first
    half, then fading linearly to zero by the end; with ``fade_periods`` > 0 full strength for
    one period, then falling e-fold every fade_periods until t_nudge_periods): the SPH state
    settles on the wave before it is let go (positions follow the velocities; density from
    the continuity equation). The water is held while g/tau >> sigma, so a linear fade lets
    it go within its last tau sigma (a third, with tau = T/20); the e-fold fade lets go
    gradually. ``snap``: at the release every water particle is put back on its label's
    theory position and velocity (what the nudge has let the positions drift from)."""
    S, P, w = model.solver, model.solver.P, model.wave
    T = w.T
    t_n, tau = t_nudge_periods * T, tau_periods * T
    maker = model.maker

    snapped = []

    def hook(solver):
        if solver.t >= t_n:
            if snap and not snapped:  # once, at the release: back onto the theory's map
                snapped.append(solver.t)
                n = P.n_local
                f = np.nonzero(P.kind[:n] == Kind.FLUID)[0]
                X0 = np.ascontiguousarray(P.x0[f])
                X, V = np.empty_like(X0), np.empty_like(X0)
                maker.evaluate(solver.t, X0, X, V)
                P.x[f], P.v[f] = X, V
            return
        if fade_periods > 0:
            g = 1.0 if solver.t < T else math.exp(-(solver.t - T) / (fade_periods * T))
        else:
            g = 1.0 if solver.t < 0.5 * t_n else 2.0 * (1.0 - solver.t / t_n)
        n = P.n_local
        f = np.nonzero(P.kind[:n] == Kind.FLUID)[0]
        X0 = np.ascontiguousarray(P.x0[f])
        X, V = np.empty_like(X0), np.empty_like(X0)
        maker.evaluate(solver.t, X0, X, V)
        P.a[f] += (g / tau) * (V - P.v[f])
    S.add_force_hook(hook)


def hold_top_rows(model, cfg, rows, tau_periods=0.05):
    """Force hook: for the whole run the water particles of the top ``rows`` label rows have
    their velocities relaxed to their labels' theory velocities over tau (as nudge_start at
    full strength): the rows the surface cuts follow the theory, so whatever their own errors
    would drive is taken out, and the water below moves freely."""
    S, P, w = model.solver, model.solver.P, model.wave
    tau = tau_periods * w.T
    dx = cfg["dx"]
    maker = model.maker

    def hook(solver):
        n = P.n_local
        f = np.nonzero((P.kind[:n] == Kind.FLUID) & (P.x0[:n, 1] > -rows * dx))[0]
        X0 = np.ascontiguousarray(P.x0[f])
        X, V = np.empty_like(X0), np.empty_like(X0)
        maker.evaluate(solver.t, X0, X, V)
        P.a[f] += (V - P.v[f]) / tau
    S.add_force_hook(hook)


def wall_theory_density(model):
    """Force hook: every wall row's density set to the EOS density of the theory's pressure at
    its position (the solver's still-water column plus the wave's dynamic pressure) after each
    momentum stage, instead of the density its continuity equation carries: the floor keeps
    no memory of how the run started."""
    S, P, w = model.solver, model.solver.P, model.wave
    fc = S.cfg
    eos_id = eos_mod.EOS[fc.eos]

    def hook(solver):
        n = P.n_local
        wl = np.nonzero(P.kind[:n] != Kind.FLUID)[0]
        x = P.x[wl]
        p = eos_hydrostatic_pressure(-x[:, 1], fc) + w.dynamic_pressure(x[:, 0], x[:, 1], solver.t)
        P.rho[wl] = eos_mod.density(p + fc.p0, eos_id, fc.rho0, fc.c0, fc.gamma, fc.p0)
    S.add_force_hook(hook)


def restart_developed(model, cfg, t0):
    """Every row (water and walls) put on the developed wave of time t0 (positions, velocities,
    density from the theory's pressure, as fluid.wavemaker.developed_start does at t = 0), the
    solver's clock set to t0 and its rates recomputed: the same start at another moment, with
    the labels' drift U_s(z0) t0 in the lattice."""
    S, P, w = model.solver, model.solver.P, model.wave
    fc = S.cfg
    eos_id = eos_mod.EOS[fc.eos]
    n = P.n_local
    X0 = np.ascontiguousarray(P.x0[:n])
    X, V = np.empty_like(X0), np.empty_like(X0)
    model.maker.evaluate(t0, X0, X, V)
    p = eos_hydrostatic_pressure(-X[:, 1], fc) + w.dynamic_pressure(X[:, 0], X[:, 1], t0)
    P.x[:n], P.v[:n] = X, V
    P.rho[:n] = eos_mod.density(p + fc.p0, eos_id, fc.rho0, fc.c0, fc.gamma, fc.p0)
    S.t = t0
    S._rebuild()
    S.walls.move(P, S.t)
    S._continuity()
    S._momentum()
    S.dt = S._next_dt()


def settled_developed(model, cfg, t_settle_periods=1.0, damp_periods=0.03):
    """The developed start from a settled still tank: every row back at its label at rest
    (hydrostatic density), the floor held, the water run for ``t_settle_periods`` with its
    velocities damped over ``damp_periods`` (the top rows, whose kernels reach past the surface,
    settle by a fraction of a spacing); the settled positions become the water's labels, and
    the developed wave is laid over them (each row's settled density plus the EOS density
    change of the theory's pressure at its wave position against its still-water pressure)."""
    from fluid.hydrostatic import initialise
    S, P, w = model.solver, model.solver.P, model.wave
    fc = S.cfg
    eos_id = eos_mod.EOS[fc.eos]
    dx, T = cfg["dx"], w.T
    n = P.n_local
    motions = dict(S.walls.motions)
    S.walls.motions = {}
    P.x[:n], P.v[:n] = P.x0[:n], 0.0
    initialise(P, dx, fc.up, fc.g, eos_id, fc.rho0, fc.c0, fc.gamma, 2)
    S.t = 0.0
    S._rebuild()
    S._continuity()
    S._momentum()
    S.dt = S._next_dt()
    while S.t < t_settle_periods * T:
        S.step()
        P.v[: P.n_local] *= math.exp(-S.dt / (damp_periods * T))
    n = P.n_local
    f = np.nonzero(P.kind[:n] == Kind.FLUID)[0]
    print(f"settled over {S.t:.2f} s ({S.steps} steps): max |v| {np.abs(P.v[:n]).max():.2e} m/s")
    P.x0[f] = P.x[f]
    rho_s = P.rho[:n].copy()
    X0 = np.ascontiguousarray(P.x0[:n])
    X, V = np.empty_like(X0), np.empty_like(X0)
    model.maker.evaluate(0.0, X0, X, V)

    def rho_of(p):
        return eos_mod.density(p + fc.p0, eos_id, fc.rho0, fc.c0, fc.gamma, fc.p0)
    p_wave = eos_hydrostatic_pressure(-X[:, 1], fc) + w.dynamic_pressure(X[:, 0], X[:, 1], 0.0)
    p_still = eos_hydrostatic_pressure(-X0[:, 1], fc)
    P.x[:n], P.v[:n] = X, V
    P.rho[:n] = rho_s + rho_of(p_wave) - rho_of(p_still)
    S.walls.motions = motions
    S.t = 0.0
    S._rebuild()
    S.walls.move(P, S.t)
    S._continuity()
    S._momentum()
    S.dt = S._next_dt()


def theory_accelerations(model):
    """(f, X0, dV/dt): the water rows, their labels, and their labels' theory accelerations at
    the solver's time (a central difference of the wave maker's velocities)."""
    S, P, w = model.solver, model.solver.P, model.wave
    f = np.nonzero(P.kind[: P.n_local] == Kind.FLUID)[0]
    X0 = np.ascontiguousarray(P.x0[f])
    eps = 1e-4 * w.T
    Xa, Va, Xb, Vb = (np.empty_like(X0) for _ in range(4))
    model.maker.evaluate(S.t + eps, X0, Xa, Va)
    model.maker.evaluate(S.t - eps, X0, Xb, Vb)
    return f, X0, (Va - Vb) / (2 * eps)


def balance_start(model, iterations=30, kappa=0.5):
    """The water's start pressures corrected so that its first accelerations follow the
    theory's: ``iterations`` times, the pressure of every water particle of the top three
    label rows is raised by -kappa rho h (a - dV/dt)_z (its density by that over c^2). A row
    whose kernel reaches past the surface is pushed up by its own pressure (its neighbours lie
    below it), so this cancels the surface rows' vertical errors; an interior row's own
    pressure exerts no net force on it (there the iteration diverges). Prints the rms vertical
    error before and after."""
    S, P = model.solver, model.solver.P
    fc = S.cfg
    eos_id = eos_mod.EOS[fc.eos]
    f, X0, a_th = theory_accelerations(model)
    top = X0[:, 1] > -3.0 * fc.dx
    for it in range(iterations + 1):
        S._continuity()
        S._momentum()
        da = P.a[f, 1] - a_th[:, 1]
        if it in (0, iterations):
            print(f"balance {it}: rms (a - dV/dt)_z of the top 3 rows {np.sqrt(np.mean(da[top] ** 2)):.3f}, "
                  f"the rest {np.sqrt(np.mean(da[~top] ** 2)):.4f} m/s^2")
        if it == iterations:
            break
        p = np.empty(len(f))
        c = np.empty(len(f))
        rho = np.ascontiguousarray(P.rho[f])
        eos_mod.pressure(rho, p, c, len(f), eos_id, fc.rho0, fc.c0, fc.gamma, fc.p0, -math.inf)
        P.rho[f[top]] = (rho - kappa * rho * fc.h * da / (c * c))[top]
    S.dt = S._next_dt()


def surface(periods=3.0, relax=False, linear=False, **vals):
    sc = get("stokes-73.5")
    vals.setdefault("output_dt", "0")
    if linear:
        vals["amplitude_dispersion"] = "false"
    cfg = sc.resolve({k: str(v) for k, v in vals.items()})
    m = sc.build(cfg)
    if relax:
        relax_drift(m, cfg)
    S, P, w = m.solver, m.solver.P, m.wave
    L, dx, d, T = cfg["L"], cfg["dx"], cfg["depth"], m.wave.T
    n = P.n_local
    fl = np.nonzero(P.kind[:n] == Kind.FLUID)[0]
    top = fl[np.abs(P.x0[fl, 1] + 0.5 * dx) < 1e-9]
    gid_top, x0top = P.gid[top].copy(), P.x0[top].copy()
    rec, t_next, t0 = [], 0.0, time.time()
    while S.t < periods * T - 1e-9:
        if S.t >= t_next - 1e-12:
            n = P.n_local
            row = np.empty(n, dtype=np.int64)
            row[P.gid[:n]] = np.arange(n)
            idx = row[gid_top]
            xt, yt = P.x[idx, 0] % L, P.x[idx, 1]
            o = np.argsort(xt)
            xs, ys = np.concatenate([xt[o] - L, xt[o], xt[o] + L]), np.tile(yt[o], 3)
            XL, _ = m.maker.lagrangian(x0top, S.t)
            xl = XL[:, 0] % L
            ol = np.argsort(xl)
            xls, yls = np.concatenate([xl[ol] - L, xl[ol], xl[ol] + L]), np.tile(XL[ol, 1], 3)
            g = S.sample_gauges()
            r = [S.t]
            for i in range(3):
                xg = i * L / 3
                r += [g[f"eta_g{i}"] - 0.5 * d, float(w.eta(xg, S.t)) * m.maker.ramp(S.t)[0],
                      float(np.interp(xg, xs, ys)), float(np.interp(xg, xls, yls))]
            f = P.kind[:n] == Kind.FLUID
            ke = 0.5 * np.sum(P.m[:n][f] * np.sum(P.v[:n][f] ** 2, axis=1))
            pe = np.sum(P.m[:n][f] * 9.81 * P.x[:n][f, 1])
            r += [ke, pe, float(np.mean(P.v[:n][f, 0]))]
            for lo, hi in ((-5.0, -4.0), (-3.5, -2.5)):
                b = f & (P.x[:n, 1] > lo) & (P.x[:n, 1] < hi)
                r.append(float(np.mean(P.v[:n][b, 0])))
            rec.append(r)
            t_next += T / 25
        S.step()
    rec = np.array(rec)
    print(f"wall {time.time() - t0:.1f} s, {P.n_local} particles, T = {T:.4f} s")
    for k in range(int(periods)):
        s = (rec[:, 0] >= k * T - 1e-9) & (rec[:, 0] < (k + 1) * T)
        cells = " | ".join(" ".join(f"{np.ptp(rec[s, 1 + 4 * i + j]):6.3f}" for j in range(4)) for i in range(3))
        print(f"period {k}: gauge/theory/particles/particle-theory {cells}  KE {rec[s, 13].mean():.4g} "
              f"PE {rec[s, 14].mean():.6g} <u> {rec[s, 15].mean():.3f} uE(-4.5) {rec[s, 16].mean():.3f} "
              f"uE(-3) {rec[s, 17].mean():.3f}")
    return rec


def free(periods=3.0, **vals):
    """Free wave: developed start, floor fixed at its labels (a deep tank, e.g. depth = 24)."""
    sc = get("stokes-73.5")
    vals.setdefault("output_dt", "0")
    vals.setdefault("developed", "true")
    cfg = sc.resolve({k: str(v) for k, v in vals.items()})
    m = sc.build(cfg)
    S, P, w, d = m.solver, m.solver.P, m.wave, cfg["depth"]
    n = P.n_local
    wl = np.nonzero(P.kind[:n] != Kind.FLUID)[0]
    S.walls.motions = {}
    P.x[wl], P.v[wl] = P.x0[wl], 0.0
    T, rec, tn, t0 = w.T, [], 0.0, time.time()
    while S.t < periods * T:
        if S.t >= tn:
            g = S.sample_gauges()
            nn = P.n_local
            f = P.kind[:nn] == Kind.FLUID
            ke = 0.5 * np.sum(P.m[:nn][f] * np.sum(P.v[:nn][f] ** 2, axis=1))
            rec.append([S.t] + [g[f"eta_g{i}"] - 0.5 * d for i in range(3)] + [ke])
            tn += T / 50
        S.step()
    rec = np.array(rec)
    print(f"wall {time.time() - t0:.1f} s, {P.n_local} particles")
    for i in range(3):
        wv = zero_upcrossing_waves(rec[:, 0], rec[:, 1 + i])
        print(f"g{i}: T/T_theory " + " ".join(f"{v / T:.4f}" for v in wv["T"]),
              "| H/H0 " + " ".join(f"{v / w.H:.4f}" for v in wv["H"]))
    for j in range(int(periods)):
        s = (rec[:, 0] >= j * T) & (rec[:, 0] < (j + 1) * T)
        print(f"period {j}: KE {rec[s, 4].mean():.5g}")
    return rec


#: start options of ``track`` (command line: name=value; the rest are the scene's settings)
START_OPTIONS = {"hold": False, "euler_start": False, "nudge": 0.0, "fade": 0.0, "snap": False,
                 "wall_rho": False, "t_start": 0.0, "fixed_floor": False, "settle": 0.0,
                 "phase": 0.0, "balance": 0.0, "ellipse": 0.0, "ellipse_u": 0.0,
                 "ellipse_z": 0.0, "hold_top": 0.0}


def unwrap_near(x, ref, L):
    """x shifted by whole periods L to lie within L/2 of ref."""
    return ref + np.mod(x - ref + 0.5 * L, L) - 0.5 * L


def start_options(args: dict) -> dict:
    """Pop the start options out of the command line's name=value pairs (flags: 1 or 0)."""
    out = {}
    for key, default in START_OPTIONS.items():
        if key in args:
            v = args.pop(key)
            out[key] = (v == "1") if isinstance(default, bool) else float(v)
    return out


def build(vals, phase=0.0):
    """stokes-73.5 with the settings ``vals``; ``phase`` [rad] shifts the wave (its crest at
    k x = -phase at t = 0) in the floor, the start and the theory alike."""
    sc = get("stokes-73.5")
    vals = dict(vals)
    vals.setdefault("output_dt", "0")
    cfg = sc.resolve({k: str(v) for k, v in vals.items()})
    if not phase:
        return sc.build(cfg), cfg
    cls = type(sc)
    plain = cls.wave

    def shifted(self, c):
        w = plain(self, c)
        w.phase = phase
        return w
    cls.wave = shifted
    try:
        return sc.build(cfg), cfg
    finally:
        cls.wave = plain


def start(vals, hold=False, euler_start=False, nudge=0.0, fade=0.0, snap=False, wall_rho=False,
          t_start=0.0, fixed_floor=False, settle=0.0, phase=0.0, balance=0.0, ellipse=0.0,
          ellipse_u=0.0, ellipse_z=0.0, hold_top=0.0):
    """The model with its start options (START_OPTIONS; each documented where it is applied)."""
    m, cfg = build(vals, phase)
    if hold_top:
        hold_top_rows(m, cfg, int(hold_top))
    if hold:
        hold_transport(m, cfg)
    if nudge:
        nudge_start(m, nudge, fade_periods=fade, snap=snap)
    if wall_rho:
        wall_theory_density(m)
    S, P, w = m.solver, m.solver.P, m.wave
    if settle:  # the developed start laid over a still tank settled for ``settle`` periods
        settled_developed(m, cfg, settle)
    if fixed_floor:  # a free wave: the floor kept at its labels, as ``free`` does
        wl = np.nonzero(P.kind[: P.n_local] != Kind.FLUID)[0]
        S.walls.motions = {}
        P.x[wl], P.v[wl] = P.x0[wl], 0.0
    if t_start:  # the developed start at t_start periods instead of 0 (the clock starts there)
        restart_developed(m, cfg, t_start * w.T)
    if euler_start:  # the fluid's start velocities from the Eulerian field at its positions
        f = np.nonzero(P.kind[: P.n_local] == Kind.FLUID)[0]
        P.v[f, 0], P.v[f, 1] = w.velocity(P.x[f, 0], P.x[f, 1], 0.0)
    if ellipse or ellipse_u or ellipse_z:  # the water's horizontal displacement (ellipse) and
        # velocity (ellipse_u, default ellipse) and its vertical displacement (ellipse_z) at the
        # start scaled
        f = np.nonzero(P.kind[: P.n_local] == Kind.FLUID)[0]
        ex = ellipse or 1.0
        P.x[f, 0] = np.mod(P.x0[f, 0] + ex * (unwrap_near(P.x[f, 0], P.x0[f, 0], cfg["L"]) - P.x0[f, 0]),
                           cfg["L"])
        P.v[f, 0] *= ellipse_u or ex
        P.x[f, 1] = P.x0[f, 1] + (ellipse_z or 1.0) * (P.x[f, 1] - P.x0[f, 1])
        S._rebuild()
        S._continuity()
        S._momentum()
        S.dt = S._next_dt()
    if balance:  # the start's pressures corrected to the theory's first accelerations
        balance_start(m, int(balance))
    return m, cfg


def track(periods=4.0, opts=None, **vals):
    """Run stokes-73.5 (settings ``vals``, start options ``opts``) for ``periods`` and sample
    every water particle 50 times a period: (t, X, Y, rows, z0, lab, model, cfg), X unwrapped
    across the periodic box, columns in the order of ``lab`` (labels) and ``rows`` (label row,
    0 at the floor)."""
    m, cfg = start(vals, **(opts or {}))
    S, P = m.solver, m.solver.P
    L, dx, d, T = cfg["L"], cfg["dx"], cfg["depth"], m.wave.T
    n = P.n_local
    fl = np.nonzero(P.kind[:n] == Kind.FLUID)[0]
    gids, lab = P.gid[fl].copy(), P.x0[fl].copy()
    rows = np.round((lab[:, 1] + d) / dx - 0.5).astype(np.int64)
    nr = rows.max() + 1
    z0 = -d + (np.arange(nr) + 0.5) * dx
    ts, xs, ys, tn, t0 = [], [], [], S.t, time.time()
    while S.t < periods * T - 1e-9:
        if S.t >= tn - 1e-12:
            nn = P.n_local
            at = np.empty(int(P.gid[:nn].max()) + 1, dtype=np.int64)
            at[P.gid[:nn]] = np.arange(nn)
            idx = at[gids]
            ts.append(S.t)
            xs.append(P.x[idx, 0].copy())
            ys.append(P.x[idx, 1].copy())
            tn += T / 50
        S.step()
    t, X, Y = np.array(ts), np.array(xs), np.array(ys)
    X = np.apply_along_axis(unwrap_periodic, 0, X, L)
    print(f"wall {time.time() - t0:.0f} s, {P.n_local} particles, T = {T:.4f} s")
    return t, X, Y, rows, z0, lab, m, cfg


def profile(periods=4.0, opts=None, **vals):
    t, X, Y, rows, z0, lab, m, cfg = track(periods, opts, **vals)
    S, w = m.solver, m.wave
    dx, T, k = cfg["dx"], w.T, w.k
    nr = rows.max() + 1
    Us = w.stokes_drift(z0)
    fc = S.cfg
    nu = fc.alpha * fc.h * fc.c0 / 8.0
    print(f"nu = alpha h c0/8 = {nu:.3g} m^2/s")
    depths = [q * dx for q in range(0, 4)] + [1.0, 2.0, 4.0]
    picks = sorted({min(nr - 1, max(0, nr - 1 - int(round(z / dx)))) for z in depths}, reverse=True)
    for p0 in range(0, int(periods) - 2):
        a = (t >= p0 * T - 1e-9) & (t < (p0 + 1) * T - 1e-9)
        b = (t >= (p0 + 2) * T - 1e-9) & (t < (p0 + 3) * T - 1e-9)
        win = a | b | ((t >= (p0 + 1) * T - 1e-9) & (t < (p0 + 2) * T - 1e-9))
        cells = []
        for r in picks:
            sel = rows == r
            dr = (X[b][:, sel].mean(0) - X[a][:, sel].mean(0)) / (2 * T)
            hz = np.ptp(Y[win][:, sel], axis=0).mean() / (2 * w.a * math.exp(k * z0[r]))
            cells.append(f"{z0[r]:6.2f}: {dr.mean() / Us[r]:.2f} ({hz:.3f})")
        sel = rows == nr - 1
        dr = (X[b][:, sel].mean(0) - X[a][:, sel].mean(0)) / (2 * T) / Us[nr - 1]
        x0 = lab[sel, 0]
        A = np.column_stack([np.ones_like(x0), np.cos(k * x0), np.sin(k * x0)])
        c = np.linalg.lstsq(A, dr, rcond=None)[0]
        tm = (p0 + 1.5) * T
        lh = 4 * k * math.sqrt(nu * tm / math.pi)
        # all water: mean drift against the depth mean of U_s (the theory's mass transport / d)
        allw = (X[b].mean(0) - X[a].mean(0)).mean() / (2 * T)
        print(f"periods {p0}-{p0 + 2}: drift/U_s (orbit height/theory) at z0 " + " | ".join(cells)
              + f" || top row: x0-harmonic {np.hypot(c[1], c[2]):.2f}; streaming excess {lh:.2f}"
              + f" || all water {allw:.3f} m/s, theory {Us.mean():.3f}")
    return t, X, Y


def orbit(periods=4.0, opts=None, t_from=1.0, along=False, **vals):
    """Per label row, over periods [t_from, periods]: the first harmonic of each particle's
    vertical and horizontal motion (a least-squares fit of a line plus the first and second
    harmonics at the wave frequency, so the drift, the second harmonic and a slow trend do not
    count), its amplitude against the theory's a e^{k z0}; the drift (the fitted line's slope)
    against U_s(z0); and the row's mean height above its label against the theory's
    k a^2 e^{2 k z0} / 2. Unlike profile's peak-to-peak height, particle noise and the free
    wave's beat do not enter the amplitude.

    ``along``: for the top rows and a few below, how each quantity varies along the tank
    instead: mean + first harmonic in k x0 (amplitude @ phase in degrees) of the horizontal
    and vertical amplitudes, of the lag of the vertical motion behind the horizontal one (90
    degrees in theory), of the drift the orbit itself carries (a_x a_y sin(lag), 1 in theory;
    the product of amplitudes relative to the theory's) and of the drift / U_s(z0). A cell of
    mean flow (section 19) moves the orbits' centres without changing their shape: the
    drift's harmonic is then much larger than the orbit drift's."""
    t, X, Y, rows, z0, lab, m, cfg = track(periods, opts, **vals)
    w, dx, k = m.wave, cfg["dx"], m.wave.k
    sig = 2 * math.pi / w.T
    sel = (t >= t_from * w.T - 1e-9) & (t <= periods * w.T + 1e-9)
    tt = t[sel]
    A = np.column_stack([np.ones_like(tt), tt - tt.mean(), np.cos(sig * tt), np.sin(sig * tt),
                         np.cos(2 * sig * tt), np.sin(2 * sig * tt)])
    cy = np.linalg.lstsq(A, Y[sel], rcond=None)[0]
    cx = np.linalg.lstsq(A, X[sel], rcond=None)[0]
    ay, ax = np.hypot(cy[2], cy[3]), np.hypot(cx[2], cx[3])
    Us = w.stokes_drift(z0)
    if along:
        print(f"periods {t_from:g}-{periods:g}: mean + first harmonic in k x0 [amplitude @ degrees]")
        top = rows.max()
        for r in (top, top - 1, top - 2, top - 4, top - 8):
            if r < 0:
                continue
            s_ = rows == r
            x0 = lab[s_, 0]
            th = w.a * math.exp(k * z0[r])
            turn = np.exp(-1j * k * x0)  # each label's own wave phase taken out
            cxx = (cx[2][s_] + 1j * cx[3][s_]) * turn
            cyy = (cy[2][s_] + 1j * cy[3][s_]) * turn
            lag = -np.angle(cyy / cxx)
            M = np.column_stack([np.ones_like(x0), np.cos(k * x0), np.sin(k * x0)])
            out = []
            for name, q in (("a_x", np.abs(cxx) / th), ("a_y", np.abs(cyy) / th),
                            ("lag", np.degrees(lag)), ("orbit drift", np.abs(cxx) * np.abs(cyy)
                                                         * np.sin(lag) / th ** 2),
                            ("drift", cx[1][s_] / Us[r])):
                c = np.linalg.lstsq(M, q, rcond=None)[0]
                out.append(f"{name} {c[0]:.3f} + {np.hypot(c[1], c[2]):.3f} @ "
                           f"{math.degrees(math.atan2(c[2], c[1])):.0f}")
            print(f"z0 {z0[r]:6.2f}: " + " | ".join(out))
        return
    print(f"periods {t_from:g}-{periods:g}: per label row, first-harmonic amplitude / (a e^(k z0)),"
          " drift / U_s(z0), mean height above the label [dx] (theory)")
    print("    z0   vertical  horizontal  product   drift   mean rise")
    for r in range(rows.max(), -1, -1):
        s_ = rows == r
        th = w.a * math.exp(k * z0[r])
        rise = 0.5 * k * w.a ** 2 * math.exp(2 * k * z0[r]) / dx
        print(f"{z0[r]:6.2f}   {ay[s_].mean() / th:.4f}    {ax[s_].mean() / th:.4f}    "
              f"{ay[s_].mean() * ax[s_].mean() / th ** 2:.3f}    {cx[1][s_].mean() / Us[r]:.3f}   "
              f"{(cy[0][s_] - z0[r]).mean() / dx:+.3f} ({rise:+.3f})")


def layer():
    """Forced linear potential flow in -d < z < 0, floor moved on the deep-water orbit: the
    surface height over H when the fluid's restoring is g k (1 + eps) (fluid/wavemaker.py)."""
    k = 2 * math.pi / 73.5
    for d in (6.0, 9.0, 12.0, 18.5):
        E = math.exp(2 * k * d)
        row = []
        for eps in (0.0, 0.029, 0.05, 0.1):
            b = eps / (2 + eps)
            row.append(f"eps {eps:5.3f}: {(1 - b) / (1 - b * E):.4f}")
        print(f"d = {d:5.1f} m (kd = {k * d:.3f}): " + ", ".join(row))


def _finished_run(run_dir):
    """(cfg, wave, metric window (t0, t1), gauge times t, elevations eta (3, n) above the SWL,
    metrics) of a finished stokes run (summary.json, config.json, gauges.csv)."""
    import csv
    import json
    run = Path(run_dir)
    conf = json.loads((run / "config.json").read_text())
    scene = get(conf["scene"])
    cfg = scene.resolve(conf["parameters"])
    wave = scene.wave(cfg)
    with open(run / "gauges.csv") as f:
        rows = list(csv.DictReader(f))
    t = np.array([float(r["t"]) for r in rows])
    eta = np.array([gauge_eta({f"eta_g{i}": [float(r[f"eta_g{i}"]) for r in rows]}, i, cfg["depth"])
                    for i in range(3)])
    metrics = json.loads((run / "summary.json").read_text())["metrics"]
    return cfg, wave, scene.window(cfg, wave), t, eta, metrics


def beat(run_dir):
    cfg, wave, (t0, t1), t, eta, metrics = _finished_run(run_dir)
    T, H, d = wave.T, cfg["H"], cfg["depth"]
    inw = (t >= t0 - 1e-9) & (t <= t1 + 1e-9)
    hh, tt = [], []
    for i in range(3):
        w = zero_upcrossing_waves(t[inw], eta[i][inw])
        hh.append(w["H"])
        tt.append(w["t"])
    hh, tt = np.concatenate(hh), np.concatenate(tt)
    metric = metrics["height_decay_rel"]

    def fit(period):
        cols = [np.ones_like(tt), tt]
        if period:
            om = 2 * math.pi / period
            cols += [np.cos(om * tt), np.sin(om * tt)]
        A = np.vstack(cols).T
        c = np.linalg.lstsq(A, hh, rcond=None)[0]
        amp = math.hypot(c[2], c[3]) / H if period else 0.0
        return -c[1] * 10 * T / H, amp, float(np.std(hh - A @ c)) / H

    p_th = 2 * math.pi / layer_detuning(wave, d)
    scan = [(fit(pb * T), pb) for pb in np.linspace(2.0, 5.0, 61)]
    (dec_b, amp_b, res_b), pb = min(scan, key=lambda x: x[0][2])
    dec0, _, res0 = fit(0.0)
    dec_t, amp_t, res_t = fit(p_th)
    print(f"{run_dir}: window {t0:.1f}-{t1:.1f} s, {len(hh)} waves; height_decay_rel {metric:.4f}")
    print(f"  line only: decay {dec0:.4f} (rms residual {res0:.4f} H)")
    print(f"  + beat at the layer's free wave ({p_th / T:.2f} T): decay {dec_t:.4f}, beat "
          f"amplitude {amp_t:.4f} H (residual {res_t:.4f} H)")
    print(f"  + beat at the best-fitting period ({pb:.2f} T): decay {dec_b:.4f}, amplitude "
          f"{amp_b:.4f} H (residual {res_b:.4f} H)")


def modes(run_dir):
    """The free waves of a finished run over its metric window (cases.scenes.stokes.free_waves,
    the scene's free_wave_rel and counter_wave_rel), with their fitted frequencies and the
    fit's residual."""
    cfg, wave, (t0, t1), t, eta, _ = _finished_run(run_dir)
    inw = (t >= t0 - 1e-9) & (t <= t1 + 1e-9)
    f = free_waves(t[inw], eta[:, inw], wave, cfg["depth"])
    print(f"{run_dir}: window {t0:.1f}-{t1:.1f} s; forced {f['forced']:.4f} a; free wave "
          f"the same way (sigma_f {f['sigma_f']:.3f} sigma) {f['same']:.4f}; the other way "
          f"(sigma_b {f['sigma_b']:.3f} sigma) {f['other']:.4f}; residual {f['residual']:.4f} a")


def cell(periods=5.0, opts=None, w_from=0, **vals):
    """The drift's first harmonic in k x0 of every other label row (the circulation cell of
    section 19): each row's drift over two-period windows (mean x over the window's first and
    last period) fitted with 1, cos k x0, sin k x0; amplitude [m/s] @ phase [degrees]."""
    t, X, Y, rows, z0, lab, m, cfg = track(periods, opts, **vals)
    w = m.wave
    T, k = w.T, w.k
    nr = rows.max() + 1
    for p0 in range(int(w_from), int(periods) - 2):
        a = (t >= p0 * T - 1e-9) & (t < (p0 + 1) * T - 1e-9)
        b = (t >= (p0 + 2) * T - 1e-9) & (t < (p0 + 3) * T - 1e-9)
        if not a.any() or not b.any():
            continue
        out = []
        for r in range(nr - 1, -1, -2):
            sel = rows == r
            dr = (X[b][:, sel].mean(0) - X[a][:, sel].mean(0)) / (2 * T)
            x0 = lab[sel, 0]
            A = np.column_stack([np.ones_like(x0), np.cos(k * x0), np.sin(k * x0)])
            c = np.linalg.lstsq(A, dr, rcond=None)[0]
            out.append(f"{z0[r]:.2f}: {np.hypot(c[1], c[2]):.3f} @ {math.degrees(math.atan2(c[2], c[1])):.0f}")
        print(f"periods {p0}-{p0 + 2}, drift harmonic [m/s] @ phase by z0: " + " | ".join(out))
    print(f"U_s(0) = {float(w.stokes_drift(np.array([0.0]))[0]):.4f} m/s, a sigma = {w.a * w.sigma:.3f} m/s")


def accel(opts=None, **vals):
    """The first step's accelerations against the theory's: a - dV/dt of every water particle
    at the start (V the label's theory velocity, dV/dt by a central difference), per label row
    the mean and the first harmonic in k x0 of each component."""
    m, cfg = start(vals, **(opts or {}))
    S, P, w = m.solver, m.solver.P, m.wave
    d, dx = cfg["depth"], cfg["dx"]
    f, X0, a_th = theory_accelerations(m)
    da = P.a[f] - a_th
    rows = np.round((X0[:, 1] + d) / dx - 0.5).astype(int)
    nr = rows.max() + 1
    print(f"t = {S.t:.3f} s: a - dV/dt [m/s^2] by label row; the theory's |dV/dt| at the top "
          f"{w.a * w.sigma ** 2:.3f}")
    for r in list(range(nr - 1, max(nr - 5, -1), -1)) + list(range(nr - 6, -1, -3)):
        s_ = rows == r
        x0 = X0[s_, 0]
        A = np.column_stack([np.ones_like(x0), np.cos(w.k * x0), np.sin(w.k * x0)])
        out = []
        for comp in (0, 1):
            c = np.linalg.lstsq(A, da[s_, comp], rcond=None)[0]
            out.append(f"{'xz'[comp]}: mean {c[0]:+.3f}, harmonic {np.hypot(c[1], c[2]):.3f} @ "
                       f"{math.degrees(math.atan2(c[2], c[1])):.0f}")
        print(f"z0 {-d + (r + 0.5) * dx:6.2f}: " + " | ".join(out))


def unity(opts=None, t_run=0.0, **vals):
    """The partition of unity sum_j (m_j/rho_j) W_ij (walls included) of every water particle,
    per label row, at the start or after ``t_run`` periods: its mean less one and its first
    harmonic in the wave's phase at the particle, k x - sigma t (at the start k x0 to first
    order), also against k a e^{k z0}, the map's strain; phase 0 is under a crest."""
    from fluid.kernels import w as kernel_w
    m, cfg = start(vals, **(opts or {}))
    S, P, wv = m.solver, m.solver.P, m.wave
    while S.t < t_run * wv.T - 1e-9:
        S.step()
    if t_run:
        S._rebuild()
    n = P.n_local
    st, nbr = S.search.nbr_start, S.search.nbr
    rows_i = np.repeat(np.arange(n), np.diff(st[: n + 1]))
    j = nbr[: len(rows_i)]
    q = np.hypot(P.x[rows_i, 0] - P.x[j, 0], P.x[rows_i, 1] - P.x[j, 1]) / S.h
    wij = np.array([kernel_w(S.kernel_id, float(v), S.s) if v < 2.0 else 0.0 for v in q])
    pu = P.m[:n] / P.rho[:n] * kernel_w(S.kernel_id, 0.0, S.s)
    np.add.at(pu, rows_i, P.m[j] / P.rho[j] * wij)
    f = np.nonzero(P.kind[:n] == Kind.FLUID)[0]
    X0 = P.x0[f]
    th = wv.theta(P.x[f, 0], S.t)
    d, dx = cfg["depth"], cfg["dx"]
    rows = np.round((X0[:, 1] + d) / dx - 0.5).astype(int)
    nr = rows.max() + 1
    print(f"t = {S.t / wv.T:.2f} T")
    for r in list(range(nr - 1, max(nr - 5, -1), -1)) + list(range(nr - 6, -1, -3)):
        s_ = rows == r
        A = np.column_stack([np.ones(s_.sum()), np.cos(th[s_]), np.sin(th[s_])])
        c = np.linalg.lstsq(A, pu[f][s_] - 1.0, rcond=None)[0]
        z0 = -d + (r + 0.5) * dx
        amp = np.hypot(c[1], c[2])
        print(f"z0 {z0:6.2f}: sum V W - 1: mean {c[0]:+.5f}, harmonic {amp:.5f} @ "
              f"{math.degrees(math.atan2(c[2], c[1])):.0f} ({amp / (wv.k * wv.a * math.exp(wv.k * z0)):.3f} k a e^kz0)")


if __name__ == "__main__":
    cmd = sys.argv[1]
    args = dict(a.split("=", 1) for a in sys.argv[2:] if "=" in a)
    if cmd == "layer":
        layer()
    elif cmd == "beat":
        beat(sys.argv[2])
    elif cmd == "modes":
        for run_dir in sys.argv[2:]:
            modes(run_dir)
    elif cmd == "accel":
        accel(start_options(args), **args)
    elif cmd == "unity":
        unity(start_options(args), t_run=float(args.pop("t_run", 0)), **args)
    else:
        per = float(args.pop("periods", 3))
        if cmd == "profile":
            profile(per, start_options(args), **args)
        elif cmd == "cell":
            cell(per, start_options(args), w_from=int(args.pop("from", 0)), **args)
        elif cmd == "orbit":
            orbit(per, start_options(args), t_from=float(args.pop("from", 1)),
                  along=args.pop("along", "0") == "1", **args)
        elif cmd == "surface":
            surface(per, relax=args.pop("relax", "0") == "1", linear=args.pop("linear", "0") == "1", **args)
        else:
            free(per, **args)
