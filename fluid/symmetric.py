"""Symmetric pair loops: each pair of local rows computed once, both rows updated.

The same equations as forces.py (continuity eq. 1 with delta-SPH, momentum eq. 2 with the
artificial viscosity of eq. 3, XSPH eq. 4), written for *half lists*: a pair (i, j) of local
rows appears in one list only, and its term goes to row i and, with the sign its symmetry
gives, to row j (Newton's third law holds by construction):

* continuity:  m_j v_ij.grad_i W_ij to i,  m_i v_ij.grad_i W_ij to j (v_ij.x_ij and F_ij are
  symmetric; grad_j W_ji = -grad_i W_ij);
* delta-SPH:   b_ij V_j to i,  -b_ij V_i to j, b_ij = 2 delta h c0 (rho_ji - rho^H_ji)
  (x_ji.grad_i W_ij)/(|x_ij|^2 + eta^2) antisymmetric;
* momentum:    -m_j f_ij to i,  +m_i f_ij to j, f_ij = (p_i/rho_i^2 + p_j/rho_j^2 + Pi_ij) F_ij x_ij;
* XSPH:        eps m_j v_ji W_ij/rho_ij to i,  -eps m_i v_ji W_ij/rho_ij to j.

A pair with a ghost row (a periodic image or a halo copy) stays in the local row's list and
adds to that row only; its twin, the local row seen from the other side, is in the other
row's list. Half the pairs of the full lists are computed, at the price of a scattered store
per pair. Which rows own a pair: neighbours.half_lists.

The sums of a row now add terms in the order the rows are visited, not in the order of its
own list: the results agree with forces.py to round-off, not bit for bit, and a distributed
run whose bits must not depend on the rank count keeps the full lists (fluid/parallel.py,
``canonical``).

Indices into the lists and rows are unsigned (np.uint64) in the pair loops: numba then skips
the wrap-around test of negative indices on every gathered array, a quarter of the
continuity loop's time (the results are the same bits). Mixed signed/unsigned integer
arithmetic gives a float in numba, so both sides of a comparison are unsigned.

Dimension: the continuity, momentum and XSPH loops are compiled once for 2D and once for 3D (the
argument ``dim``, passed on as a function :func:`planar` or :func:`spatial` that returns a
constant, like the kernel gradient): in 2D every third component is zero, and the 2D copy
neither gathers nor computes nor scatters it (2D bench state, one process: continuity 12.4 ->
10.8 ms, momentum 7.4 -> 6.5 ms; the sums are contracted and reassociated otherwise, so the
results agree with the 3D copy to round-off, not bit for bit).

Threads: the rows [i0, i1) are cut into ``acc.shape[0]`` contiguous chunks of about equal
list entries (:func:`cut`), one per thread;
a chunk adds its own rows' sums to the output and scatters into its own buffer ``acc[c]``,
merged by :func:`merge` once every row range of the stage is done. With one chunk ``acc`` is
the output itself (a (1, n) view), and nothing is merged.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .forces import (FLUID, KERNEL_OPTS, kernel_gradient_cubic, kernel_gradient_wendland,
                     viscosity)
from .kernels import CUBIC, w


@njit(cache=True, inline="always")
def planar():
    """2D: the loops leave out every third component (module docstring)."""
    return False


@njit(cache=True, inline="always")
def spatial():
    """3D: every component."""
    return True


@njit(cache=True, inline="always")
def cut(start, i0, i1, c, nchunk):
    """First row of chunk c of the rows [i0, i1) cut into nchunk chunks of about equal list
    entries (start: the lists' row offsets). Equal row counts would not do: wall rows own few
    pairs, and where they gather the threads' shares differed by 41 / 59 % (3D bench)."""
    if c <= 0:
        return i0
    if c >= nchunk:
        return i1
    e = start[i0] + (start[i1] - start[i0]) * c // nchunk
    return i0 + np.searchsorted(start[i0:i1 + 1], e)


@njit(**KERNEL_OPTS)
def continuity(x, v, rho, m, V, kind, i0, i1, n_local, hstart, hnbr, kernel_id, h, s,
               delta, c0, rho0, g, drho, acc, pair_F, pair_j, n_int, dim):
    """Adds D rho/Dt (eq. 1, plus delta-SPH) of the pairs in the half lists of rows [i0, i1)
    to ``drho`` (own rows) and ``acc`` (the other row of each pair). As forces.continuity,
    compacts the pairs within the support into pair_j/pair_F at the positions of the half
    lists for the momentum stage. dim: 2 or 3 (2: x, v and g have zero third components)."""
    inv_h = 1.0 / h
    rs2 = 4.0 * h * h
    eta2 = 0.01 * h * h
    dcoef = 2.0 * delta * h * c0
    gh = (rho0 * g[0] / (c0 * c0), rho0 * g[1] / (c0 * c0), rho0 * g[2] / (c0 * c0))
    nchunk = acc.shape[0]
    for c in prange(nchunk):
        r0 = cut(hstart, i0, i1, c, nchunk)
        r1 = cut(hstart, i0, i1, c + 1, nchunk)
        # one kernel and one dimension per compiled copy (forces.kernel_gradient_cubic)
        if kernel_id == CUBIC and dim == 2:
            _continuity_rows(kernel_gradient_cubic, planar, x, v, rho, m, V, kind, r0, r1, c,
                             n_local, hstart, hnbr, inv_h, s, rs2, eta2, dcoef, gh, drho,
                             acc, pair_F, pair_j, n_int)
        elif kernel_id == CUBIC:
            _continuity_rows(kernel_gradient_cubic, spatial, x, v, rho, m, V, kind, r0, r1, c,
                             n_local, hstart, hnbr, inv_h, s, rs2, eta2, dcoef, gh, drho,
                             acc, pair_F, pair_j, n_int)
        elif dim == 2:
            _continuity_rows(kernel_gradient_wendland, planar, x, v, rho, m, V, kind, r0, r1, c,
                             n_local, hstart, hnbr, inv_h, s, rs2, eta2, dcoef, gh, drho,
                             acc, pair_F, pair_j, n_int)
        else:
            _continuity_rows(kernel_gradient_wendland, spatial, x, v, rho, m, V, kind, r0, r1, c,
                             n_local, hstart, hnbr, inv_h, s, rs2, eta2, dcoef, gh, drho,
                             acc, pair_F, pair_j, n_int)


@njit(cache=True, inline="always")
def _continuity_rows(gradient, three_d, x, v, rho, m, V, kind, r0, r1, c, n_local, hstart, hnbr,
                     inv_h, s, rs2, eta2, dcoef, gh, drho, acc, pair_F, pair_j, n_int):
    """The rows [r0, r1) of :func:`continuity`, chunk c; ``gradient`` the kernel gradient,
    ``three_d`` :func:`planar` or :func:`spatial`."""
    gh0, gh1, gh2 = gh
    nl = np.uint64(n_local)
    for i in range(r0, r1):
        xi0 = x[i, 0]
        xi1 = x[i, 1]
        xi2 = x[i, 2] if three_d() else 0.0
        vi0 = v[i, 0]
        vi1 = v[i, 1]
        vi2 = v[i, 2] if three_d() else 0.0
        rhoi = rho[i]
        mi = m[i]
        Vi = V[i]
        diffuse = dcoef != 0.0 and kind[i] == FLUID
        dr = 0.0
        dd = 0.0
        k0 = np.uint64(hstart[i])
        kk = k0
        for k in range(k0, np.uint64(hstart[i + 1])):
            j = np.uint64(hnbr[k])
            d0 = xi0 - x[j, 0]
            d1 = xi1 - x[j, 1]
            d2 = xi2 - x[j, 2] if three_d() else 0.0
            r2 = d0 * d0 + d1 * d1 + d2 * d2
            if r2 >= rs2:
                continue
            F, r, D = gradient(r2, inv_h, s, eta2)
            u0 = vi0 - v[j, 0]
            u1 = vi1 - v[j, 1]
            u2 = vi2 - v[j, 2] if three_d() else 0.0
            vdotx = u0 * d0 + u1 * d1 + u2 * d2
            pair_F[kk, 0] = F
            pair_F[kk, 1] = vdotx
            pair_j[kk] = j
            kk += np.uint64(1)
            vf = vdotx * F
            dr += m[j] * vf
            to_j = mi * vf
            if diffuse and kind[j] == FLUID:
                gd = gh0 * d0 + gh1 * d1 + (gh2 * d2 if three_d() else 0.0)
                b = ((rho[j] - rhoi) + gd) * (-r2 * F) * r * D
                dd += b * V[j]
                to_j -= dcoef * b * Vi
            if j < nl:
                acc[c, j] += to_j
        drho[i] += dr + dcoef * dd
        n_int[i] = np.int64(kk - k0)


@njit(**KERNEL_OPTS)
def momentum(x, v, rho, pr, c, m, kind, i0, i1, n_local, hstart, pair_j, n_int, pair_F, h,
             alpha, beta, varphi2, a, phimax, acc, acc_phi, dim):
    """Adds the pair part of Dv/Dt (eq. 2 with eq. 3) of the compacted half-list pairs of the
    fluid rows in [i0, i1) to ``a`` (own rows) and ``acc`` (fluid partners), and, when
    beta > 0 (only then does it enter the time step), the largest |phi_ij| of each row to
    ``phimax``/``acc_phi``. Gravity and the time-step quantities are
    added by :func:`finish_momentum`. A wall row owns pairs with ghost rows only: it gets no
    acceleration, so it is skipped. dim: 2 or 3 (one compiled copy each, as :func:`continuity`)."""
    use_av = alpha > 0.0 or beta > 0.0
    # max |phi| enters the time step through beta only (integrator.step_limit)
    track_phi = beta > 0.0
    nchunk = acc.shape[0]
    for ch in prange(nchunk):
        r0 = cut(hstart, i0, i1, ch, nchunk)
        r1 = cut(hstart, i0, i1, ch + 1, nchunk)
        if dim == 2:
            _momentum_rows(planar, x, v, rho, pr, c, m, kind, r0, r1, ch, n_local, hstart,
                           pair_j, n_int, pair_F, h, alpha, beta, varphi2, use_av, track_phi,
                           a, phimax, acc, acc_phi)
        else:
            _momentum_rows(spatial, x, v, rho, pr, c, m, kind, r0, r1, ch, n_local, hstart,
                           pair_j, n_int, pair_F, h, alpha, beta, varphi2, use_av, track_phi,
                           a, phimax, acc, acc_phi)


@njit(cache=True, inline="always")
def _momentum_rows(three_d, x, v, rho, pr, c, m, kind, r0, r1, ch, n_local, hstart, pair_j, n_int,
                   pair_F, h, alpha, beta, varphi2, use_av, track_phi, a, phimax, acc, acc_phi):
    """The rows [r0, r1) of :func:`momentum`, chunk ch; ``three_d`` :func:`planar` or
    :func:`spatial`."""
    nl = np.uint64(n_local)
    for i in range(r0, r1):
        if kind[i] != FLUID:
            continue
        xi0 = x[i, 0]
        xi1 = x[i, 1]
        xi2 = x[i, 2] if three_d() else 0.0
        rhoi = rho[i]
        pri = pr[i]
        ci = c[i]
        mi = m[i]
        ax = 0.0
        ay = 0.0
        az = 0.0
        phi_i = 0.0
        k0 = np.uint64(hstart[i])
        for k in range(k0, k0 + np.uint64(n_int[i])):
            F = pair_F[k, 0]
            j = np.uint64(pair_j[k])
            d0 = xi0 - x[j, 0]
            d1 = xi1 - x[j, 1]
            d2 = xi2 - x[j, 2] if three_d() else 0.0
            coef = pri + pr[j]
            if use_av:
                vdotx = pair_F[k, 1]
                if vdotx < 0.0:
                    pi_ij, phi = viscosity(vdotx, d0 * d0 + d1 * d1 + d2 * d2 + varphi2,
                                           rhoi + rho[j], ci + c[j], h, alpha, beta)
                    coef += pi_ij
                    if track_phi:
                        phi_i = phi_i if phi_i > phi else phi
                        if j < nl and phi > acc_phi[ch, j]:
                            acc_phi[ch, j] = phi
            coef *= F
            f0 = coef * d0
            f1 = coef * d1
            f2 = coef * d2 if three_d() else 0.0
            mj = m[j]
            ax -= mj * f0
            ay -= mj * f1
            if three_d():
                az -= mj * f2
            if j < nl:  # a wall partner's sum is dropped by finish_momentum
                acc[ch, j, 0] += mi * f0
                acc[ch, j, 1] += mi * f1
                if three_d():
                    acc[ch, j, 2] += mi * f2
        a[i, 0] += ax
        a[i, 1] += ay
        if three_d():
            a[i, 2] += az
        if phi_i > phimax[i]:
            phimax[i] = phi_i


@njit(**KERNEL_OPTS)
def xsph(x, v, rho, m, kind, n_local, hstart, pair_j, n_int, kernel_id, h, s, eps, dx_xsph, acc,
         dim):
    """XSPH correction (eq. 4) of every local fluid row from the compacted half-list pairs;
    ``dx_xsph`` and ``acc`` are zeroed here (one call per step, no row split). dim: 2 or 3
    (one compiled copy each, as :func:`continuity`)."""
    inv_h = 1.0 / h
    nchunk = acc.shape[0]
    for i in prange(n_local):
        dx_xsph[i, 0] = 0.0
        dx_xsph[i, 1] = 0.0
        dx_xsph[i, 2] = 0.0
    for ch in prange(nchunk):
        r0 = cut(hstart, 0, n_local, ch, nchunk)
        r1 = cut(hstart, 0, n_local, ch + 1, nchunk)
        if dim == 2:
            _xsph_rows(planar, x, v, rho, m, kind, r0, r1, ch, n_local, hstart, pair_j, n_int,
                       kernel_id, inv_h, s, eps, dx_xsph, acc)
        else:
            _xsph_rows(spatial, x, v, rho, m, kind, r0, r1, ch, n_local, hstart, pair_j, n_int,
                       kernel_id, inv_h, s, eps, dx_xsph, acc)
    merge3(acc, dx_xsph, n_local)


@njit(cache=True, inline="always")
def _xsph_rows(three_d, x, v, rho, m, kind, r0, r1, ch, n_local, hstart, pair_j, n_int,
               kernel_id, inv_h, s, eps, dx_xsph, acc):
    """The rows [r0, r1) of :func:`xsph`, chunk ch; ``three_d`` :func:`planar` or
    :func:`spatial`."""
    nl = np.uint64(n_local)
    for i in range(r0, r1):
        if kind[i] != FLUID:
            continue
        rhoi = rho[i]
        mi = m[i]
        xs0 = 0.0
        xs1 = 0.0
        xs2 = 0.0
        k0 = np.uint64(hstart[i])
        for k in range(k0, k0 + np.uint64(n_int[i])):
            j = np.uint64(pair_j[k])
            if kind[j] != FLUID:
                continue
            d0 = x[i, 0] - x[j, 0]
            d1 = x[i, 1] - x[j, 1]
            d2 = x[i, 2] - x[j, 2] if three_d() else 0.0
            q = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2) * inv_h
            wij = eps * w(kernel_id, q, s) / (0.5 * (rhoi + rho[j]))
            u0 = wij * (v[j, 0] - v[i, 0])
            u1 = wij * (v[j, 1] - v[i, 1])
            u2 = wij * (v[j, 2] - v[i, 2]) if three_d() else 0.0
            mj = m[j]
            xs0 += mj * u0
            xs1 += mj * u1
            if three_d():
                xs2 += mj * u2
            if j < nl:
                acc[ch, j, 0] -= mi * u0
                acc[ch, j, 1] -= mi * u1
                if three_d():
                    acc[ch, j, 2] -= mi * u2
        dx_xsph[i, 0] += xs0
        dx_xsph[i, 1] += xs1
        if three_d():
            dx_xsph[i, 2] += xs2


