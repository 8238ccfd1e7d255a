"""Penalty contact between SPH particles (slaves) and structure faces (masters).

Model (seed paper, section 2.2; the node-to-segment penalty contact of explicit FE codes,
Hallquist, Goudreau & Benson 1985, CMAME 51): a fluid particle i closer to a face than the
contact thickness h_c (default half the particle spacing) gets the force

    F_i = m_i [ omega_c^2 delta - 2 zeta omega_c (v_i - v_q) . n ]_+ n ,   delta = h_c - d

along the face normal n, with d the signed distance of the particle from its projection q
onto the face (d > 0 on the wet side). ``[.]_+`` keeps only pushing forces (no adhesion).
The reaction -F_i goes to the face's nodes with the weights of q (2D: 1 - s, s; 3D: the
barycentric coordinates), so that the total force is conserved exactly; because F_i is
parallel to p_i - q the total moment is conserved too (2D: a couple correction of the
node forces makes it exact to round-off also for tied springs, whose force is not normal).

Penalty stiffness and the time step (the bound enforced by :meth:`Contact.dt_limit`):
the stiffness per unit particle mass is omega_c^2, i.e. k_i = m_i omega_c^2 (default
omega_c = c0 / h: the contact is as stiff as the fluid's own compressibility, so the static
penetration under a pressure p is delta = (p / rho0 c0^2) h^2 / dx, a few % of h_c; an
impact at speed V penetrates V / omega_c, so ``speed`` raises omega_c to 2 V / h_c). The
particle against a node of mass M forms a two-mass spring of frequency
omega = omega_c sqrt(1 + m_i / M); leap-frog is stable for omega dt < 2, with damping zeta
for dt < (2 / omega)(sqrt(1 + zeta^2) - zeta) (Belytschko, Liu & Moran, eq. 6.2.31), so

    dt <= cfl_c (2 / omega_c) (sqrt(1 + zeta^2) - zeta) / sqrt(1 + m_max / M_min),

and a particle may not cross the contact layer in one step: dt <= h_c / (2 v_rel,max).

Faces: 2D segments (a, b) with normal n = (t_y, -t_x) / |t|, t = b - a (the structure's
right-hand normal, pointing out of the structure, i.e. to the wet side); 3D triangles (a, b,
c) with n = (b - a) x (c - a) / |.|. A particle is in contact with a face when its
projection falls inside it (2D: 0 <= s < 1, half-open so that a particle over a shared node
counts once; 3D: all barycentric coordinates >= 0) and -depth < d < h_c. One-sided faces
push along +n only; two-sided faces (a flooded cabin's walls) push to the particle's side,
sign(d) n, with |d| in place of d.

Tied contact (paper section 2.2, "virtual spring elements"): particles within ``tie_dist``
of a face at t = 0 keep their face coordinate s0 and offset d0 and are pulled to the point
q(s0) + d0 n by springs of the same stiffness m_i omega_c^2 (and damping).

Convex corners and free ends (2D): a particle whose projection falls beyond the end node a of
face f (s < 0) and also beyond the face g that ends at a (s_g >= 1), or beyond a free end
(no such g), is in the vertex region of a: it gets the same penalty with d = |p - x_a| along
(p - x_a) / |p - x_a| (one-sided faces: only on the wet side, (p - x_a).(n_f + n_g) > 0); the
reaction goes to node a and is central, so force and moment stay conserved. Without it a
particle can slip round the corner of a box into the body.

Search: a uniform grid of face bounding boxes (inflated by h_c), rebuilt every coupling
step: each particle looks only at the faces registered in its own cell; O(N + faces).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

FLUID = 0


class StabilityError(RuntimeError):
    """Contact lost: a particle went deeper than the contact can hold (the runner reports it)."""


@dataclass
class ContactConfig:
    """Contact options (SI units). ``None`` values get scene defaults in :class:`Contact`."""

    thickness: float | None = None   #: contact thickness h_c [m]; default 0.5 dx (paper)
    omega: float | None = None       #: penalty frequency omega_c [1/s]; default max(c0 / h, 2 speed / h_c)
    speed: float = 0.0               #: largest impact speed expected [m/s]: stops it within h_c / 2
    damping: float = 0.0             #: contact damping zeta (fraction of critical) [-]
    depth: float | None = None       #: a particle up to this far behind a face is pushed out [m]; default h_c
    cfl: float = 0.5                 #: safety factor of the contact time-step bound [-]
    tie_dist: float = 0.0            #: tied contact: particles this close at t = 0 are tied [m]; 0: off


# ----------------------------------------------------------------------------- face grid
@njit(cache=True, inline="always")
def _signed_gap(d, two_sided, hc, depth):
    """From the signed distance d of a particle to a face: (side of the normal the force
    acts along, gap, in contact (gap < contact thickness hc), behind a one-sided face).
    A one-sided face acts on particles up to ``depth`` behind it (they are pushed out)."""
    if two_sided:
        if d < 0.0:
            return -1.0, -d, -d < hc, False
        return 1.0, d, d < hc, False
    if d >= hc or d <= -depth:
        return 1.0, d, False, False
    return 1.0, d, True, d < 0.0


@njit(cache=True)
def _cell_span(xn, faces, f, k, d, pad, lo, inv_cell, ncell):
    """First and last grid cell along axis d covered by face f's box inflated by pad."""
    mn = 1e300
    mx = -1e300
    for j in range(k):
        v = xn[faces[f, j], d]
        mn = min(mn, v)
        mx = max(mx, v)
    c0 = min(max(int(math.floor((mn - pad - lo[d]) * inv_cell)), 0), ncell[d] - 1)
    c1 = min(max(int(math.floor((mx + pad - lo[d]) * inv_cell)), 0), ncell[d] - 1)
    return c0, c1


