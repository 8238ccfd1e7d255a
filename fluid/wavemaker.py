"""Wave making by moving the floor and the enclosing walls (paper section 3), and the
developed start.

Method (Groenenboom & Cartwright, section 3): the floor and every wall enclosing the domain
are given the Lagrangian displacement of the undisturbed wave at their label position, ramped
from zero to the full amplitude; the fluid then develops the wave through the SPH
interactions. No paddles. Boundaries live in the same Lagrangian frame as the particles, so
the floor drifts with the Stokes drift at its depth (a tank shallower than half a wave length
has a moving floor). Optionally every particle starts on the fully developed field (position,
velocity, density at t = 0) and there is no ramp at all.

Ramp (amplitude factor r(t), half-cosine, r = r' = 0 at t = 0, r = 1, r' = 0 at t >= T_r)::

    r(t)  = (1 - cos(pi t/T_r))/2                      0 <= t < T_r;   1 after
    R2(t) = int_0^t r^2 dt' = T_r/4 [3s/2 - (2/pi) sin(pi s) + sin(2 pi s)/(4 pi)],  s = t/T_r
          = 3 T_r/8 + (t - T_r)                        t >= T_r

The first-order motion scales with r, the second-order terms and the drift with r^2
(:func:`fluid.stokes.lagrangian_fill`); the boundary velocity is the exact time derivative of
the boundary position.

Free wave left by the ramp (why a short ramp beats): with the floor prescribed, the fluid layer
of depth d has its own free waves, sigma_d^2 = g k tanh(k d), detuned from the forced wave by
Delta = sigma - sigma_d (0.313 sigma at k d = 0.513, both paper scenes). Starting from rest, a
ramp leaves a free wave whose amplitude relative to the forced one is, to leading order in r',
|int r'(t) e^{i Delta t} dt| = pi^2 |cos(Delta T_r/2)| / |pi^2 - (Delta T_r)^2| for the
half-cosine ramp: 0.68 for T_r = 2 T at k d = 0.513 (an oscillator model gives 0.83), so the
height beats with period 2 pi/Delta. The first zero, Delta T_r = 3 pi, is the "quiet" ramp
(:func:`quiet_ramp_time`; 4.8 T for the paper scenes, residual 1e-3 in the oscillator model).

Twin ramp (within two periods): two half-cosine ramps of half the amplitude, each over w, the
second delayed by tau = pi/Delta::

    r(t) = [R_w(t) + R_w(t - tau)]/2,   R_w the half-cosine ramp above over w

Whatever the shape of R_w, the free waves the two halves leave are equal and half a beat apart
(Delta tau = pi), so they cancel: to leading order no free wave travelling with the forced
one (:func:`twin_ramp_times`; tau = 1.60 T, w = 0.40 T, 2 T in all at k d = 0.513; 1.55 T and
0.45 T at the third-order frequency of ka = 0.171, StokesWave(amplitude_dispersion)). What is
left is the free wave travelling the other way (the counter-rotating term, detuned by
sigma + sigma_d): 0.08 of the forced wave in the oscillator model, against 0.68-0.83 for one
half-cosine over 2 T. With tau >= w the halves do not overlap and R2 has a closed form.

Why the forced wave is the deep-water wave at all, and how sensitive it is: in potential flow
the layer -d < z < 0 with its floor moved on the deep-water orbit has the unique forced
solution phi = (a sigma/k) e^{kz} sin th (sigma != sigma_d). If the fluid's own surface
restoring differs from g k by a fraction eps (third-order amplitude dispersion eps = (ka)^2,
a mean current U: eps = 2 k U/sigma, a numerical dispersion error), the forced height becomes
(1 - b)/(1 - b e^{2kd}) H, b = eps/(2 + eps): about (1 + 0.9 eps) H at k d = 0.513, (1 + 3.4 eps) H
at k d = 1.03. The layer is a detuned amplifier of any such error (benchmarks/waves/README.md).
"""
from __future__ import annotations

import math

import numpy as np

from .stokes import StokesError, StokesWave, lagrangian_fill

__all__ = ["ramp", "layer_detuning", "quiet_ramp_time", "twin_ramp_range", "twin_ramp_times", "WaveMaker", "developed_start"]