@njit(**KERNEL_OPTS)
def merge(acc, out, n):
    """out[j] += sum_c acc[c, j] for rows j < n, and acc back to zero (several chunks only:
    one chunk is the output itself)."""
    nchunk = acc.shape[0]
    if nchunk == 1:
        return
    for j in prange(n):
        t = 0.0
        for c in range(nchunk):
            t += acc[c, j]
            acc[c, j] = 0.0
        out[j] += t


@njit(**KERNEL_OPTS)
def merge3(acc, out, n):
    """:func:`merge` for (chunk, row, 3) buffers."""
    nchunk = acc.shape[0]
    if nchunk == 1:
        return
    for j in prange(n):
        for d in range(3):
            t = 0.0
            for c in range(nchunk):
                t += acc[c, j, d]
                acc[c, j, d] = 0.0
            out[j, d] += t


@njit(**KERNEL_OPTS)
def finish_momentum(v, c, kind, n, g, a, phimax, acc, acc_phi, limits):
    """After every row range of the momentum stage: merge the chunks, add gravity, zero the
    wall rows, and fill limits[i, :] = (c_i + |v_i|, |a_i|^2, max_j |phi_ij|) (integrator.py)."""
    merge3(acc, a, n)
    nchunk = acc_phi.shape[0]
    for i in prange(n):
        ph = phimax[i]
        if nchunk > 1:  # every row: a wall partner's phi was scattered too
            for ch in range(nchunk):
                ph = ph if ph > acc_phi[ch, i] else acc_phi[ch, i]
                acc_phi[ch, i] = 0.0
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
        ax = a[i, 0] + g[0]
        ay = a[i, 1] + g[1]
        az = a[i, 2] + g[2]
        a[i, 0] = ax
        a[i, 1] = ay
        a[i, 2] = az
        limits[i, 1] = ax * ax + ay * ay + az * az
        limits[i, 2] = ph