@njit(cache=True)
def _face_bbox_grid(xn, faces, nf, k, pad, lo, inv_cell, ncell, start, items, fill):
    """Counting pass and fill pass of the face grid.

    start (ncells + 1) gets the CSR offsets, items the face ids; returns the number of
    (cell, face) entries (if larger than items.shape[0], the caller grows items and calls
    again)."""
    nct = ncell[0] * ncell[1] * ncell[2]
    for c in range(nct + 1):
        start[c] = 0
    for f in range(nf):
        x0, x1 = _cell_span(xn, faces, f, k, 0, pad, lo, inv_cell, ncell)
        y0, y1 = _cell_span(xn, faces, f, k, 1, pad, lo, inv_cell, ncell)
        z0, z1 = _cell_span(xn, faces, f, k, 2, pad, lo, inv_cell, ncell)
        for cz in range(z0, z1 + 1):
            for cy in range(y0, y1 + 1):
                for cx in range(x0, x1 + 1):
                    start[(cz * ncell[1] + cy) * ncell[0] + cx + 1] += 1
    for c in range(nct):
        start[c + 1] += start[c]
    total = start[nct]
    if total > items.shape[0]:
        return total
    for c in range(nct):
        fill[c] = start[c]
    for f in range(nf):
        x0, x1 = _cell_span(xn, faces, f, k, 0, pad, lo, inv_cell, ncell)
        y0, y1 = _cell_span(xn, faces, f, k, 1, pad, lo, inv_cell, ncell)
        z0, z1 = _cell_span(xn, faces, f, k, 2, pad, lo, inv_cell, ncell)
        for cz in range(z0, z1 + 1):
            for cy in range(y0, y1 + 1):
                for cx in range(x0, x1 + 1):
                    c = (cz * ncell[1] + cy) * ncell[0] + cx
                    items[fill[c]] = f
                    fill[c] += 1
    return total


