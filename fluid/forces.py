"""Particle interactions: continuity, momentum with artificial viscosity, XSPH, density diffusion.

Two loops over the Verlet lists (neighbours.py), one per stage of the leap-frog step
(integrator.py), compute for every local row i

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

and the quantities of the time-step limits (integrator.py). Boundary rows get D rho/Dt only
(dynamic boundary particles, Crespo et al. 2007, CMC 5): their motion is prescribed.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .kernels import dw_dq, w
from .particles import Kind

FLUID = int(Kind.FLUID)
#: fast-math flags without 'nnan'/'ninf', so that a NaN still reaches the stability guard
FAST = {"nsz", "arcp", "contract", "afn", "reassoc"}


@njit(cache=True, parallel=True, fastmath=FAST)
def continuity(x, v, rho, m, kind, n_local, nbr_start, nbr, kernel_id, h, s,
               eps_xsph, delta, c0, rho0, g, drho, dx_xsph, pair_F, pair_j, n_int):
    """D rho/Dt (eq. 1, plus delta-SPH) of rows [0, n_local), and the XSPH correction (eq. 4).

    Also compacts the list for the momentum stage at the same positions: the n_int[i] pairs
    within the support go to pair_j/pair_F[nbr_start[i]:nbr_start[i] + n_int[i]] with
    F_ij (grad_i W_ij = F_ij x_ij), so that stage loops over interacting pairs only.
    """
    inv_h = 1.0 / h
    eta2 = 0.01 * h * h
    use_xsph = eps_xsph > 0.0
    use_delta = delta > 0.0
    dcoef = 2.0 * delta * h * c0
    for i in prange(n_local):
        xi0 = x[i, 0]
        xi1 = x[i, 1]
        xi2 = x[i, 2]
        vi0 = v[i, 0]
        vi1 = v[i, 1]
        vi2 = v[i, 2]
        rhoi = rho[i]
        fluid_i = kind[i] == FLUID
        dr = 0.0
        xs0 = 0.0
        xs1 = 0.0
        xs2 = 0.0
        kk = nbr_start[i]
        for k in range(nbr_start[i], nbr_start[i + 1]):
            j = nbr[k]
            d0 = xi0 - x[j, 0]
            d1 = xi1 - x[j, 1]
            d2 = xi2 - x[j, 2]
            r2 = d0 * d0 + d1 * d1 + d2 * d2
            if r2 * inv_h * inv_h >= 4.0:
                continue
            r = math.sqrt(r2)
            q = r * inv_h
            F = dw_dq(kernel_id, q, s) * inv_h / (r + 1e-300)  # grad_i W_ij = F x_ij
            pair_F[kk] = F
            pair_j[kk] = j
            kk += 1
            u0 = vi0 - v[j, 0]
            u1 = vi1 - v[j, 1]
            u2 = vi2 - v[j, 2]
            mj = m[j]
            dr += mj * (u0 * d0 + u1 * d1 + u2 * d2) * F
            if fluid_i and kind[j] == FLUID:
                if use_delta:
                    # x_ji . grad_i W_ij = -r2 F;  rho^H_ji = -rho0 g.x_ij / c0^2
                    rho_h = rho0 * (g[0] * d0 + g[1] * d1 + g[2] * d2) / (c0 * c0)
                    dr += dcoef * ((rho[j] - rhoi) + rho_h) * (-r2 * F) / (r2 + eta2) * mj / rho[j]
                if use_xsph:
                    wij = w(kernel_id, q, s) * mj / (0.5 * (rhoi + rho[j]))
                    xs0 -= wij * u0
                    xs1 -= wij * u1
                    xs2 -= wij * u2
        drho[i] = dr
        n_int[i] = kk - nbr_start[i]
        if use_xsph:
            dx_xsph[i, 0] = eps_xsph * xs0
            dx_xsph[i, 1] = eps_xsph * xs1
            dx_xsph[i, 2] = eps_xsph * xs2


@njit(cache=True, parallel=True, fastmath=FAST)
def momentum(x, v, rho, p, c, m, kind, n_local, n_rows, nbr_start, pair_j, n_int, pair_F, h,
             alpha, beta, varphi2, g, a, limits, pr):
    """Dv/Dt (eq. 2 with eq. 3 and gravity) of the fluid rows in [0, n_local).

    Uses the compacted pairs and F_ij that the continuity stage stored at the same positions; ``pr`` is scratch
    for p/rho^2 of all n_rows rows. ``limits[i, :]`` receives (c_i + |v_i|, |a_i|,
    max_j |phi_ij|) for the time step.
    """
    use_av = alpha > 0.0 or beta > 0.0
    for i in prange(n_rows):
        pr[i] = p[i] / (rho[i] * rho[i])
    for i in prange(n_local):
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
        for k in range(nbr_start[i], nbr_start[i] + n_int[i]):
            F = pair_F[k]
            j = pair_j[k]
            d0 = xi0 - x[j, 0]
            d1 = xi1 - x[j, 1]
            d2 = xi2 - x[j, 2]
            coef = pri + pr[j]
            if use_av:
                vdotx = (vi0 - v[j, 0]) * d0 + (vi1 - v[j, 1]) * d1 + (vi2 - v[j, 2]) * d2
                if vdotx < 0.0:
                    phi = h * vdotx / (d0 * d0 + d1 * d1 + d2 * d2 + varphi2)
                    coef += (-alpha * 0.5 * (ci + c[j]) * phi + beta * phi * phi) / (0.5 * (rhoi + rho[j]))
                    if -phi > phimax:
                        phimax = -phi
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
        limits[i, 1] = math.sqrt(ax * ax + ay * ay + az * az)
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
        for k in range(nbr_start[i], nbr_start[i + 1]):
            j = nbr[k]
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


def pair_count(nbr_start: np.ndarray, n_local: int) -> int:
    """Number of (i, j) entries in the lists of the first n_local rows."""
    return int(nbr_start[n_local] - nbr_start[0])
