"""Smoothing kernels W(r, h) and dW/dr, in 2D and 3D.

Cubic spline (Monaghan 1992, "Smoothed particle hydrodynamics", ARA&A 30, eq. 2.6 with the
normalisation sigma_2 = 10/(7 pi h^2), sigma_3 = 1/(pi h^3)) with support 2h, and the Wendland
C2 kernel (Wendland 1995; Dehnen & Aly 2012, table 1) written with support 2h so that the two
are exchangeable at the same h. ``kernel_id``: 0 cubic spline, 1 Wendland C2.
"""
from __future__ import annotations

import math

from numba import njit

CUBIC = 0
WENDLAND_C2 = 1
KERNELS = {"cubic": CUBIC, "wendland": WENDLAND_C2}
SUPPORT = 2.0  # support radius in units of h, both kernels


def sigma(kernel_id: int, dim: int, h: float) -> float:
    """Normalisation constant so that the integral of W over space is one."""
    if kernel_id == CUBIC:
        return (10.0 / (7.0 * math.pi) if dim == 2 else 1.0 / math.pi) / h**dim
    if kernel_id == WENDLAND_C2:
        # W = s (1 - q/2)^4 (2q + 1), q = r/h in [0, 2]
        return (7.0 / (4.0 * math.pi) if dim == 2 else 21.0 / (16.0 * math.pi)) / h**dim
    raise ValueError(f"kernel_id {kernel_id!r} is not one of {sorted(KERNELS.values())}")


@njit(cache=True, inline="always")
def w(kernel_id, q, s):
    """W(q) for q = r/h, normalisation s = sigma(kernel, dim, h)."""
    if q >= 2.0:
        return 0.0
    if kernel_id == CUBIC:
        if q < 1.0:
            return s * (1.0 - 1.5 * q * q + 0.75 * q * q * q)
        t = 2.0 - q
        return s * 0.25 * t * t * t
    t = 1.0 - 0.5 * q
    t2 = t * t
    return s * t2 * t2 * (2.0 * q + 1.0)


@njit(cache=True, inline="always")
def dw_dq(kernel_id, q, s):
    """dW/dq (divide by h for dW/dr)."""
    if q >= 2.0:
        return 0.0
    if kernel_id == CUBIC:
        if q < 1.0:
            return s * (-3.0 * q + 2.25 * q * q)
        t = 2.0 - q
        return -s * 0.75 * t * t
    t = 1.0 - 0.5 * q
    return -5.0 * s * q * t * t * t


@njit(cache=True, inline="always")
def dw_dq_cubic(q, s):
    """:func:`dw_dq` of the cubic spline on q < 2 without a branch on q < 1 (the pair loops'
    form: a branch there costs more than the few flops it spares)."""
    t = 2.0 - q
    u = 1.0 - q
    u = u if u > 0.0 else 0.0
    return s * (3.0 * u * u - 0.75 * t * t)