class FaceGrid:
    """Uniform grid over the faces' bounding boxes (inflated by ``pad``); buffers are kept
    between builds and grown only when the faces need more room."""

    def __init__(self, faces: np.ndarray, pad: float):
        self.faces = np.ascontiguousarray(faces, dtype=np.int64)
        self.k = self.faces.shape[1]
        self.pad = float(pad)
        self.items = np.zeros(4 * max(len(self.faces), 1), dtype=np.int64)
        self.start = np.zeros(2, dtype=np.int64)
        self.fill = np.zeros(1, dtype=np.int64)
        self.used = np.unique(self.faces)

    def build(self, xn3: np.ndarray, dim: int) -> None:
        f = self.faces
        used = xn3[self.used] if f.size else np.zeros((1, 3))
        lo = used.min(axis=0) - self.pad - 1e-12
        hi = used.max(axis=0) + self.pad + 1e-12
        if not hasattr(self, "cell0"):  # the typical face size, from the first build
            seg = np.linalg.norm(xn3[f[:, 1]] - xn3[f[:, 0]], axis=1) if f.size else np.ones(1)
            self.cell0 = max(float(np.median(seg)), 2.0 * self.pad, 1e-12)
        cell = self.cell0
        ext = hi - lo
        ncell = np.maximum(np.ceil(ext / cell).astype(np.int64), 1)
        if dim == 2:
            ncell[2] = 1
        while np.prod(ncell) > 8 * len(f) + 64:
            cell *= 1.5
            ncell = np.maximum(np.ceil(ext / cell).astype(np.int64), 1)
            if dim == 2:
                ncell[2] = 1
        nct = int(np.prod(ncell))
        if self.start.shape[0] < nct + 1:
            self.start = np.zeros(nct + 1, dtype=np.int64)
            self.fill = np.zeros(nct, dtype=np.int64)
        total = _face_bbox_grid(xn3, f, len(f), self.k, self.pad, lo, 1.0 / cell, ncell,
                                self.start, self.items, self.fill)
        if total > self.items.shape[0]:
            self.items = np.zeros(int(total * 1.5) + 16, dtype=np.int64)
            _face_bbox_grid(xn3, f, len(f), self.k, self.pad, lo, 1.0 / cell, ncell,
                            self.start, self.items, self.fill)
        self.lo, self.inv_cell, self.ncell = lo, 1.0 / cell, ncell


# ----------------------------------------------------------------------------- kernels
@njit(cache=True)
def _project2(p0, p1, xa, xb):
    """Segment parameter s of the projection, signed distance d along n, normal n (2D)."""
    tx = xb[0] - xa[0]
    ty = xb[1] - xa[1]
    L2 = tx * tx + ty * ty
    L = math.sqrt(L2)
    s = ((p0 - xa[0]) * tx + (p1 - xa[1]) * ty) / L2
    nx = ty / L
    ny = -tx / L
    d = (p0 - xa[0]) * nx + (p1 - xa[1]) * ny
    return s, d, nx, ny, L