def ramp(t: float, t_ramp: float, delay: float = 0.0) -> tuple[float, float, float]:
    """(r, r', int_0^t r^2 dt') of the half-cosine ramp over t_ramp [s]; t_ramp = 0: no ramp.

    ``delay`` = tau > 0: the twin ramp (module docstring) that ends at t_ramp, its two halves
    over w = t_ramp - tau each; needs tau >= w (halves that do not overlap).
    """
    if delay > 0.0 and t_ramp > 0.0:
        return _twin_ramp(t, t_ramp - delay, delay)
    if t_ramp <= 0.0:
        return 1.0, 0.0, float(t)
    if t >= t_ramp:
        return 1.0, 0.0, 0.375 * t_ramp + (t - t_ramp)
    if t <= 0.0:
        return 0.0, 0.0, 0.0
    s = t / t_ramp
    ps = math.pi * s
    r = 0.5 * (1.0 - math.cos(ps))
    rdot = 0.5 * math.pi / t_ramp * math.sin(ps)
    R2 = 0.25 * t_ramp * (1.5 * s - (2.0 / math.pi) * math.sin(ps) + math.sin(2.0 * ps) / (4.0 * math.pi))
    return r, rdot, R2


def _twin_ramp(t: float, w: float, tau: float) -> tuple[float, float, float]:
    """r = [R_w(t) + R_w(t - tau)]/2 with R2 = int_0^t r^2 piecewise (tau >= w)."""
    if not (w > 0.0 and tau >= w):
        raise ValueError(f"twin ramp: halves of w = {w!r} s delayed by tau = {tau!r} s; allowed: "
                         "0 < w <= tau")
    r1, d1, _ = ramp(t, w)
    r2, d2, _ = ramp(t - tau, w)
    r = 0.5 * (r1 + r2)
    rdot = 0.5 * (d1 + d2)

    def i1(x):  # int_0^x R_w
        x = min(max(x, 0.0), w)
        return 0.5 * (x - (w / math.pi) * math.sin(math.pi * x / w))

    def i2(x):  # int_0^x R_w^2
        return ramp(min(max(x, 0.0), w), w)[2]

    if t <= 0.0:
        R2 = 0.0
    elif t <= w:
        R2 = 0.25 * i2(t)
    elif t <= tau:
        R2 = 0.25 * i2(w) + 0.25 * (t - w)
    else:
        u = min(t - tau, w)
        R2 = 0.25 * (i2(w) + (tau - w) + u + 2.0 * i1(u) + i2(u)) + max(t - tau - w, 0.0)
    return r, rdot, R2


def layer_detuning(wave: StokesWave, tank_depth: float) -> float:
    """Delta = sigma - sigma_d [rad/s], sigma_d = sqrt(g k tanh(k d)): how far the free wave of
    the layer over the moving floor (depth d [m]) lies from the forced wave (module docstring);
    0 when the tank is as deep as the theory's water (round-off of that counts as 0)."""
    sigma_d = math.sqrt(wave.g * wave.k * math.tanh(wave.k * float(tank_depth)))
    delta = wave.sigma - sigma_d
    return delta if delta > 1e-12 * wave.sigma else 0.0


def twin_ramp_range(wave: StokesWave, tank_depth: float) -> tuple[float, float] | None:
    """(shortest, longest) total time [s] of the twin ramp in a tank of depth d [m]: tau + T/4
    (each half at least a quarter period) and 2 tau (no half longer than the delay tau =
    pi/(sigma - sigma_d) between them); None when the layer has no detuned free wave (the
    tank as deep as the theory's water), where any total is one half-cosine."""
    delta = layer_detuning(wave, tank_depth)
    if delta == 0.0:
        return None
    tau = math.pi / delta
    return tau + 0.25 * wave.T, 2.0 * tau


def twin_ramp_times(wave: StokesWave, tank_depth: float, total: float | None = None) -> tuple[float, float]:
    """(t_ramp, tau) of the twin ramp: tau = pi/(sigma - sigma_d) [s], halves over
    w = t_ramp - tau; t_ramp is ``total`` (default 2 T) brought into :func:`twin_ramp_range`
    (the scenes refuse a total outside it). d: tank depth [m]."""
    total = 2.0 * wave.T if total is None else float(total)
    rng = twin_ramp_range(wave, tank_depth)
    if rng is None:
        return total, 0.0
    return min(max(total, rng[0]), rng[1]), 0.5 * rng[1]


def quiet_ramp_time(wave: StokesWave, tank_depth: float) -> float:
    """T_r = 3 pi / (sigma - sigma_d), sigma_d = sqrt(g k tanh(k d)) [s]: the shortest half-cosine
    ramp whose leading-order free wave vanishes (module docstring). d: tank depth [m]."""
    delta = layer_detuning(wave, tank_depth)
    if delta == 0.0:  # the tank is as deep as the theory's water: no detuned free mode
        return 2.0 * wave.T
    return 3.0 * math.pi / delta


