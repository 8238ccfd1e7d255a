"""Second-order Stokes waves: Eulerian field, pressure, Lagrangian orbits with Stokes drift.

One module used by the wave maker (boundary motion), the developed initial state and the
scene metrics. Units SI; z upward from the still-water level (SWL); the wave travels along the
horizontal unit vector ``direction`` (2D scenes: ``(1, 0)``, i.e. along +x).

Sources: Dean & Dalrymple (1991), "Water Wave Mechanics for Engineers and Scientists",
ch. 11 (second-order Stokes theory, eqs. 11.38-11.44 in their notation with H = 2a);
Sorensen, "Basic Coastal Engineering", eqs. 3.6-3.8; the project's
``shared/reference/validation.md`` section 1 (the formulas below, with worked numbers).

Notation: a = H/2, k = 2 pi/L, sigma = 2 pi/T, theta = k s - sigma t + phase, s = x . direction,
h the water depth of the theory (``deep=True``: h -> infinity).

Dispersion (unchanged at second order)::

    sigma^2 = g k tanh(kh)                                   (D&D 11.9 / validation 1)

Eulerian field::

    eta = a cos th + (k a^2/4) (3 - tanh^2 kh)/tanh^3 kh cos 2th
    u   = a sigma cosh k(h+z)/sinh kh cos th + (3/4) a^2 sigma k cosh 2k(h+z)/sinh^4 kh cos 2th
    w   = a sigma sinh k(h+z)/sinh kh sin th + (3/4) a^2 sigma k sinh 2k(h+z)/sinh^4 kh sin 2th
    phi = (a sigma/k) cosh k(h+z)/sinh kh sin th + (3/8) a^2 sigma cosh 2k(h+z)/sinh^4 kh sin 2th
          (u = d phi/dx, w = d phi/dz)

Pressure (D&D 11.44 with H = 2a, using g k tanh kh = sigma^2)::

    p = p_atm - rho g z + rho g a cosh k(h+z)/cosh kh cos th
        + (3/4) rho sigma^2 a^2 [cosh 2k(h+z)/sinh^4 kh - 1/(3 sinh^2 kh)] cos 2th
        - (1/4) rho sigma^2 a^2 [cosh 2k(h+z) - 1]/sinh^2 kh

Deep-water limits (kh -> inf): eta = a cos th + (k a^2/2) cos 2th, u = a sigma e^{kz} cos th,
w = a sigma e^{kz} sin th, p = p_atm - rho g z + rho g a e^{kz} cos th - (1/2) rho sigma^2 a^2 e^{2kz}.

Lagrangian motion of the particle with label (still-water) position (s0, z0)::

    U_s(z0) = a^2 sigma k cosh 2k(h+z0) / (2 sinh^2 kh)                  (Stokes drift)
    th_L    = k (s0 + U_s t) - sigma t + phase     (orbit phase, Doppler-shifted by the drift)
    xi      = -a cosh k(h+z0)/sinh kh sin th_L
              + (k a^2/(4 sinh^2 kh)) [1 - (3/2) cosh 2k(h+z0)/sinh^2 kh] sin 2th_L + U_s t
    zeta    = a sinh k(h+z0)/sinh kh cos th_L
              + (3/8) k a^2 sinh 2k(h+z0)/sinh^4 kh cos 2th_L + zbar(z0)
    zbar    = k a^2 sinh 2k(h+z0) / (4 sinh^2 kh)                      (mean-level rise)

Two points beyond validation.md's table, both needed for a run longer than one period and
both checked in ``tests/fluid/test_stokes.py``:

* The orbit phase uses th_L = k(s0 + U_s t) - sigma t rather than k s0 - sigma t: a drifting
  particle meets the wave at the Lagrangian frequency sigma - k U_s (Longuet-Higgins 1986,
  J. Fluid Mech. 173; Clamond 2007, J. Fluid Mech. 589). Without it the orbit slips against
  the Eulerian wave by k U_s t, a secular error of (ka)^2 sigma t (1.8 rad after 10 periods
  at ka = 0.17).
* The label z0 is the particle's still-water height, so the map (s0, z0) -> (s0+xi, z0+zeta)
  must preserve area (incompressible flow, equal particle masses). To second order that needs
  the mean-level rise zbar(z0), with zbar(-h) = 0 (floor stays on its mean level) and
  zbar(0) = (k a^2/2) coth kh (validation.md: "surface particles have a Lagrangian mean level
  (k a^2/2) coth kh above SWL"). Deep water: zbar = (k a^2/2) e^{2 k z0}.

Option ``amplitude_dispersion`` (deep water): sigma = sqrt(g k)(1 + (ka)^2/2), Stokes' third-order
frequency, with the second-order fields above (the wave makers use it; see StokesWave).

Validity (validation.md section 1): Miche breaking limit H/L <= 0.142 tanh kh; no secondary
crest in the second-order profile while H/L <= sinh^3 kh / (pi cosh kh (2 + cosh 2kh)).

All hyperbolic ratios are evaluated in exponential form, stable for any kh.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["StokesWave", "StokesError", "lagrangian_fill", "orbit_coef", "solve_dispersion", "MICHE"]

#: Miche breaking-limit constant: H/L <= MICHE tanh(kh)
MICHE = 0.142


class StokesError(ValueError):
    """Wave parameters outside the range where second-order Stokes theory is used."""


def _positive(name: str, value, allowed: str = "a finite number > 0") -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise StokesError(f"StokesWave: {name} = {value!r} is not a number; allowed: {allowed}") from None
    if not math.isfinite(v) or v <= 0.0:
        raise StokesError(f"StokesWave: {name} = {v!r}; allowed: {allowed}")
    return v


def solve_dispersion(sigma: float, depth: float, g: float = 9.81) -> float:
    """Wave number k from sigma^2 = g k tanh(k h) (Newton from the Eckart/Fenton start).

    ``depth = inf`` gives the deep-water k = sigma^2/g. Converges to 1e-14 relative.
    """
    k_deep = sigma * sigma / g
    if not math.isfinite(depth):
        return k_deep
    # start: Fenton & McKee (1990) explicit approximation
    x0 = k_deep * depth
    # (the shallow-water limit kh = sqrt(x0) where the formula's tanh would underflow: a period
    # of 1e300 s divided by zero)
    kh = x0 / math.tanh(x0 ** 0.75) ** (2.0 / 3.0) if x0 > 1e-12 else math.sqrt(x0)
    for _ in range(60):
        t = math.tanh(kh)
        f = kh * t - x0
        df = t + kh * (1.0 - t * t)
        step = f / df
        kh -= step
        if abs(step) < 1e-15 * kh:
            break
    return kh / depth


class StokesWave:
    """A regular second-order Stokes wave (finite depth, or deep water with ``deep=True``).

    Parameters
    ----------
    H : wave height [m] (crest to trough of the first-order wave, a = H/2).
    L, T : wave length [m] or period [s]; give exactly one.
    depth : water depth h of the theory [m] (> 0); ignored by the formulas when ``deep``,
        but kept as the nominal tank depth if given.
    g : gravity [m/s^2]. rho : density [kg/m^3] (pressure only). p_atm : pressure at the
        surface [Pa] (gauge: 0).
    direction : horizontal heading (2 components, x and y); normalised. 2D scenes use (1, 0).
    deep : use the deep-water (kh -> inf) formulas (the paper's choice, section 3).
    phase : phase offset [rad]; theta = k s - sigma t + phase (0: crest at s = 0, t = 0).
    check_crest : refuse a finite-depth wave whose second-order profile has a secondary crest.
    amplitude_dispersion : deep water only: use Stokes' third-order frequency
        sigma = sqrt(g k) (1 + (ka)^2/2) (Stokes 1847; Dean & Dalrymple ch. 11) instead of the
        linear one that second order keeps. The fields are unchanged otherwise. Why a wave
        maker wants it: a floor moved at the linear frequency drives the layer 1.5 % below
        the frequency of the wave of height H it is meant to make, and a layer of depth d
        amplifies such a detuning (fluid/wavemaker.py): +2.6 % height at k d = 0.513, ka = 0.17.

    Raises :class:`StokesError` for a non-positive or non-finite H, L, T, depth or g, for
    H/L beyond the Miche limit 0.142 tanh kh, and (``check_crest``) for a secondary crest.
    """

    def __init__(self, H, L=None, T=None, depth=None, g=9.81, rho=1000.0, direction=(1.0, 0.0),
                 deep=False, phase=0.0, p_atm=0.0, check_crest=True, amplitude_dispersion=False):
        self.H = _positive("H (wave height) [m]", H)
        self.g = _positive("g [m/s^2]", g)
        self.rho = _positive("rho [kg/m^3]", rho)
        self.p_atm = float(p_atm)
        self.phase = float(phase)
        for name, v in (("p_atm", self.p_atm), ("phase", self.phase)):
            if not math.isfinite(v):
                raise StokesError(f"StokesWave: {name} = {v!r}; allowed: a finite number")
        self.deep = bool(deep)
        if (L is None) == (T is None):
            raise StokesError("StokesWave: give exactly one of L (wave length) and T (period); "
                              f"got L = {L!r}, T = {T!r}")
        if depth is None:
            if not self.deep:
                raise StokesError("StokesWave: depth = None needs deep = True; "
                                  "allowed: a finite depth > 0 [m], or deep = True")
            self.depth = math.inf
        else:
            self.depth = _positive("depth [m]", depth)
        h_theory = math.inf if self.deep else self.depth
        self.amplitude_dispersion = bool(amplitude_dispersion)
        if self.amplitude_dispersion and not self.deep:
            raise StokesError("StokesWave: amplitude_dispersion (the third-order frequency "
                              "sigma = sqrt(g k) (1 + (ka)^2/2)) is implemented for deep = True "
                              "only; allowed: deep = True, or amplitude_dispersion = False")
        a = 0.5 * self.H
        if L is not None:
            self.L = _positive("L (wave length) [m]", L)
            self.k = 2.0 * math.pi / self.L
            kh = self.k * h_theory
            self.sigma = math.sqrt(self.g * self.k * (1.0 if self.deep else math.tanh(kh)))
            if self.amplitude_dispersion:
                self.sigma *= 1.0 + 0.5 * (self.k * a) ** 2
            self.T = 2.0 * math.pi / self.sigma
        else:
            self.T = _positive("T (period) [s]", T)
            if not self.T < 1e6:  # sigma^2 / g underflows on the way (T = 1e300: a division by 0)
                raise StokesError(f"StokesWave: T (period) = {self.T!r} s; allowed: 0 < T < 1e6 s")
            self.sigma = 2.0 * math.pi / self.T
            self.k = solve_dispersion(self.sigma, h_theory, self.g)
            if self.amplitude_dispersion:  # sigma = sqrt(g k)(1 + (ka)^2/2): fixed point in k
                for _ in range(100):
                    k_new = (self.sigma / (1.0 + 0.5 * (self.k * a) ** 2)) ** 2 / self.g
                    done = abs(k_new - self.k) < 1e-15 * k_new
                    self.k = k_new
                    if done:
                        break
            self.L = 2.0 * math.pi / self.k
        d = np.asarray(direction, dtype=float).reshape(-1)
        if d.shape != (2,) or not np.all(np.isfinite(d)) or np.hypot(*d) == 0.0:
            raise StokesError(f"StokesWave: direction = {tuple(direction)!r}; allowed: a non-zero "
                              "horizontal 2-vector (x, y)")
        self.direction = d / np.hypot(*d)
        self.a = 0.5 * self.H
        self.c = self.sigma / self.k
        self.kh = math.inf if self.deep else self.k * self.depth
        self.tanh_kh = 1.0 if self.deep else math.tanh(self.kh)
        # q = e^{-2kh} (0 in deep water): every hyperbolic ratio below is written with it
        self._q = 0.0 if self.deep else math.exp(-2.0 * self.kh)
        steep = self.H / self.L
        limit = MICHE * self.tanh_kh
        if steep > limit:
            raise StokesError(
                f"StokesWave: H/L = {steep:.5g} (H = {self.H:g} m, L = {self.L:g} m) is beyond the "
                f"Miche breaking limit 0.142 tanh(kh) = {limit:.5g} (kh = {self.kh:.4g}); "
                f"allowed: 0 < H/L <= {limit:.5g}")
        if check_crest and not self.deep and self.kh < 20.0:  # limit -> 1/(2 pi) > Miche
            sh = math.sinh(self.kh)
            crest_lim = sh ** 3 / (math.pi * math.cosh(self.kh) * (2.0 + math.cosh(2.0 * self.kh)))
            if steep > crest_lim:
                raise StokesError(
                    f"StokesWave: H/L = {steep:.5g} exceeds the second-order secondary-crest limit "
                    f"sinh^3 kh/(pi cosh kh (2 + cosh 2kh)) = {crest_lim:.5g} at kh = {self.kh:.4g}; "
                    "the finite-depth profile would grow a second crest in the trough. Allowed: "
                    f"H/L <= {crest_lim:.5g}, or deep = True (the paper's choice for a tank "
                    "shallower than half a wave length), or check_crest = False")

    # ------------------------------------------------------------------ profiles of z
    # Each is the named hyperbolic ratio, written in e^{kz} and q = e^{-2kh}; deep: q = 0.
    def _ekz(self, z):
        return np.exp(self.k * np.asarray(z, dtype=float))

    def _ch(self, z):
        """cosh k(h+z)/sinh kh (deep: e^{kz})."""
        e = self._ekz(z)
        q = self._q
        return (e + q / e) / (1.0 - q) if q else e

    def _sh(self, z):
        """sinh k(h+z)/sinh kh (deep: e^{kz})."""
        e = self._ekz(z)
        q = self._q
        return (e - q / e) / (1.0 - q) if q else e

    def _kp(self, z):
        """cosh k(h+z)/cosh kh, the first-order pressure response (deep: e^{kz})."""
        e = self._ekz(z)
        q = self._q
        return (e + q / e) / (1.0 + q) if q else e

    def _c2(self, z):
        """cosh 2k(h+z)/sinh^4 kh (deep: 0)."""
        q = self._q
        if not q:
            return np.zeros_like(np.asarray(z, dtype=float))
        e2 = self._ekz(z) ** 2
        return 8.0 * q * (e2 + q * q / e2) / (1.0 - q) ** 4

    def _s2(self, z):
        """sinh 2k(h+z)/sinh^4 kh (deep: 0)."""
        q = self._q
        if not q:
            return np.zeros_like(np.asarray(z, dtype=float))
        e2 = self._ekz(z) ** 2
        return 8.0 * q * (e2 - q * q / e2) / (1.0 - q) ** 4

    def _inv_sh2(self):
        """1/sinh^2 kh (deep: 0)."""
        q = self._q
        return 4.0 * q / (1.0 - q) ** 2 if q else 0.0

    def _ud(self, z, sign=1.0):
        """cosh 2k(h+z)/(2 sinh^2 kh) (sign=+1) or sinh 2k(h+z)/(2 sinh^2 kh) (sign=-1); deep e^{2kz}."""
        e2 = self._ekz(z) ** 2
        q = self._q
        return (e2 + sign * q * q / e2) / (1.0 - q) ** 2 if q else e2

    # ------------------------------------------------------------------ phase
    def s_of(self, x, y=0.0):
        """Coordinate along the heading, s = x d_x + y d_y [m]."""
        return np.asarray(x, dtype=float) * self.direction[0] + np.asarray(y, dtype=float) * self.direction[1]

    def theta(self, s, t):
        """Eulerian phase theta = k s - sigma t + phase [rad]."""
        return self.k * np.asarray(s, dtype=float) - self.sigma * t + self.phase

    # ------------------------------------------------------------------ Eulerian field
    @property
    def eta2_coef(self) -> float:
        """Second-order elevation amplitude (k a^2/4)(3 - tanh^2 kh)/tanh^3 kh [m] (deep: k a^2/2)."""
        t = self.tanh_kh
        return 0.25 * self.k * self.a ** 2 * (3.0 - t * t) / t ** 3

    def eta(self, s, t):
        """Free-surface elevation eta(s, t) [m] (validation.md 1; D&D 11.38)."""
        th = self.theta(s, t)
        return self.a * np.cos(th) + self.eta2_coef * np.cos(2.0 * th)

    def eta_t(self, s, t):
        """d eta/dt [m/s]."""
        th = self.theta(s, t)
        return self.sigma * (self.a * np.sin(th) + 2.0 * self.eta2_coef * np.sin(2.0 * th))

    def eta_s(self, s, t):
        """d eta/ds [-]."""
        th = self.theta(s, t)
        return -self.k * (self.a * np.sin(th) + 2.0 * self.eta2_coef * np.sin(2.0 * th))

    @property
    def crest(self) -> float:
        """Crest elevation a + eta2 [m]."""
        return self.a + self.eta2_coef

    @property
    def trough(self) -> float:
        """Trough elevation -a + eta2 [m]."""
        return -self.a + self.eta2_coef

    def velocity(self, s, z, t):
        """Eulerian velocity (u along the heading, w upward) [m/s] (validation.md 1; D&D 11.40)."""
        th = self.theta(s, t)
        a, sg, k = self.a, self.sigma, self.k
        u = a * sg * self._ch(z) * np.cos(th) + 0.75 * a * a * sg * k * self._c2(z) * np.cos(2.0 * th)
        w = a * sg * self._sh(z) * np.sin(th) + 0.75 * a * a * sg * k * self._s2(z) * np.sin(2.0 * th)
        return u, w

    def u(self, s, z, t):
        """Horizontal Eulerian velocity along the heading [m/s]."""
        return self.velocity(s, z, t)[0]

    def w(self, s, z, t):
        """Vertical Eulerian velocity [m/s]."""
        return self.velocity(s, z, t)[1]

    def velocity_xyz(self, x, y, z, t):
        """3D Eulerian velocity (u_x, u_y, w) for a wave heading along ``direction``."""
        u, w = self.velocity(self.s_of(x, y), z, t)
        return u * self.direction[0], u * self.direction[1], w

    def potential(self, s, z, t):
        """Velocity potential phi with u = d phi/ds, w = d phi/dz [m^2/s]."""
        th = self.theta(s, t)
        a, sg, k = self.a, self.sigma, self.k
        return (a * sg / k) * self._ch(z) * np.sin(th) + 0.375 * a * a * sg * self._c2(z) * np.sin(2.0 * th)

    def potential_t(self, s, z, t):
        """d phi/dt [m^2/s^2]."""
        th = self.theta(s, t)
        a, sg, k = self.a, self.sigma, self.k
        return -(a * sg * sg / k) * self._ch(z) * np.cos(th) - 0.75 * a * a * sg * sg * self._c2(z) * np.cos(2.0 * th)

    def dynamic_pressure(self, s, z, t):
        """p + rho g z - p_atm: the wave part of the pressure to second order [Pa] (D&D 11.44)."""
        th = self.theta(s, t)
        rho, g, a, sg = self.rho, self.g, self.a, self.sigma
        p1 = rho * g * a * self._kp(z) * np.cos(th)
        osc = self._c2(z) - self._inv_sh2() / 3.0
        mean = 2.0 * self._ud(z) - self._inv_sh2()  # (cosh 2k(h+z) - 1)/sinh^2 kh
        return p1 + 0.75 * rho * sg * sg * a * a * osc * np.cos(2.0 * th) - 0.25 * rho * sg * sg * a * a * mean

    def pressure(self, s, z, t):
        """Total pressure p(s, z, t) = p_atm - rho g z + dynamic part [Pa]."""
        z = np.asarray(z, dtype=float)
        return self.p_atm - self.rho * self.g * z + self.dynamic_pressure(s, z, t)

    # ------------------------------------------------------------------ Lagrangian
    def stokes_drift(self, z0):
        """Stokes drift U_s(z0) = a^2 sigma k cosh 2k(h+z0)/(2 sinh^2 kh) [m/s] (deep: a^2 sigma k e^{2kz0})."""
        return self.a ** 2 * self.sigma * self.k * self._ud(z0)

    def mean_level_rise(self, z0):
        """zbar(z0) = k a^2 sinh 2k(h+z0)/(4 sinh^2 kh) [m]: Lagrangian mean height minus label height."""
        return 0.5 * self.k * self.a ** 2 * self._ud(z0, -1.0)

    def orbit_coefficients(self, z0):
        """Per-label amplitudes of the Lagrangian motion, shape (6, n) [m, m, m, m, m, m/s].

        Rows: A1s = a cosh k(h+z0)/sinh kh, A1z = a sinh k(h+z0)/sinh kh,
        B2s = (k a^2/4)[1/sinh^2 kh - (3/2) cosh 2k(h+z0)/sinh^4 kh], B2z = (3/8) k a^2 sinh
        2k(h+z0)/sinh^4 kh, zbar(z0), U_s(z0). With them (module docstring)::

            xi = -A1s sin th_L + B2s sin 2 th_L + U_s t,  zeta = A1z cos th_L + B2z cos 2 th_L + zbar.

        Evaluated by :func:`orbit_coef`, the one implementation the particle kernels use too.
        """
        z0 = np.ascontiguousarray(np.atleast_1d(np.asarray(z0, dtype=float)))
        out = np.empty((6, z0.size))
        _orbit_coef_array(z0, self.a, self.k, self.sigma, self._q, out)
        return out

    def lagrangian(self, X0, t, ramp=1.0, ramp_rate=0.0, ramp_sq_integral=None, dim=None):
        """Position and velocity at time t of the particles with labels X0.

        X0 (n, 2) = (x, z), or (n, 3) = (x, y, z) (``dim`` = 3, the default for 3 columns) or
        (x, z, 0) (``dim`` = 2: the solver's 2D layout, y up, third column kept).
        ``ramp`` r(t), ``ramp_rate`` r'(t), ``ramp_sq_integral`` = int_0^t r^2 dt' scale the
        motion (amplitude r a; second-order terms and drift r^2); default: full wave, int = t.
        The velocity is the exact time derivative of the position. Returns new arrays (X, V).
        """
        X0 = np.ascontiguousarray(np.atleast_2d(np.asarray(X0, dtype=float)))
        dim = X0.shape[1] if dim is None else int(dim)
        X = np.empty_like(X0)
        V = np.empty_like(X0)
        R2 = t if ramp_sq_integral is None else ramp_sq_integral
        nowrap = np.zeros(X0.shape[1])
        lagrangian_fill(X0, dim, self.a, self.k, self.sigma, self._q, self.phase, self.direction,
                        float(t), float(ramp), float(ramp_rate), float(R2), nowrap, nowrap, X, V)
        return X, V

    def displacement(self, x0, z0, t):
        """Lagrangian displacement (xi, zeta) [m] of the 2D particle labelled (x0, z0), full wave."""
        x0, z0 = np.broadcast_arrays(np.asarray(x0, dtype=float), np.asarray(z0, dtype=float))
        X, _ = self.lagrangian(np.column_stack([x0.ravel(), z0.ravel()]), t)
        return (X[:, 0] - x0.ravel()).reshape(x0.shape), (X[:, 1] - z0.ravel()).reshape(x0.shape)

    def lagrangian_velocity(self, x0, z0, t):
        """Lagrangian velocity (u, w) [m/s] of the 2D particle labelled (x0, z0), full wave."""
        x0, z0 = np.broadcast_arrays(np.asarray(x0, dtype=float), np.asarray(z0, dtype=float))
        _, V = self.lagrangian(np.column_stack([x0.ravel(), z0.ravel()]), t)
        return V[:, 0].reshape(x0.shape), V[:, 1].reshape(x0.shape)

    # ------------------------------------------------------------------ checks and helpers
    def check_tank(self, tank_depth: float) -> None:
        """Refuse a tank floor below the theory's sea bed (finite depth) [m].

        Finite depth: the tank depth must be <= h (a shallower tank gets a moving floor, the
        paper's method). Deep water: any positive depth.
        """
        d = _positive("tank depth [m]", tank_depth)
        if not self.deep and d > self.depth * (1.0 + 1e-12):
            raise StokesError(
                f"StokesWave: tank depth = {d:g} m is deeper than the wave's water depth "
                f"h = {self.depth:g} m; allowed: 0 < tank depth <= {self.depth:g} m (or deep = True)")

    def periodic_length(self, axis: int, n_waves: int = 1) -> float:
        """Length along horizontal axis 0 (x) or 1 (y) over which the wave repeats n_waves times [m]."""
        dcomp = abs(self.direction[axis])
        if dcomp < 1e-12:
            return math.inf
        return n_waves * self.L / dcomp

    def describe(self) -> dict:
        """The derived wave numbers, for a resolved-config file."""
        return {"H": self.H, "L": self.L, "T": self.T, "depth": self.depth, "deep": self.deep,
                "k": self.k, "sigma": self.sigma, "c": self.c, "kh": self.kh, "ka": self.k * self.a,
                "amplitude_dispersion": self.amplitude_dispersion,
                "H_over_L": self.H / self.L, "miche_limit": MICHE * self.tanh_kh,
                "crest": self.crest, "trough": self.trough,
                "U_s_surface": float(self.stokes_drift(0.0)),
                "direction": [float(v) for v in self.direction]}


@njit(cache=True)
def orbit_coef(z0, a, k, sigma, q):
    """(A1s, A1z, B2s, B2z, zbar, U_s) of the label height z0 (see StokesWave.orbit_coefficients).

    Written with e = e^{k z0} and q = e^{-2kh} (deep water: q = 0), stable for any kh::

        cosh k(h+z0)/sinh kh = (e + q/e)/(1-q),       sinh k(h+z0)/sinh kh = (e - q/e)/(1-q)
        1/sinh^2 kh = 4q/(1-q)^2,  cosh|sinh 2k(h+z0)/sinh^4 kh = 8q (e^2 +- q^2/e^2)/(1-q)^4
        cosh|sinh 2k(h+z0)/(2 sinh^2 kh) = (e^2 +- q^2/e^2)/(1-q)^2
    """
    e = math.exp(k * z0)
    e2 = e * e
    qe = q / e if q != 0.0 else 0.0  # a label so deep that e underflows (k |z0| > 745)
    qe2 = qe * qe
    omq = 1.0 - q
    inv_sh2 = 4.0 * q / (omq * omq)
    c2 = 8.0 * q * (e2 + qe2) / omq ** 4
    s2 = 8.0 * q * (e2 - qe2) / omq ** 4
    A1s = a * (e + qe) / omq
    A1z = a * (e - qe) / omq
    B2s = 0.25 * k * a * a * (inv_sh2 - 1.5 * c2)
    B2z = 0.375 * k * a * a * s2
    zbar = 0.5 * k * a * a * (e2 - qe2) / (omq * omq)
    Us = a * a * sigma * k * (e2 + qe2) / (omq * omq)
    return A1s, A1z, B2s, B2z, zbar, Us


@njit(cache=True)
def _orbit_coef_array(z0, a, k, sigma, q, out):
    for i in range(z0.shape[0]):
        A1s, A1z, B2s, B2z, zb, Us = orbit_coef(z0[i], a, k, sigma, q)
        out[0, i] = A1s
        out[1, i] = A1z
        out[2, i] = B2s
        out[3, i] = B2z
        out[4, i] = zb
        out[5, i] = Us


@njit(cache=True)
def lagrangian_fill(X0, dim, a, k, sigma, q, phase, direction, t, r, rdot, R2,
                    wrap_lo, wrap_len, X, V):
    """Fill X, V with the ramped second-order Lagrangian motion of the labels X0 (no allocation).

    dim = 2: columns (x, z[, 0]) (a third column is copied, its velocity set to 0);
    dim = 3: (x, y, z). With amplitude factor r(t), r' = rdot, R2 = int_0^t r^2 dt' and the
    orbit coefficients of :func:`orbit_coef`::

        th   = k (s0 + U_s R2) - sigma t + phase,  th' = k U_s r^2 - sigma
        xi   = -r A1s sin th + r^2 B2s sin 2th + U_s R2
        zeta =  r A1z cos th + r^2 (B2z cos 2th + zbar)

    and V = d/dt of the same (r' terms included). Columns d with wrap_len[d] > 0 are wrapped
    into [wrap_lo[d], wrap_lo[d] + wrap_len[d]) (periodic boxes).
    """
    n = X0.shape[0]
    ncol = X0.shape[1]
    dx = direction[0]
    dy = direction[1]
    up = dim - 1
    for i in range(n):
        if dim == 3:
            s0 = X0[i, 0] * dx + X0[i, 1] * dy
        else:
            s0 = X0[i, 0] * dx
        A1s, A1z, B2s, B2z, zb, Us = orbit_coef(X0[i, up], a, k, sigma, q)
        th = k * (s0 + Us * R2) - sigma * t + phase
        thd = k * Us * r * r - sigma
        c1 = math.cos(th)
        s1 = math.sin(th)
        c2 = math.cos(2.0 * th)
        s2 = math.sin(2.0 * th)
        xi = -r * A1s * s1 + r * r * B2s * s2 + Us * R2
        ze = r * A1z * c1 + r * r * (B2z * c2 + zb)
        vxi = (-rdot * A1s * s1 - r * A1s * c1 * thd + 2.0 * r * rdot * B2s * s2
               + 2.0 * r * r * B2s * c2 * thd + Us * r * r)
        vze = (rdot * A1z * c1 - r * A1z * s1 * thd + 2.0 * r * rdot * (B2z * c2 + zb)
               - 2.0 * r * r * B2z * s2 * thd)
        if dim == 3:
            X[i, 0] = X0[i, 0] + xi * dx
            X[i, 1] = X0[i, 1] + xi * dy
            X[i, 2] = X0[i, 2] + ze
            V[i, 0] = vxi * dx
            V[i, 1] = vxi * dy
            V[i, 2] = vze
        else:
            X[i, 0] = X0[i, 0] + xi * dx
            X[i, 1] = X0[i, 1] + ze
            V[i, 0] = vxi * dx
            V[i, 1] = vze
            if ncol == 3:
                X[i, 2] = X0[i, 2]
                V[i, 2] = 0.0
        for d in range(ncol):
            L = wrap_len[d]
            if L > 0.0:
                X[i, d] -= L * math.floor((X[i, d] - wrap_lo[d]) / L)