@njit(cache=True)
def penalty_2d(x, v, m, kind, r0, r1, xn, vn, faces, two_sided, hc, depth, w2, zeta_w,
               lo, inv_cell, ncell, start, items, a_out, f_nodes, stats, prev, nxt, k_nodes):
    """Penalty node-to-segment contact (module docstring) for rows r0 <= i < r1 (fluid
    kind only). Adds F_i / m_i to a_out[i] and -F_i to f_nodes (3 components, z = 0).
    stats: [0] contacts, [1] max delta / h_c, [2] particles behind a one-sided face,
    [3] sum of |F| [N]. Returns nothing; w2 = omega_c^2, zeta_w = 2 zeta omega_c.
    prev[f] / nxt[f]: the face ending at faces[f, 0] / starting at faces[f, 1] (-1: free end);
    vertex contacts (module docstring) add to stats[0] and stats[3] in _vertex_2d.
    k_nodes (n_nodes, 9): adds each active spring's stiffness m_i omega_c^2 u u^T to its nodes
    with the weights of q (the lumped contact stiffness the sub-cycled structure uses)."""
    ncont = 0
    dmax = 0.0
    behind = 0
    fsum = 0.0
    for i in range(r0, r1):
        if kind[i] != FLUID:
            continue
        cx = int(math.floor((x[i, 0] - lo[0]) * inv_cell))
        cy = int(math.floor((x[i, 1] - lo[1]) * inv_cell))
        if cx < 0 or cy < 0 or cx >= ncell[0] or cy >= ncell[1]:
            continue
        c = cy * ncell[0] + cx
        for e in range(start[c], start[c + 1]):
            f = items[e]
            a = faces[f, 0]
            b = faces[f, 1]
            s, d, nx, ny, L = _project2(x[i, 0], x[i, 1], xn[a], xn[b])
            if s < 0.0:
                _vertex_2d(i, f, a, nx, ny, x, v, m, xn, vn, faces, prev, two_sided, hc, w2, zeta_w,
                           a_out, f_nodes, stats, k_nodes)
                continue
            if s >= 1.0:
                if nxt[f] < 0:   # free end b: its vertex region
                    _vertex_2d(i, f, b, nx, ny, x, v, m, xn, vn, faces, prev, two_sided, hc, w2, zeta_w,
                               a_out, f_nodes, stats, k_nodes)
                continue
            sgn, d, touching, behind_face = _signed_gap(d, two_sided[f], hc, depth)
            if not touching:
                continue
            if behind_face:
                behind += 1
            delta = hc - d
            ux = sgn * nx
            uy = sgn * ny
            vr = (v[i, 0] - ((1.0 - s) * vn[a, 0] + s * vn[b, 0])) * ux + \
                 (v[i, 1] - ((1.0 - s) * vn[a, 1] + s * vn[b, 1])) * uy
            acc = w2 * delta - zeta_w * vr
            if acc <= 0.0:
                continue
            F = m[i] * acc
            a_out[i, 0] += acc * ux
            a_out[i, 1] += acc * uy
            Fx = F * ux
            Fy = F * uy
            # reaction at q with weights (1 - s, s), plus the couple that makes the moment
            # exact: gamma = ((p - q) x F) / L, -gamma n on a and +gamma n on b
            qx = (1.0 - s) * xn[a, 0] + s * xn[b, 0]
            qy = (1.0 - s) * xn[a, 1] + s * xn[b, 1]
            mz = (x[i, 0] - qx) * Fy - (x[i, 1] - qy) * Fx
            g = mz / L
            f_nodes[a, 0] -= (1.0 - s) * Fx + g * nx
            f_nodes[a, 1] -= (1.0 - s) * Fy + g * ny
            f_nodes[b, 0] -= s * Fx - g * nx
            f_nodes[b, 1] -= s * Fy - g * ny
            kk = m[i] * w2
            _add_k2(k_nodes, a, (1.0 - s) * kk, ux, uy)
            _add_k2(k_nodes, b, s * kk, ux, uy)
            ncont += 1
            fsum += abs(F)
            if delta / hc > dmax:
                dmax = delta / hc
    stats[0] += ncont
    stats[1] = max(stats[1], dmax)
    stats[2] += behind
    stats[3] += fsum

@njit(cache=True)
def _add_k2(k_nodes, a, k, ux, uy):
    """k_nodes[a] += k u u^T (2D entries of the row-major 3 x 3 tensor)."""
    k_nodes[a, 0] += k * ux * ux
    k_nodes[a, 1] += k * ux * uy
    k_nodes[a, 3] += k * uy * ux
    k_nodes[a, 4] += k * uy * uy


@njit(cache=True)
def _vertex_2d(i, f, a, nx, ny, x, v, m, xn, vn, faces, prev, two_sided, hc, w2, zeta_w,
               a_out, f_nodes, stats, k_nodes):
    """Penalty against node a in its vertex region (module docstring). Called for face f with
    the particle beyond its node a (a = faces[f, 0], or a free end faces[f, 1])."""
    g = prev[f] if a == faces[f, 0] else -1
    mx = 0.0
    my = 0.0
    if g >= 0:
        sg, dg, gx, gy, Lg = _project2(x[i, 0], x[i, 1], xn[faces[g, 0]], xn[faces[g, 1]])
        if sg < 1.0:
            return          # face g holds it (or it is not in this vertex region)
        mx = nx + gx
        my = ny + gy
    else:
        mx = nx
        my = ny
    rx = x[i, 0] - xn[a, 0]
    ry = x[i, 1] - xn[a, 1]
    r = math.sqrt(rx * rx + ry * ry)
    if r >= hc or r <= 1e-12 * hc:
        return
    if not two_sided[f] and rx * mx + ry * my <= 0.0:
        return
    ux = rx / r
    uy = ry / r
    vr = (v[i, 0] - vn[a, 0]) * ux + (v[i, 1] - vn[a, 1]) * uy
    acc = w2 * (hc - r) - zeta_w * vr
    if acc <= 0.0:
        return
    a_out[i, 0] += acc * ux
    a_out[i, 1] += acc * uy
    F = m[i] * acc
    f_nodes[a, 0] -= F * ux
    f_nodes[a, 1] -= F * uy
    _add_k2(k_nodes, a, m[i] * w2, ux, uy)
    stats[0] += 1
    stats[3] += abs(F)
    if (hc - r) / hc > stats[1]:
        stats[1] = (hc - r) / hc