class WaveMaker:
    """Prescribed motion of a boundary group (the ``fluid.boundaries.Motion`` protocol).

    Parameters
    ----------
    wave : the undisturbed wave (:class:`fluid.stokes.StokesWave`); 3D heading from its direction.
    dim : 2 (labels (x, y, 0), y up) or 3 ((x, y, z), z up), as in fluid.particles.
    t_ramp : ramp time [s]; None: 2 wave periods (the paper: "typically less than two
        periods"); 0: no ramp (the developed start).
    periodic : [(axis, lo, hi), ...] as FluidConfig.periodic; positions are wrapped into the
        box like the neighbour search wraps fluid particles, and each periodic length must
        hold a whole number of wave lengths along that axis.
    tank_depth : depth of the tank below the still-water level [m]; refused when deeper than
        the wave's water depth (finite-depth theory).
    ramp_delay : 0: half-cosine ramp over t_ramp; tau > 0: the twin ramp ending at t_ramp
        (module docstring; :func:`twin_ramp_times`).
    """

    def __init__(self, wave: StokesWave, dim: int = 2, t_ramp: float | None = None,
                 periodic=(), tank_depth: float | None = None, ramp_delay: float = 0.0):
        if dim not in (2, 3):
            raise ValueError(f"WaveMaker: dim = {dim!r}; allowed: 2 or 3")
        if dim == 2 and abs(wave.direction[1]) > 1e-12:
            raise StokesError(f"WaveMaker: a 2D tank needs the wave heading along x, got direction "
                              f"{tuple(wave.direction)}; allowed: (1, 0) or (-1, 0)")
        self.wave, self.dim = wave, dim
        self.t_ramp = 2.0 * wave.T if t_ramp is None else float(t_ramp)
        if not (self.t_ramp >= 0.0 and math.isfinite(self.t_ramp)):
            raise ValueError(f"WaveMaker: t_ramp = {t_ramp!r} s; allowed: a finite number >= 0")
        self.ramp_delay = float(ramp_delay)
        if self.ramp_delay and not (0.5 * self.t_ramp <= self.ramp_delay < self.t_ramp):
            raise ValueError(f"WaveMaker: ramp_delay = {ramp_delay!r} s with t_ramp = {self.t_ramp!r} s; "
                             "allowed: 0 (half-cosine ramp) or t_ramp/2 <= ramp_delay < t_ramp (twin)")
        if tank_depth is not None:
            wave.check_tank(tank_depth)
        self.wrap_lo = np.zeros(3)
        self.wrap_len = np.zeros(3)
        for axis, lo, hi in periodic:
            axis = int(axis)
            length = float(hi) - float(lo)
            if axis == dim - 1 or not 0 <= axis < dim:
                what = "the vertical" if axis == dim - 1 else f"not an axis of a {dim}D scene"
                raise StokesError(f"WaveMaker: periodic axis {axis} is {what}; allowed: "
                                  f"horizontal axes {list(range(dim - 1))}")
            lam = wave.periodic_length(axis)
            if math.isfinite(lam):
                nw = length / lam
                if abs(nw - round(nw)) > 1e-6 or round(nw) < 1:
                    raise StokesError(
                        f"WaveMaker: periodic length {length:g} m along axis {axis} holds {nw:.6g} "
                        f"wave lengths ({lam:g} m each); allowed: a whole number >= 1")
            self.wrap_lo[axis] = float(lo)
            self.wrap_len[axis] = length
        self._args = (wave.a, wave.k, wave.sigma, wave._q, wave.phase, wave.direction)
        self._no_wrap = np.zeros(3)

    def ramp(self, t: float) -> tuple[float, float, float]:
        return ramp(t, self.t_ramp, self.ramp_delay)

    def evaluate(self, t: float, x0: np.ndarray, x_out: np.ndarray, v_out: np.ndarray) -> None:
        """Positions and velocities at time t of the particles with labels x0 (n, 3) (no allocation)."""
        r, rdot, R2 = ramp(t, self.t_ramp, self.ramp_delay)
        a, k, sigma, q, phase, d = self._args
        lagrangian_fill(x0, self.dim, a, k, sigma, q, phase, d, float(t), r, rdot, R2,
                        self.wrap_lo, self.wrap_len, x_out, v_out)

    def lagrangian(self, x0: np.ndarray, t: float, wrap: bool = False, out=None):
        """(X, V): the ramped undisturbed motion of labels x0 (n, 3) at time t (the reference a
        tracer is compared with), unwrapped unless ``wrap``; new arrays, or written into
        ``out`` = (X, V) (a C-contiguous x0 and out: no allocation, for per-step callers)."""
        x0 = np.ascontiguousarray(np.atleast_2d(np.asarray(x0, dtype=float)))
        X, V = (np.empty_like(x0), np.empty_like(x0)) if out is None else out
        r, rdot, R2 = ramp(t, self.t_ramp, self.ramp_delay)
        a, k, sigma, q, phase, d = self._args
        zero = self._no_wrap[: x0.shape[1]]
        lagrangian_fill(x0, self.dim, a, k, sigma, q, phase, d, float(t), r, rdot, R2,
                        self.wrap_lo[: x0.shape[1]] if wrap else zero,
                        self.wrap_len[: x0.shape[1]] if wrap else zero, X, V)
        return X, V


