"""Particle interactions: continuity, momentum with artificial viscosity, XSPH, density diffusion.

Two loops over the full Verlet lists (neighbours.py), one per stage of the leap-frog step
(integrator.py), compute for every local row i, each row summing its own list in list order
(a third loop adds XSPH when a scene asks). These are the loops of a distributed run with
``canonical`` sums (parallel.py); the solver's default is their symmetric twin over half
lists, each pair once (symmetric.py, same equations, sharing the pair helpers below):

* continuity, paper eq. (1):   D rho_i/Dt = sum_j m_j v_ij . grad_i W_ij
* momentum, paper eq. (2) with sigma = -p I plus gravity g:
      D v_i/Dt = - sum_j m_j (p_i/rho_i^2 + p_j/rho_j^2 + Pi_ij) grad_i W_ij + g
* Monaghan artificial viscosity, paper eq. (3), for approaching pairs (v_ij . x_ij < 0):
      Pi_ij = (-alpha c_ij phi_ij + beta phi_ij^2) / rho_ij,  phi_ij = h v_ij.x_ij / (|x_ij|^2 + varphi^2)
* XSPH, paper eq. (4) (Monaghan 1989 sign, v_ji = v_j - v_i), positions only:
      dx_i = eps sum_j m_j v_ji / rho_ij W_ij      (fluid neighbours)
* delta-SPH density diffusion (Molteni & Colagrossi 2009, CPC 180, eq. 7), with the dynamic
  density of Fourtakas et al. 2019 (Comput. Fluids 190) so that the hydrostatic gradient is
  not diffused:  + delta h c0 sum_j 2 (rho_ji - rho^H_ji) (x_ji . grad_i W_ij)/|x_ij|^2 V_j,
  rho^H_ji = rho0 g.x_ji / c0^2  (fluid-fluid pairs)

and the quantities of the time-step limits (integrator.py). List positions k and rows j are
unsigned in the pair loops, so that numba drops its negative-index wrap-around on every
gathered array (symmetric.py). Boundary rows get D rho/Dt only,
summed over their fluid neighbours (dynamic boundary particles, Crespo et al. 2007, CMC 5):
their motion is prescribed, and walls that deform among themselves (a wave floor) must not
compress themselves. The lists give a wall row its fluid neighbours only (neighbours.py).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .kernels import CUBIC, dw_dq_cubic, w
from .particles import Kind

FLUID = int(Kind.FLUID)
#: fast-math flags without 'nnan'/'ninf', so that a NaN still reaches the stability guard
FAST = {"nsz", "arcp", "contract", "afn", "reassoc"}


#: numba's default (Python) error model tests every division for a zero divisor, which keeps
#: the pair loops scalar; with the NumPy model a division by zero gives inf/NaN instead (the
#: stability guard reports it) and LLVM may vectorise
KERNEL_OPTS = dict(cache=True, parallel=True, fastmath=FAST, error_model="numpy")
#: the row-by-row loops below sum each row's list in list order, the order the bits of a
#: distributed run rest on: without 'reassoc' LLVM may not split those sums into vector lanes.
#: With it (and 'nsz') the momentum loop's code, and so its last bits, differed between a
#: process that compiled it and one that loaded it from numba's cache (numba 0.68.1,
#: parallel=True): one rank count against another, or a continued run against an uninterrupted
#: one, then differ (tests/fluid/test_determinism.py). The symmetric loops (symmetric.py)
#: keep it: their scatter to the partner row leaves nothing to split, and they gave the same
#: bits either way.
ROW_OPTS = dict(KERNEL_OPTS, fastmath=FAST - {"reassoc"})


@njit(cache=True, inline="always")
def kernel_gradient_wendland(r2, inv_h, s, eta2):
    """F_ij with grad_i W_ij = F_ij x_ij for a pair at r^2 = |x_ij|^2 < (2h)^2, and r, and
    D = 1/(r (r^2 + eta^2)) (one division serves the delta-SPH 1/(r^2 + eta^2) = r D), for the
    Wendland C2 kernel: F = (dW/dq)/(h r) = -5 s (1 - q/2)^3 / h^2 (Wendland 1995; Dehnen &
    Aly 2012, table 1), the factor q of dW/dq cancelling the 1/r. Evaluating only this
    polynomial, not the cubic spline's beside it, takes 16 % off the continuity loop of the
    wave scenes (stokes-294 at dx 0.5: 8.0 -> 6.7 ms a call)."""
    r = math.sqrt(r2 + 1e-24 * eta2)  # > 0 for coincident rows at any h (the same bits otherwise)
    D = 1.0 / (r * (r2 + eta2))
    t = 1.0 - 0.5 * r * inv_h
    F = -5.0 * s * inv_h * inv_h * t * t * t
    return F, r, D


@njit(cache=True, inline="always")
def kernel_gradient_cubic(r2, inv_h, s, eta2):
    """:func:`kernel_gradient_wendland` for the cubic spline: F = (dW/dq)/(h r) (Monaghan
    1992), dW/dq = s (3 (1 - q)_+^2 - 0.75 (2 - q)^2) on q < 2, here with the 1/r from D.
    Each kernel's gradient goes to its own compiled copy of the continuity loop (a branch on
    the kernel in the loop costs more than it saves; the cubic spline's copy: 3D bench 69 ->
    63 ms a step, tenth session)."""
    r = math.sqrt(r2 + 1e-24 * eta2)  # > 0 for coincident rows at any h (the same bits otherwise)
    D = 1.0 / (r * (r2 + eta2))
    F = dw_dq_cubic(r * inv_h, s) * inv_h * (r2 + eta2) * D
    return F, r, D


@njit(cache=True, inline="always")
def viscosity(vdotx, r2v, rs, cs, h, alpha, beta):
    """Pi_ij of eq. 3 for an approaching pair (v_ij.x_ij < 0) and |phi_ij|, from r2v =
    |x_ij|^2 + varphi^2, rs = rho_i + rho_j, cs = c_i + c_j. One division:
    phi = h v.x / r2v, 1/rho_ij = 2/rs."""
    D = 1.0 / (r2v * rs)
    phi = h * vdotx * rs * D
    return (-alpha * 0.5 * cs * phi + beta * phi * phi) * 2.0 * r2v * D, -phi


@njit(**KERNEL_OPTS)
def volumes(m, rho, V, r0, r1):
    """V_j = m_j / rho_j of rows [r0, r1): one division per row instead of one per pair."""
    for i in prange(r0, r1):
        V[i] = m[i] / rho[i]


@njit(**KERNEL_OPTS)
def pressure_terms(p, rho, pr, r0, r1):
    """p_j / rho_j^2 of rows [r0, r1) (the pressure term of eq. 2)."""
    for i in prange(r0, r1):
        pr[i] = p[i] / (rho[i] * rho[i])


@njit(**ROW_OPTS)
def continuity(x, v, rho, m, V, kind, i0, i1, nbr_start, nbr, kernel_id, h, s,
               delta, c0, rho0, g, drho, pair_F, pair_j, n_int):
    """D rho/Dt (eq. 1, plus delta-SPH) of rows [i0, i1).

    ``V`` holds m_j/rho_j of every row a list may name (:func:`volumes`). Also compacts the
    list for the momentum stage at the same positions: the n_int[i] pairs within the support
    go to pair_j/pair_F[nbr_start[i]:nbr_start[i] + n_int[i]] with F_ij
    (grad_i W_ij = F_ij x_ij), so that stage loops over interacting pairs only. Each row's
    sum runs over its list in order, so a row split (i0, i1) does not change the result.
    """
    inv_h = 1.0 / h
    rs2 = 4.0 * h * h
    eta2 = 0.01 * h * h
    dcoef = 2.0 * delta * h * c0
    # rho^H_ji = -rho0 g.x_ij / c0^2
    gh = (rho0 * g[0] / (c0 * c0), rho0 * g[1] / (c0 * c0), rho0 * g[2] / (c0 * c0))
    for i in prange(i0, i1):
        if kernel_id == CUBIC:  # one kernel per compiled copy (kernel_gradient_cubic)
            _continuity_row(kernel_gradient_cubic, i, x, v, rho, m, V, kind, nbr_start, nbr,
                            inv_h, s, rs2, eta2, dcoef, gh, drho, pair_F, pair_j, n_int)
        else:
            _continuity_row(kernel_gradient_wendland, i, x, v, rho, m, V, kind, nbr_start, nbr,
                            inv_h, s, rs2, eta2, dcoef, gh, drho, pair_F, pair_j, n_int)


@njit(cache=True, inline="always")
def _continuity_row(gradient, i, x, v, rho, m, V, kind, nbr_start, nbr, inv_h, s, rs2,
                    eta2, dcoef, gh, drho, pair_F, pair_j, n_int):
    """Row i of :func:`continuity`; ``gradient`` the kernel gradient."""
    gh0, gh1, gh2 = gh
    xi0 = x[i, 0]
    xi1 = x[i, 1]
    xi2 = x[i, 2]
    vi0 = v[i, 0]
    vi1 = v[i, 1]
    vi2 = v[i, 2]
    rhoi = rho[i]
    fluid_i = kind[i] == FLUID
    diffuse = dcoef != 0.0 and fluid_i  # delta = 0: the term is not computed
    dr = 0.0
    dd = 0.0
    k0 = np.uint64(nbr_start[i])
    kk = k0
    for k in range(k0, np.uint64(nbr_start[i + 1])):
        j = np.uint64(nbr[k])
        d0 = xi0 - x[j, 0]
        d1 = xi1 - x[j, 1]
        d2 = xi2 - x[j, 2]
        r2 = d0 * d0 + d1 * d1 + d2 * d2
        if r2 >= rs2:
            continue
        F, r, D = gradient(r2, inv_h, s, eta2)
        u0 = vi0 - v[j, 0]
        u1 = vi1 - v[j, 1]
        u2 = vi2 - v[j, 2]
        vdotx = u0 * d0 + u1 * d1 + u2 * d2
        pair_F[kk, 0] = F
        pair_F[kk, 1] = vdotx
        pair_j[kk] = j
        kk += np.uint64(1)
        dr += m[j] * vdotx * F
        if diffuse and kind[j] == FLUID:
            # x_ji . grad_i W_ij / (r^2 + eta^2) = -r2 F r D
            dd += ((rho[j] - rhoi) + (gh0 * d0 + gh1 * d1 + gh2 * d2)) * (-r2 * F) * r * D * V[j]
    drho[i] = dr + dcoef * dd
    n_int[i] = np.int64(kk - k0)


@njit(**ROW_OPTS)
def xsph(x, v, rho, m, kind, i0, i1, nbr_start, pair_j, n_int, kernel_id, h, s, eps, dx_xsph):
    """XSPH correction of the fluid rows in [i0, i1), paper eq. (4) (Monaghan 1989, v_ji = v_j - v_i):
        dx_i = eps sum_j m_j v_ji / rho_ij W_ij,  rho_ij = (rho_i + rho_j)/2, fluid neighbours j.
    Loops over the pairs compacted by :func:`continuity`; a separate loop so that scenes
    without XSPH do not pay for it in the continuity loop."""
    inv_h = 1.0 / h
    for i in prange(i0, i1):
        xs0 = 0.0
        xs1 = 0.0
        xs2 = 0.0
        if kind[i] == FLUID:
            rhoi = rho[i]
            k0 = np.uint64(nbr_start[i])
            for k in range(k0, k0 + np.uint64(n_int[i])):
                j = np.uint64(pair_j[k])
                if kind[j] != FLUID:
                    continue
                d0 = x[i, 0] - x[j, 0]
                d1 = x[i, 1] - x[j, 1]
                d2 = x[i, 2] - x[j, 2]
                q = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2) * inv_h
                wij = w(kernel_id, q, s) * m[j] / (0.5 * (rhoi + rho[j]))
                xs0 += wij * (v[j, 0] - v[i, 0])
                xs1 += wij * (v[j, 1] - v[i, 1])
                xs2 += wij * (v[j, 2] - v[i, 2])
        dx_xsph[i, 0] = eps * xs0
        dx_xsph[i, 1] = eps * xs1
        dx_xsph[i, 2] = eps * xs2


@njit(**ROW_OPTS)
def momentum(x, v, rho, pr, c, m, kind, i0, i1, nbr_start, pair_j, n_int, pair_F, h,
             alpha, beta, varphi2, g, a, limits):
    """Dv/Dt (eq. 2 with eq. 3 and gravity) of the fluid rows in [i0, i1).

    Uses the compacted pairs and F_ij that the continuity stage stored at the same positions;
    ``pr`` holds p_j/rho_j^2 of every row a list may name (:func:`pressure_terms`).
    ``limits[i, :]`` receives (c_i + |v_i|, |a_i|^2, max_j |phi_ij|) for the time step.
    """
    use_av = alpha > 0.0 or beta > 0.0
    for i in prange(i0, i1):
        vi0 = v[i, 0]
        vi1 = v[i, 1]
        vi2 = v[i, 2]
        limits[i, 0] = c[i] + math.sqrt(vi0 * vi0 + vi1 * vi1 + vi2 * vi2)
        if kind[i] != FLUID:
            a[i, 0] = 0.0
            a[i, 1] = 0.0
            a[i, 2] = 0.0
            limits[i, 1] = 0.0
            limits[i, 2] = 0.0
            continue
        xi0 = x[i, 0]
        xi1 = x[i, 1]
        xi2 = x[i, 2]
        rhoi = rho[i]
        pri = pr[i]
        ci = c[i]
        ax = 0.0
        ay = 0.0
        az = 0.0
        phimax = 0.0
        k0 = np.uint64(nbr_start[i])
        for k in range(k0, k0 + np.uint64(n_int[i])):
            F = pair_F[k, 0]
            j = np.uint64(pair_j[k])
            d0 = xi0 - x[j, 0]
            d1 = xi1 - x[j, 1]
            d2 = xi2 - x[j, 2]
            coef = pri + pr[j]
            if use_av:
                vdotx = pair_F[k, 1]
                if vdotx < 0.0:
                    pi_ij, phi = viscosity(vdotx, d0 * d0 + d1 * d1 + d2 * d2 + varphi2,
                                           rhoi + rho[j], ci + c[j], h, alpha, beta)
                    coef += pi_ij
                    phimax = phimax if phimax > phi else phi
            coef *= m[j] * F
            ax -= coef * d0
            ay -= coef * d1
            az -= coef * d2
        ax += g[0]
        ay += g[1]
        az += g[2]
        a[i, 0] = ax
        a[i, 1] = ay
        a[i, 2] = az
        limits[i, 1] = ax * ax + ay * ay + az * az
        limits[i, 2] = phimax


@njit(cache=True, parallel=True)
def shepard_density(x, rho, m, kind, n_local, nbr_start, nbr, kernel_id, h, s, out):
    """Shepard-filtered density of fluid rows (Colagrossi & Landrini 2003, J. Comput. Phys. 191):
    rho_i = sum_j m_j W_ij / sum_j (m_j / rho_j) W_ij, j over fluid rows and i itself."""
    inv_h = 1.0 / h
    w0 = w(kernel_id, 0.0, s)
    for i in prange(n_local):
        if kind[i] != FLUID:
            out[i] = rho[i]
            continue
        num = m[i] * w0
        den = m[i] / rho[i] * w0
        for k in range(np.uint64(nbr_start[i]), np.uint64(nbr_start[i + 1])):
            j = np.uint64(nbr[k])
            if kind[j] != FLUID:
                continue
            d0 = x[i, 0] - x[j, 0]
            d1 = x[i, 1] - x[j, 1]
            d2 = x[i, 2] - x[j, 2]
            q = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2) * inv_h
            if q < 2.0:
                wij = w(kernel_id, q, s)
                num += m[j] * wij
                den += m[j] / rho[j] * wij
        out[i] = num / den
    for i in range(n_local):
        rho[i] = out[i]