@njit(cache=True)
def penalty_3d(x, v, m, kind, r0, r1, xn, vn, faces, two_sided, hc, depth, w2, zeta_w,
               lo, inv_cell, ncell, start, items, a_out, f_nodes, stats, k_nodes):
    """Penalty node-to-triangle contact; as penalty_2d with barycentric weights. The force is
    along n and p - q is along n, so force and moment are conserved without a couple."""
    ncont = 0
    dmax = 0.0
    behind = 0
    fsum = 0.0
    for i in range(r0, r1):
        if kind[i] != FLUID:
            continue
        cx = int(math.floor((x[i, 0] - lo[0]) * inv_cell))
        cy = int(math.floor((x[i, 1] - lo[1]) * inv_cell))
        cz = int(math.floor((x[i, 2] - lo[2]) * inv_cell))
        if cx < 0 or cy < 0 or cz < 0 or cx >= ncell[0] or cy >= ncell[1] or cz >= ncell[2]:
            continue
        c = (cz * ncell[1] + cy) * ncell[0] + cx
        for e in range(start[c], start[c + 1]):
            f = items[e]
            ia = faces[f, 0]
            ib = faces[f, 1]
            ic = faces[f, 2]
            e1x = xn[ib, 0] - xn[ia, 0]
            e1y = xn[ib, 1] - xn[ia, 1]
            e1z = xn[ib, 2] - xn[ia, 2]
            e2x = xn[ic, 0] - xn[ia, 0]
            e2y = xn[ic, 1] - xn[ia, 1]
            e2z = xn[ic, 2] - xn[ia, 2]
            nx = e1y * e2z - e1z * e2y
            ny = e1z * e2x - e1x * e2z
            nz = e1x * e2y - e1y * e2x
            A2 = math.sqrt(nx * nx + ny * ny + nz * nz)
            nx /= A2
            ny /= A2
            nz /= A2
            rx = x[i, 0] - xn[ia, 0]
            ry = x[i, 1] - xn[ia, 1]
            rz = x[i, 2] - xn[ia, 2]
            d = rx * nx + ry * ny + rz * nz
            # barycentric coordinates of the projection
            d11 = e1x * e1x + e1y * e1y + e1z * e1z
            d12 = e1x * e2x + e1y * e2y + e1z * e2z
            d22 = e2x * e2x + e2y * e2y + e2z * e2z
            r1_ = rx * e1x + ry * e1y + rz * e1z
            r2_ = rx * e2x + ry * e2y + rz * e2z
            den = d11 * d22 - d12 * d12
            wb = (d22 * r1_ - d12 * r2_) / den
            wc = (d11 * r2_ - d12 * r1_) / den
            wa = 1.0 - wb - wc
            if wa < 0.0 or wb < 0.0 or wc < 0.0:
                continue
            sgn, d, touching, behind_face = _signed_gap(d, two_sided[f], hc, depth)
            if not touching:
                continue
            if behind_face:
                behind += 1
            delta = hc - d
            vr = 0.0
            for k in range(3):
                vr += (v[i, k] - (wa * vn[ia, k] + wb * vn[ib, k] + wc * vn[ic, k])) * sgn * (nx, ny, nz)[k]
            acc = w2 * delta - zeta_w * vr
            if acc <= 0.0:
                continue
            F = m[i] * acc
            for k in range(3):
                uk = sgn * (nx, ny, nz)[k]
                a_out[i, k] += acc * uk
                f_nodes[ia, k] -= wa * F * uk
                f_nodes[ib, k] -= wb * F * uk
                f_nodes[ic, k] -= wc * F * uk
            kk = m[i] * w2
            for k in range(3):
                for l in range(3):
                    ukl = kk * (nx, ny, nz)[k] * (nx, ny, nz)[l]
                    k_nodes[ia, 3 * k + l] += wa * ukl
                    k_nodes[ib, 3 * k + l] += wb * ukl
                    k_nodes[ic, 3 * k + l] += wc * ukl
            ncont += 1
            fsum += abs(F)
            if delta / hc > dmax:
                dmax = delta / hc
    stats[0] += ncont
    stats[1] = max(stats[1], dmax)
    stats[2] += behind
    stats[3] += fsum


