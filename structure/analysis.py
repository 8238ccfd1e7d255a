"""Post-processing helpers: spectral peaks of a sampled signal, reference formulas.

Reference formulas (validation.md section 4; Blevins, "Formulas for Natural Frequency and
Mode Shape", tables 8-1, 9-1, 11-4):
- cantilever tip load P: w_tip = P L^3 / (3 E I)
- cantilever: omega_n = (beta_n L)^2 sqrt(E I / (rho A L^4)), beta L = 1.87510, 4.69409, 7.85476
- thin ring in-plane bending: omega_n = sqrt(E I / (rho A R^4)) n (n^2 - 1) / sqrt(n^2 + 1)
- simply supported square plate: omega_11 = 2 pi^2 / a^2 sqrt(D / (rho t)), D = E t^3 / (12 (1 - nu^2))
"""
from __future__ import annotations

import math

import numpy as np

BETA_L = (1.87510407, 4.69409113, 7.85475744)


def cantilever_tip_deflection(P, L, E, I):
    return P * L ** 3 / (3.0 * E * I)


def cantilever_omega(n, L, E, I, rho, A):
    return BETA_L[n - 1] ** 2 * math.sqrt(E * I / (rho * A * L ** 4))


def ring_omega(n, R, E, I, rho, A):
    return math.sqrt(E * I / (rho * A * R ** 4)) * n * (n * n - 1) / math.sqrt(n * n + 1)


def plate_omega11(a, t, E, nu, rho):
    D = E * t ** 3 / (12.0 * (1.0 - nu ** 2))
    return 2.0 * math.pi ** 2 / a ** 2 * math.sqrt(D / (rho * t))


def resample_uniform(t, y):
    """(dt, y on a uniform grid over [t0, t_end]) by linear interpolation: samples taken
    at the first step past each sample time are not evenly spaced."""
    t = np.asarray(t, dtype=float)
    tu = np.linspace(t[0], t[-1], t.size)
    return float(tu[1] - tu[0]) if t.size > 1 else 0.0, np.interp(tu, t, np.asarray(y, dtype=float))


def record_frequency(t, y, f_ref, lo=0.7, hi=1.3, periods=5.0) -> float:
    """The frequency [Hz] of the spectral peak of the record (t, y) in [lo, hi] f_ref, or NaN
    where the record cannot give it: shorter than ``periods`` periods of f_ref, or sampled
    slower than twice the band's upper edge (an aliased peak). (Both passed before: half a
    period of a cantilever's mode 1 gave an 87 % error, a mode sampled below its Nyquist
    rate 26 %: review helper.)"""
    t = np.asarray(t, dtype=float)
    if t.size < 8:
        return math.nan
    step = (t[-1] - t[0]) / (t.size - 1)
    # (the span plus one interval: a run of exactly ``periods`` ends up to one before its end)
    if not (t[-1] - t[0] + step) * f_ref >= periods or step > 0.5 / (hi * f_ref):
        return math.nan
    dt, yu = resample_uniform(t, y)
    return spectral_peak(yu, dt, lo * f_ref, hi * f_ref)


def spectral_peak(y, dt, f_lo, f_hi, pad: int = 16) -> float:
    """Frequency [Hz] of the largest spectral peak of y (uniform step dt) in [f_lo, f_hi]:
    mean removed, Hann window, zero padding by ``pad``, and a parabola through the log
    magnitudes of the peak bin and its neighbours (Gasior & Gonzalez 2004)."""
    y = np.asarray(y, dtype=float)
    if y.size < 8:
        raise ValueError(f"spectral_peak: field 'y' has {y.size} samples; allowed: >= 8")
    y = (y - y.mean()) * np.hanning(y.size)
    n = int(2 ** math.ceil(math.log2(y.size * pad)))
    Y = np.abs(np.fft.rfft(y, n))
    f = np.fft.rfftfreq(n, dt)
    sel = np.where((f >= f_lo) & (f <= f_hi))[0]
    if sel.size < 3:
        raise ValueError(f"spectral_peak: band [{f_lo}, {f_hi}] Hz holds {sel.size} bins; "
                         f"record longer or sample faster")
    k = sel[np.argmax(Y[sel])]
    k = min(max(k, 1), Y.size - 2)
    a, b, c = np.log(Y[k - 1] + 1e-300), np.log(Y[k] + 1e-300), np.log(Y[k + 1] + 1e-300)
    den = a - 2 * b + c
    shift = 0.5 * (a - c) / den if den != 0 else 0.0
    return float((k + shift) * (f[1] - f[0]))