def developed_start(P, wave: StokesWave, dim: int, density_of_p, rows=None, periodic=(),
                    p_hydro=None) -> None:
    """Put rows of P on the fully developed wave at t = 0 (paper section 3, last option).

    From each row's label x0: position x0 + (xi, zeta), velocity the Lagrangian velocity, and
    density rho = density_of_p(p) with p the second-order pressure at the new position (gauge
    pressure, 0 at the surface; the solver's inverse EOS). Masses are left as they are (set
    them from the still-water state first: the label map preserves area to second order).
    ``rows``: which local rows (default: all, walls included so that the first step starts
    consistent); ``periodic`` wraps like the neighbour search.

    ``p_hydro(depth)``: the still-water gauge pressure at ``depth`` below the SWL [Pa]; the
    start uses p = p_hydro(-z) + (rho_b / wave.rho) (wave.dynamic_pressure), so that with the
    hydrostatic pressure of the solver's own EOS column (the one the masses were set from,
    fluid.hydrostatic) a particle keeps its still-water density to O(ka)^2 and the column
    neither expands nor contracts at t = 0. Default rho g depth (incompressible): with the
    Tait EOS that is short of the EOS column by rho0 g d (g d / 2 c0^2) at depth d (0.9 kPa
    at the floor of stokes-73.5, c0 = 40 m/s; 40 kPa in a 37 m tank).

    rho_b = (dp_hydro/d depth) / g is the column's density at the particle's depth: in a
    barotropic fluid the linear pressure perturbation is -rho_b phi_t (Bernoulli with the
    enthalpy, dh = dp/rho), and with it the dynamic pressure cancels the hydrostatic change
    of a particle lifted by zeta to first order, as in the incompressible theory. With
    wave.rho instead, a particle kept a first-order pressure error (rho_b/rho - 1) rho g zeta
    (the column is (g d/c0^2) denser at depth d: 3.7 % at the floor of stokes-73.5), and the
    first step's accelerations below the surface rows differed from the theory's by 5-6 %
    (0.05-0.07 m/s^2 at 2-5 m depth, stokes-73.5 at dx 0.5; 0.007-0.011 m/s^2 with rho_b).
    """
    n = P.n_local
    rows = np.arange(n) if rows is None else np.asarray(rows)
    wm = WaveMaker(wave, dim=dim, t_ramp=0.0, periodic=periodic)
    X0 = np.ascontiguousarray(P.x0[rows])
    X = np.empty_like(X0)
    V = np.empty_like(X0)
    wm.evaluate(0.0, X0, X, V)
    up = dim - 1
    if dim == 3:
        s = wave.s_of(X[:, 0], X[:, 1])
    else:
        s = X[:, 0] * wave.direction[0]
    z = X[:, up]
    if p_hydro is None:
        p = wave.pressure(s, z, 0.0) - wave.p_atm
    else:
        dd = 1e-3  # [m]: p_hydro is smooth; the central difference is good to ~1e-8
        rho_b = (np.asarray(p_hydro(-z + dd), dtype=float)
                 - np.asarray(p_hydro(-z - dd), dtype=float)) / (2.0 * dd * wave.g)
        p = np.asarray(p_hydro(-z), dtype=float) + rho_b / wave.rho * wave.dynamic_pressure(s, z, 0.0)
    P.x[rows] = X
    P.v[rows] = V
    P.rho[rows] = density_of_p(p)