@njit(cache=True)
def tied_2d(x, v, m, row_of_gid, r0, r1, tie_gid, tie_face, tie_s, tie_d, xn, vn, faces,
            w2, zeta_w, a_out, f_nodes, k_nodes):
    """Tied contact springs (2D): particle gid g is pulled to q(s0) + d0 n of its face,
    F = m (-omega_c^2 (p - p*) - 2 zeta omega_c (v - v_q)); reaction to the nodes with
    weights (1 - s0, s0) plus the couple that conserves the moment. Rows r0 <= i < r1."""
    for t in range(tie_gid.shape[0]):
        i = row_of_gid[tie_gid[t]]
        if i < r0 or i >= r1:
            continue
        f = tie_face[t]
        a = faces[f, 0]
        b = faces[f, 1]
        s = tie_s[t]
        tx = xn[b, 0] - xn[a, 0]
        ty = xn[b, 1] - xn[a, 1]
        L = math.sqrt(tx * tx + ty * ty)
        nx = ty / L
        ny = -tx / L
        qx = (1.0 - s) * xn[a, 0] + s * xn[b, 0]
        qy = (1.0 - s) * xn[a, 1] + s * xn[b, 1]
        px = qx + tie_d[t] * nx
        py = qy + tie_d[t] * ny
        vqx = (1.0 - s) * vn[a, 0] + s * vn[b, 0]
        vqy = (1.0 - s) * vn[a, 1] + s * vn[b, 1]
        ax = -w2 * (x[i, 0] - px) - zeta_w * (v[i, 0] - vqx)
        ay = -w2 * (x[i, 1] - py) - zeta_w * (v[i, 1] - vqy)
        a_out[i, 0] += ax
        a_out[i, 1] += ay
        Fx = m[i] * ax
        Fy = m[i] * ay
        mz = (x[i, 0] - qx) * Fy - (x[i, 1] - qy) * Fx
        g = mz / L
        f_nodes[a, 0] -= (1.0 - s) * Fx + g * nx
        f_nodes[a, 1] -= (1.0 - s) * Fy + g * ny
        f_nodes[b, 0] -= s * Fx - g * nx
        f_nodes[b, 1] -= s * Fy - g * ny
        kk = m[i] * w2   # isotropic spring: k I with the weights of q
        k_nodes[a, 0] += (1.0 - s) * kk
        k_nodes[a, 4] += (1.0 - s) * kk
        k_nodes[b, 0] += s * kk
        k_nodes[b, 4] += s * kk


@njit(cache=True)
def crossings_2d(x, v, kind, r0, r1, dt, xn, faces, lo, inv_cell, ncell, start, items):
    """Number of fluid particles whose last drift x - dt v -> x crossed a face (segment-
    segment intersection with the faces at their new position)."""
    count = 0
    for i in range(r0, r1):
        if kind[i] != FLUID:
            continue
        cx = int(math.floor((x[i, 0] - lo[0]) * inv_cell))
        cy = int(math.floor((x[i, 1] - lo[1]) * inv_cell))
        if cx < 0 or cy < 0 or cx >= ncell[0] or cy >= ncell[1]:
            continue
        c = cy * ncell[0] + cx
        p0 = x[i, 0] - dt * v[i, 0]
        p1 = x[i, 1] - dt * v[i, 1]
        for e in range(start[c], start[c + 1]):
            f = items[e]
            a = faces[f, 0]
            b = faces[f, 1]
            _, d_new, _, _, _ = _project2(x[i, 0], x[i, 1], xn[a], xn[b])
            s_old, d_old, _, _, _ = _project2(p0, p1, xn[a], xn[b])
            if d_new * d_old >= 0.0:
                continue
            lam = d_old / (d_old - d_new)          # where the path meets the face line
            s_new = _project2(x[i, 0], x[i, 1], xn[a], xn[b])[0]
            s_hit = s_old + lam * (s_new - s_old)
            if 0.0 <= s_hit <= 1.0:
                count += 1
                break
    return count


# ----------------------------------------------------------------------------- driver
class Contact:
    """Penalty contact of the fluid particles against a set of structure faces.

    faces (nf, 2|3) index the interface node arrays passed to :meth:`compute`;
    two_sided (nf,) bool; node_mass (n_nodes,) [kg] (inf for fixed nodes) for the time-step
    bound; dx, h, c0 of the fluid for the defaults.
    """

    def __init__(self, faces, dim: int, dx: float, h: float, c0: float, cfg: ContactConfig | None = None,
                 two_sided=None, node_mass=None):
        self.cfg = cfg = cfg or ContactConfig()
        self.dim = dim
        self.faces = np.ascontiguousarray(faces, dtype=np.int64)
        nf = len(self.faces)
        self.two_sided = np.zeros(nf, dtype=np.bool_) if two_sided is None else \
            np.ascontiguousarray(np.broadcast_to(np.asarray(two_sided, dtype=np.bool_), (nf,)))
        self.hc = 0.5 * dx if cfg.thickness is None else float(cfg.thickness)
        self.omega = max(c0 / h, 2.0 * cfg.speed / self.hc) if cfg.omega is None else float(cfg.omega)
        self.depth = self.hc if cfg.depth is None else float(cfg.depth)
        if not (self.hc > 0 and self.omega > 0 and self.depth > 0 and cfg.damping >= 0 and 0 < cfg.cfl <= 1):
            raise ValueError(f"contact: thickness {self.hc!r} m, omega {self.omega!r} 1/s, depth {self.depth!r} m "
                             f"must be > 0, damping {cfg.damping!r} >= 0, cfl {cfg.cfl!r} in (0, 1]")
        self.w2 = self.omega ** 2
        self.zeta_w = 2.0 * cfg.damping * self.omega
        n_nodes = int(self.faces.max()) + 1 if nf else 0
        self.node_mass = np.full(n_nodes, np.inf) if node_mass is None else np.asarray(node_mass, dtype=float)
        self.grid = FaceGrid(self.faces, self.hc + 1e-12)
        # face neighbours along 2D chains (vertex regions): prev[f] ends where f starts
        self.prev = np.full(nf, -1, dtype=np.int64)
        self.nxt = np.full(nf, -1, dtype=np.int64)
        if dim == 2 and nf:
            start_of = {int(a): f for f, a in enumerate(self.faces[:, 0])}
            for f, b in enumerate(self.faces[:, 1]):
                g = start_of.get(int(b), -1)
                if g >= 0:
                    self.nxt[f] = g
                    self.prev[g] = f
        self.stats = np.zeros(4)
        self.ties = None
        self.crossings = 0

    # -- time step ------------------------------------------------------------------------
    def dt_limit(self, m_max: float, v_rel_max: float) -> float:
        """The contact bound of the module docstring [s]."""
        z = self.cfg.damping
        M = float(np.min(self.node_mass)) if self.node_mass.size else math.inf
        ratio = 0.0 if not math.isfinite(M) else m_max / max(M, 1e-300)
        dt = self.cfg.cfl * 2.0 / self.omega * (math.sqrt(1.0 + z * z) - z) / math.sqrt(1.0 + ratio)
        if v_rel_max > 0:
            dt = min(dt, 0.5 * self.hc / v_rel_max)
        return dt

    # -- tied contact ---------------------------------------------------------------------
    def tie(self, P, xn3: np.ndarray) -> int:
        """Tie the fluid particles within cfg.tie_dist of a face now (2D); returns their count."""
        if self.cfg.tie_dist <= 0:
            return 0
        if self.dim != 3 - 1:
            raise NotImplementedError("tied contact is implemented for 2D segments only")
        n = P.n_local
        fl = np.nonzero(P.kind[:n] == FLUID)[0]
        gids, fs, ss, ds = [], [], [], []
        for i in fl:
            best = None
            for f, (a, b) in enumerate(self.faces):
                s, d, nx, ny, L = _project2(P.x[i, 0], P.x[i, 1], xn3[a], xn3[b])
                if 0.0 <= s <= 1.0 and abs(d) < self.cfg.tie_dist and (best is None or abs(d) < abs(best[2])):
                    best = (f, s, d)
            if best is not None:
                gids.append(int(P.gid[i]))
                fs.append(best[0])
                ss.append(best[1])
                ds.append(best[2])
        self.ties = (np.array(gids, np.int64), np.array(fs, np.int64), np.array(ss), np.array(ds))
        self.row_of_gid = np.full(int(P.gid[:n].max()) + 1, -1, dtype=np.int64)
        return len(gids)

    # -- forces ---------------------------------------------------------------------------
    def compute(self, P, xn3, vn3, a_out, f_nodes, rows=None, dt_cross: float = 0.0, check: bool = True,
                k_nodes=None) -> None:
        """Contact accelerations of particle rows [r0, r1) (default all local rows) into
        a_out (added), reactions into f_nodes (added); xn3, vn3 (n_nodes, 3) node positions
        and velocities; dt_cross > 0 also counts crossings of the last drift (2D); check: stop
        (StabilityError) when a particle is 90 % of the way through the contact layer;
        k_nodes (n_nodes, 9), if given: the lumped contact stiffness of each node (added;
        sum over its active springs of w m_i omega_c^2 u u^T, row-major 3 x 3) [N/m]."""
        n = P.n_local
        r0, r1 = (0, n) if rows is None else rows
        if k_nodes is None:
            if getattr(self, "_k_scratch", None) is None or self._k_scratch.shape[0] != xn3.shape[0]:
                self._k_scratch = np.zeros((xn3.shape[0], 9))
            k_nodes = self._k_scratch
        self.grid.build(xn3, self.dim)
        g = self.grid
        self.stats[:] = 0.0
        if self.dim == 2:
            penalty_2d(P.x, P.v, P.m, P.kind, r0, r1, xn3, vn3, self.faces, self.two_sided, self.hc, self.depth,
                       self.w2, self.zeta_w, g.lo, g.inv_cell, g.ncell, g.start, g.items, a_out, f_nodes,
                       self.stats, self.prev, self.nxt, k_nodes)
        else:
            penalty_3d(P.x, P.v, P.m, P.kind, r0, r1, xn3, vn3, self.faces, self.two_sided, self.hc, self.depth,
                       self.w2, self.zeta_w, g.lo, g.inv_cell, g.ncell, g.start, g.items, a_out, f_nodes,
                       self.stats, k_nodes)
        if self.ties is not None and len(self.ties[0]):
            self.row_of_gid[:] = -1
            self.row_of_gid[P.gid[:n]] = np.arange(n)
            tg, tf, ts, td = self.ties
            tied_2d(P.x, P.v, P.m, self.row_of_gid, r0, r1, tg, tf, ts, td, xn3, vn3, self.faces,
                    self.w2, self.zeta_w, a_out, f_nodes, k_nodes)
        if check and self.stats[1] > 0.9 * (1.0 + self.depth / self.hc):
            raise StabilityError(
                f"contact: a particle penetrated {self.stats[1] * self.hc:.3e} m into a face (contact "
                f"thickness {self.hc:.3e} m, depth {self.depth:.3e} m); raise the contact 'speed' "
                f"(now {self.cfg.speed!r} m/s) or 'omega' (now {self.omega:.4g} 1/s)")
        if dt_cross > 0 and self.dim == 2:
            self.crossings += crossings_2d(P.x, P.v, P.kind, r0, r1, dt_cross, xn3, self.faces,
                                           g.lo, g.inv_cell, g.ncell, g.start, g.items)
