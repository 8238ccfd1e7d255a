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
omega = omega_c sqrt(1 + m_i / M); leap-frog is stable for omega dt < 2, with damping for
dt < (2 / omega)(sqrt(1 + zeta_e^2) - zeta_e) (Belytschko, Liu & Moran, eq. 6.2.31), where
zeta_e = zeta sqrt(1 + m_i / M) is the damping ratio of that mode (the dashpot 2 zeta omega_c
m_i acts on the reduced mass m_i M / (m_i + M)), so with r = m_max / M_min

    dt <= cfl_c (2 / (omega_c sqrt(1 + r))) (sqrt(1 + zeta_e^2) - zeta_e),  zeta_e = zeta sqrt(1 + r),

and a particle may not cross the contact layer in one step: dt <= h_c / (2 v_rel,max).
Within these bounds an undamped bounce is elastic only to the leap-frog error of entering and
leaving the layer part-way through a step: over the entry phases the rebound speed is 0.94-1.06
of the impact speed at omega_c dt = 0.96 (kinetic energy +0.55 % on average), 0.97-1.03 at
0.48, 0.9985-1.0015 at 0.24 (tests/coupling/test_contact.py); the fluid's own step puts
omega_c dt at its cfl, 0.7 (the contact's own bound allows omega_c dt up to 2 cfl_c = 1):
lower either where single impacts must keep their energy.

Faces: 2D segments (a, b) with normal n = (t_y, -t_x) / |t|, t = b - a (the structure's
right-hand normal, pointing out of the structure, i.e. to the wet side); 3D triangles (a, b,
c) with n = (b - a) x (c - a) / |.|. A particle is in contact with a face when its
projection falls inside it (2D: 0 <= s < 1, half-open so that a particle over a shared node
counts once; within 1e-10 of a node shared by two faces on one line the two faces decide from
the same number, (p - x_node) . (t_f + t_g), since s rounds differently on each of them;
3D: all barycentric coordinates >= -1e-10, see below) and -depth < d < h_c.
One-sided faces push along +n only; two-sided faces (a flooded cabin's walls) push to the
particle's side, sign(d) n, with |d| in place of d.

Shared edges and vertices in 3D (the analogue of the half-open 2D interval): a projection on
an edge or a node lies in every triangle around it, so each candidate face gets a support,
the nodes whose barycentric coordinate exceeds the tolerance 1e-10 (3: inside, 2: on an
edge, 1: at a vertex), and a candidate is dropped when another candidate of the same plane
(push directions within ~0.1 deg) has a support containing it that is larger, or equal with
a smaller face id. A particle over a node, an edge or the inside of a flat (or smooth, at
the tie) surface is thus held by exactly one face with the same force, and the force is
continuous as it slides across an edge; round-off at the tolerance cannot count it twice
(the face that sees it inside wins over the one that sees it on the edge) nor drop it
(the closed, tolerant test). Faces at an angle (a concave crease) are not merged: in their
overlap both push, as in 2D.

Limitation (3D): there are no vertex / edge regions as in 2D (below). A particle above a
convex edge or corner, in the wedge between the normals of the faces that meet there,
projects outside all of them and feels no contact, so it can slip round a convex edge of a
body (and the force drops to 0 when it leaves a face over a convex edge). Concave creases
of smooth curved meshes give both faces' push in their (thin) overlap wedge.

Tied contact (paper section 2.2, "virtual spring elements"): particles within ``tie_dist``
of a face at t = 0 keep their face coordinate s0 and offset d0 and are pulled to the point
q(s0) + d0 n by springs of the same stiffness m_i omega_c^2 (and damping).

Convex corners and free ends (2D): a particle whose projection falls beyond the end node a of
face f (s < 0) and also beyond the face g that ends at a (s_g >= 1), or beyond a free end
(no such g), is in the vertex region of a: it gets the same penalty with d = |p - x_a| along
(p - x_a) / |p - x_a| (one-sided faces: only on the wet side, (p - x_a).(n_f + n_g) > 0); the
reaction goes to node a and is central, so force and moment stay conserved. Without it a
particle can slip round the corner of a box into the body.

Kernel completion behind one-sided faces (optional, :meth:`Contact.enable_completion`): the
fluid solver knows nothing of the structure, so a particle near a face sees a kernel cut off
at the face. On a lattice its SPH pressure force toward the missing side is 0.90 p_i / dx per
unit volume (cubic spline, h = 1.3 dx) instead of the 1 p_i / dx of a full kernel, so the
penalty contact of the first row carries only 0.9 of the fluid pressure there and a floating
box sinks until the pressure under it is 1 / 0.9 of Archimedes' on an ideal lattice (11 %
too deep; measured 12.5 % at dx = 0.025 and 5.9 % at 0.0125, where the first row packs more
densely).
The missing part of the kernel is filled with virtual points behind the face's wet surface
(the face line offset by h_c - dx/2 along n, i.e. where the particles' own volumes end):
layers k = 0, 1, ... at depths (k + 1/2) dx, one point per dx of face, each of area
(L / n_s) dx, kept only where their own face is the nearest one (a Voronoi cut at corners
and in bodies thinner than the layers). A virtual point v takes the density of the particle
and the wall pressure extrapolated hydrostatically from it (Adami, Hu & Adams 2012, J.
Comput. Phys. 231, eq. 27, pairwise and with the wall's acceleration neglected):

    p_v = p_i + rho_i g . (x_v - x_i),
    a_i -= A_v max(p_i + p_v, 0) / rho_i grad_i W_iv      (paper eq. 2, m_v = rho_i A_v)

(the pair term clipped at zero: the body pushes, never pulls, as the penalty term; p_v itself
is not clipped, so that the hydrostatic column stays consistent up to the waterline). The
reaction goes to the face's nodes with the weights of v's face coordinate plus the moment
couple, as above. The virtual points also take their share of the particle's continuity
equation (completion_2d). Status (benchmarks/coupled/README.md): at rest it balances the
first row (1 % of g instead of 1.75 g) and the hull carries the box's weight within 1.2 %,
but in the floating-box run the first row turns noisy and the box floats 8-13 % too high,
so it is off unless a scene enables it. Gradients inside q < q_c (the peak of |dW/dq|) are
held at the peak (Thomas & Couchman 1992, MNRAS 257) so that the push grows monotonically.

Search: a uniform grid of face bounding boxes (inflated by max(h_c, depth)), rebuilt every coupling
step: each particle looks only at the faces registered in its own cell; O(N + faces).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from fluid.kernels import KERNELS, SUPPORT, dw_dq, sigma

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
    end_thickness: float | None = None  #: contact thickness beyond a free end, along the face [m]; default thickness (round end)


def _check_config(cfg: ContactConfig) -> None:
    """Each field of cfg on its own (ValueError naming the field, its value and the allowed
    range); the end thickness against the thickness is checked once the default is known."""
    def bad(name, allowed):
        raise ValueError(f"contact: field {name!r} = {getattr(cfg, name)!r}; allowed: {allowed}")

    def num(name):
        val = getattr(cfg, name)
        try:
            return float(val)
        except (TypeError, ValueError):
            return math.nan
    for name in ("thickness", "omega", "depth", "end_thickness"):      # None: the scene default
        if getattr(cfg, name) is not None and not (math.isfinite(num(name)) and num(name) > 0):
            bad(name, "None or a finite number > 0 [m]" if name != "omega" else "None or a finite number > 0 [1/s]")
    for name, unit in (("speed", "m/s"), ("damping", "-"), ("tie_dist", "m")):
        if not (math.isfinite(num(name)) and num(name) >= 0):
            bad(name, f"a finite number >= 0 [{unit}]")
    if not 0 < num("cfl") <= 1:
        bad("cfl", "(0, 1]")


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


@njit(cache=True)
def _node_bbox(xn, nodes, lo, hi):
    """Bounding box of the nodes ``nodes`` of xn into lo, hi (3,)."""
    for d in range(3):
        lo[d] = 1e300
        hi[d] = -1e300
    for a in nodes:
        for d in range(3):
            lo[d] = min(lo[d], xn[a, d])
            hi[d] = max(hi[d], xn[a, d])


@njit(cache=True)
def _max_per_cell(start, nct):
    mx = 0
    for c in range(nct):
        mx = max(mx, start[c + 1] - start[c])
    return mx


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
        self._lo, self._hi = np.zeros(3), np.zeros(3)
        self.max_per_cell = 0  # the most faces in one cell (sizes the 3D candidate scratch)

    def build(self, xn3: np.ndarray, dim: int) -> None:
        f = self.faces
        lo, hi = self._lo, self._hi
        if f.size:
            _node_bbox(xn3, self.used, lo, hi)
        else:
            lo[:] = 0.0
            hi[:] = 0.0
        lo -= self.pad + 1e-12
        hi += self.pad + 1e-12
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
        self.max_per_cell = _max_per_cell(self.start, nct)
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


NODE_TOL = 1e-10   #: 2D: |s| or |1 - s| below this is at a face's end node (shared-node ownership)


@njit(cache=True, inline="always")
def _same_line(xn, faces, f, g) -> bool:
    """Faces f and g (g following f along the chain) on one line: unit tangents within
    SAME_PLANE."""
    tx = xn[faces[f, 1], 0] - xn[faces[f, 0], 0]
    ty = xn[faces[f, 1], 1] - xn[faces[f, 0], 1]
    ux = xn[faces[g, 1], 0] - xn[faces[g, 0], 0]
    uy = xn[faces[g, 1], 1] - xn[faces[g, 0], 1]
    return tx * ux + ty * uy > SAME_PLANE * math.sqrt((tx * tx + ty * ty) * (ux * ux + uy * uy))


@njit(cache=True, inline="always")
def _node_side(p0, p1, xn, faces, node, f, g) -> float:
    """(p - x_node) . (t_f + t_g) for the node shared by f (before it) and g (after it), unit
    tangents t: < 0 on f's side, >= 0 on g's. Both faces call it with (f, g) in this order, so
    they agree to the last bit."""
    tx = xn[faces[f, 1], 0] - xn[faces[f, 0], 0]
    ty = xn[faces[f, 1], 1] - xn[faces[f, 0], 1]
    lt = math.sqrt(tx * tx + ty * ty)
    ux = xn[faces[g, 1], 0] - xn[faces[g, 0], 0]
    uy = xn[faces[g, 1], 1] - xn[faces[g, 0], 1]
    lu = math.sqrt(ux * ux + uy * uy)
    return (p0 - xn[node, 0]) * (tx / lt + ux / lu) + (p1 - xn[node, 1]) * (ty / lt + uy / lu)


@njit(cache=True, inline="always")
def _react_2d(f_nodes, xn, a, b, s, px, py, Fx, Fy, nx, ny, L):
    """The reaction -F of a force F on a particle at p from face (a, b): at its point q(s) with
    the weights (1 - s, s), plus the couple that makes the moment exact: gamma = ((p - q) x
    F) / L, -gamma n on a and +gamma n on b."""
    qx = (1.0 - s) * xn[a, 0] + s * xn[b, 0]
    qy = (1.0 - s) * xn[a, 1] + s * xn[b, 1]
    g = ((px - qx) * Fy - (py - qy) * Fx) / L
    f_nodes[a, 0] -= (1.0 - s) * Fx + g * nx
    f_nodes[a, 1] -= (1.0 - s) * Fy + g * ny
    f_nodes[b, 0] -= s * Fx - g * nx
    f_nodes[b, 1] -= s * Fy - g * ny


@njit(cache=True)
def penalty_2d(x, v, m, kind, r0, r1, xn, vn, faces, two_sided, hc, depth, w2, zeta_w,
               lo, inv_cell, ncell, start, items, a_out, f_nodes, stats, prev, nxt, k_nodes, end_e=0.0,
               through=None, dt=0.0):
    """Penalty node-to-segment contact (module docstring) for rows r0 <= i < r1 (fluid
    kind only). Adds F_i / m_i to a_out[i] and -F_i to f_nodes (3 components, z = 0).
    stats: [0] contacts, [1] max delta / h_c, [2] particles behind a one-sided face,
    [3] sum of |F| [N]. Returns nothing; w2 = omega_c^2, zeta_w = 2 zeta omega_c.
    prev[f] / nxt[f]: the face ending at faces[f, 0] / starting at faces[f, 1] (-1: free end);
    vertex contacts (module docstring) add to stats[0] and stats[3] in _vertex_2d.
    k_nodes (n_nodes, 12): adds each active spring's stiffness m_i omega_c^2 u u^T to its nodes
    with the weights of q (columns 0-8; the lumped contact stiffness the sub-cycled structure
    uses) and m_i omega_c^2 u (u.v_i) (columns 9-11: the rate at which the particle's motion
    changes the force).
    end_e: half-thickness of a flat free end (_vertex_2d; 0: round ends).
    through (1,), if given: through[0] = max(through[0], delta / h_c) over the contacts with
    two-sided faces (the fraction of their layer crossed; their delta never exceeds h_c, so
    stats[1] cannot show a particle about to cross the mid-surface), 1 + d / h_c for one that
    crossed the face in the last drift of dt > 0 (x - tau v_rel, tau = d / v_rel,n < dt, on
    the face): a drift may be h_c / 2 long (Contact.dt_limit) and jump the band |d| < 0.1 h_c."""
    ncont = 0
    dmax2 = 0.0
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
            if dt > 0.0 and two_sided[f]:
                # crossed this face's line in the last drift, inside this face: seen here, not
                # only by the face it projects on now (near a shared node the crossing point
                # lies in the neighbour, which no longer holds the particle; penalty_3d)
                sc = min(max(s, 0.0), 1.0)
                wx = v[i, 0] - ((1.0 - sc) * vn[a, 0] + sc * vn[b, 0])
                wy = v[i, 1] - ((1.0 - sc) * vn[a, 1] + sc * vn[b, 1])
                wn = wx * nx + wy * ny
                dp = d - dt * wn
                if (dp > 0.0 and d < 0.0) or (dp < 0.0 and d > 0.0):
                    # at s - tau (w . t) / L^2, tau = d / w_n before now (t / L = (-n_y, n_x))
                    sh = s - (d / wn) * (ny * -wx + nx * wy) / L
                    if 0.0 <= sh <= 1.0:
                        dmax2 = max(dmax2, 1.0 + abs(d) / hc)
            # a node shared with a face on the same line: one decision for both faces, from
            # the same numbers (the half-open test on s rounds differently on each side)
            g = prev[f]
            h = nxt[f]
            if g >= 0 and -NODE_TOL < s < NODE_TOL and _same_line(xn, faces, g, f):
                if _node_side(x[i, 0], x[i, 1], xn, faces, a, g, f) < 0.0:
                    continue          # face g owns the node
                s = max(s, 0.0)
            elif h >= 0 and 1.0 - NODE_TOL < s < 1.0 + NODE_TOL and _same_line(xn, faces, f, h):
                if _node_side(x[i, 0], x[i, 1], xn, faces, b, f, h) >= 0.0:
                    continue          # face h owns the node
                s = min(s, 1.0 - 1e-16)
            if s < 0.0:
                _vertex_2d(i, f, a, nx, ny, x, v, m, xn, vn, faces, prev, two_sided, hc, w2, zeta_w,
                           a_out, f_nodes, stats, k_nodes, end_e)
                continue
            if s >= 1.0:
                if nxt[f] < 0:   # free end b: its vertex region
                    _vertex_2d(i, f, b, nx, ny, x, v, m, xn, vn, faces, prev, two_sided, hc, w2, zeta_w,
                               a_out, f_nodes, stats, k_nodes, end_e)
                continue
            sgn, d, touching, behind_face = _signed_gap(d, two_sided[f], hc, depth)
            if not touching:
                # one drift (<= h_c / 2, Contact.dt_limit) may carry a particle from in front of
                # the check's band past the layer's back (d <= -depth): seen only from where it
                # was one drift ago (d - dt v_rel,n > -depth), it counts as that deep
                if dt > 0.0 and not two_sided[f] and d <= -depth:
                    wx = v[i, 0] - ((1.0 - s) * vn[a, 0] + s * vn[b, 0])
                    wy = v[i, 1] - ((1.0 - s) * vn[a, 1] + s * vn[b, 1])
                    if d - dt * (wx * nx + wy * ny) > -depth:
                        dmax = max(dmax, (hc - d) / hc)
                continue
            if behind_face:
                behind += 1
            delta = hc - d
            ux = sgn * nx
            uy = sgn * ny
            wx = v[i, 0] - ((1.0 - s) * vn[a, 0] + s * vn[b, 0])
            wy = v[i, 1] - ((1.0 - s) * vn[a, 1] + s * vn[b, 1])
            vr = wx * ux + wy * uy
            if two_sided[f]:   # (a crossing of its line was tested above)
                dmax2 = max(dmax2, delta / hc)
            acc = w2 * delta - zeta_w * vr
            if acc <= 0.0:
                continue
            F = m[i] * acc
            a_out[i, 0] += acc * ux
            a_out[i, 1] += acc * uy
            Fx = F * ux
            Fy = F * uy
            _react_2d(f_nodes, xn, a, b, s, x[i, 0], x[i, 1], Fx, Fy, nx, ny, L)
            kk = m[i] * w2
            vu = v[i, 0] * ux + v[i, 1] * uy
            _add_k2(k_nodes, a, (1.0 - s) * kk, ux, uy, vu)
            _add_k2(k_nodes, b, s * kk, ux, uy, vu)
            ncont += 1
            fsum += abs(F)
            if delta / hc > dmax:
                dmax = delta / hc
    stats[0] += ncont
    stats[1] = max(stats[1], dmax)
    stats[2] += behind
    stats[3] += fsum
    if through is not None:
        through[0] = max(through[0], dmax2)

@njit(cache=True)
def _add_k2(k_nodes, a, k, ux, uy, vu):
    """k_nodes[a, :9] += k u u^T (2D entries of the row-major 3 x 3 tensor) and
    k_nodes[a, 9:] += k (u.v_i) u, vu = u.v_i (the particle's velocity along u)."""
    k_nodes[a, 0] += k * ux * ux
    k_nodes[a, 1] += k * ux * uy
    k_nodes[a, 3] += k * uy * ux
    k_nodes[a, 4] += k * uy * uy
    k_nodes[a, 9] += k * vu * ux
    k_nodes[a, 10] += k * vu * uy


@njit(cache=True)
def _vertex_2d(i, f, a, nx, ny, x, v, m, xn, vn, faces, prev, two_sided, hc, w2, zeta_w,
               a_out, f_nodes, stats, k_nodes, e):
    """Penalty against node a in its vertex region (module docstring). Called for face f with
    the particle beyond its node a (a = faces[f, 0], or a free end faces[f, 1]).

    At a free end, e > 0 makes the end flat instead of round: the face stands for a plate of
    half-thickness e on its mid-line (contact thickness hc = e + hc_end), cut square at node
    a; the gap is measured to that end, i.e. along the axis where |r.n| <= e and to its edge
    beyond; contact while the gap < hc_end = hc - e. The reaction at a gets the couple (on a
    and the face's other node) that conserves the moment, as for faces."""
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
    if not two_sided[f] and rx * mx + ry * my <= 0.0:
        return
    flat = g < 0 and e > 0.0
    if flat:
        o = faces[f, 1] if a == faces[f, 0] else faces[f, 0]
        tx = xn[a, 0] - xn[o, 0]
        ty = xn[a, 1] - xn[o, 1]
        L = math.sqrt(tx * tx + ty * ty)
        tx /= L
        ty /= L                     # outward axis at the end
        rt = rx * tx + ry * ty
        rn = rx * nx + ry * ny
        dn = abs(rn) - e
        sn = 1.0 if rn >= 0.0 else -1.0
        if dn <= 0.0:
            r = rt
            ux = tx
            uy = ty
        else:
            r = math.sqrt(rt * rt + dn * dn)
            if r <= 1e-12 * hc:
                return
            ux = (rt * tx + dn * sn * nx) / r
            uy = (rt * ty + dn * sn * ny) / r
        hce = hc - e
        if r >= hce or r <= 1e-12 * hc:
            return
    else:
        r = math.sqrt(rx * rx + ry * ry)
        hce = hc
        if r >= hc or r <= 1e-12 * hc:
            return
        ux = rx / r
        uy = ry / r
    vr = (v[i, 0] - vn[a, 0]) * ux + (v[i, 1] - vn[a, 1]) * uy
    acc = w2 * (hce - r) - zeta_w * vr
    if acc <= 0.0:
        return
    a_out[i, 0] += acc * ux
    a_out[i, 1] += acc * uy
    F = m[i] * acc
    f_nodes[a, 0] -= F * ux
    f_nodes[a, 1] -= F * uy
    if flat:
        # F is not along r: the couple -c n on a, +c n on o has the moment -r x F
        mz = rx * F * uy - ry * F * ux
        c = -mz / L * (tx * ny - ty * nx)
        f_nodes[a, 0] += c * nx
        f_nodes[a, 1] += c * ny
        f_nodes[o, 0] -= c * nx
        f_nodes[o, 1] -= c * ny
    _add_k2(k_nodes, a, m[i] * w2, ux, uy, v[i, 0] * ux + v[i, 1] * uy)
    stats[0] += 1
    stats[3] += abs(F)
    if (hce - r) / hce > stats[1]:
        stats[1] = (hce - r) / hce


BARY_TOL = 1e-10   #: |w| below this (relative) is on the edge / vertex (3D ownership, module docstring)
SAME_PLANE = 1.0 - 1e-6   #: u_f . u_g above this: faces f, g are one surface at a tie (3D ownership)


@njit(cache=True)
def penalty_3d(x, v, m, kind, r0, r1, xn, vn, faces, two_sided, hc, depth, w2, zeta_w,
               lo, inv_cell, ncell, start, items, a_out, f_nodes, stats, k_nodes, ci, cr, through=None, dt=0.0):
    """Penalty node-to-triangle contact; as penalty_2d with barycentric weights. The force is
    along n and p - q is along n, so force and moment are conserved without a couple.

    Ownership of shared edges and vertices (module docstring): every face whose closed
    triangle (w >= -BARY_TOL) holds the projection and whose gap is in contact is a candidate;
    its support is the set of its nodes with w > BARY_TOL (3 inside, 2 on an edge, 1 at a
    vertex). A candidate g is dropped when another candidate f of the same plane (u_f . u_g >
    SAME_PLANE) has a support containing g's, larger, or equal and f < g. So a particle over an
    edge or a node of a flat surface is held by exactly one face, and round-off at the
    tolerance cannot count it twice (the face that sees it inside wins). through: as in
    penalty_2d (two-sided faces)."""
    ncont = 0
    dmax2 = 0.0
    dmax = 0.0
    behind = 0
    fsum = 0.0
    # candidates of one particle (scratch of at least FaceGrid.max_per_cell rows, kept by
    # the caller): ci = (face, support node ids with -1 where not in it, support size),
    # cr = (barycentric weights, push direction sgn n, gap, 1 if behind a one-sided face)
    cf = ci[:, 0]
    cs = ci[:, 1:4]
    cn = ci[:, 4]
    cw = cr[:, 0:3]
    cu = cr[:, 3:6]
    cd = cr[:, 6]
    cb = cr[:, 7]
    for i in range(r0, r1):
        if kind[i] != FLUID:
            continue
        cx = int(math.floor((x[i, 0] - lo[0]) * inv_cell))
        cy = int(math.floor((x[i, 1] - lo[1]) * inv_cell))
        cz = int(math.floor((x[i, 2] - lo[2]) * inv_cell))
        if cx < 0 or cy < 0 or cz < 0 or cx >= ncell[0] or cy >= ncell[1] or cz >= ncell[2]:
            continue
        c = (cz * ncell[1] + cy) * ncell[0] + cx
        nc = 0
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
            if dt > 0.0 and two_sided[f]:
                # crossed this face's plane in the last drift, inside this face: seen here, not
                # only by the face it projects on now (near an edge the crossing point lies in
                # the neighbour, which no longer holds the particle: it was pushed on through)
                wx = v[i, 0] - (wa * vn[ia, 0] + wb * vn[ib, 0] + wc * vn[ic, 0])
                wy = v[i, 1] - (wa * vn[ia, 1] + wb * vn[ib, 1] + wc * vn[ic, 1])
                wz = v[i, 2] - (wa * vn[ia, 2] + wb * vn[ib, 2] + wc * vn[ic, 2])
                wn = wx * nx + wy * ny + wz * nz
                dp = d - dt * wn
                if (dp > 0.0 and d < 0.0) or (dp < 0.0 and d > 0.0):
                    tau = d / wn
                    hr1 = (rx - tau * wx) * e1x + (ry - tau * wy) * e1y + (rz - tau * wz) * e1z
                    hr2 = (rx - tau * wx) * e2x + (ry - tau * wy) * e2y + (rz - tau * wz) * e2z
                    hb = (d22 * hr1 - d12 * hr2) / den
                    hcc = (d11 * hr2 - d12 * hr1) / den
                    if hb >= -BARY_TOL and hcc >= -BARY_TOL and 1.0 - hb - hcc >= -BARY_TOL:
                        dmax2 = max(dmax2, 1.0 + abs(d) / hc)
            if wa < -BARY_TOL or wb < -BARY_TOL or wc < -BARY_TOL:
                continue
            sgn, d, touching, behind_face = _signed_gap(d, two_sided[f], hc, depth)
            if not touching:
                # past the layer's back in the last drift (penalty_2d): counts as that deep
                if dt > 0.0 and not two_sided[f] and d <= -depth:
                    vr = 0.0
                    vr += (v[i, 0] - (wa * vn[ia, 0] + wb * vn[ib, 0] + wc * vn[ic, 0])) * nx
                    vr += (v[i, 1] - (wa * vn[ia, 1] + wb * vn[ib, 1] + wc * vn[ic, 1])) * ny
                    vr += (v[i, 2] - (wa * vn[ia, 2] + wb * vn[ib, 2] + wc * vn[ic, 2])) * nz
                    if d - dt * vr > -depth:
                        dmax = max(dmax, (hc - d) / hc)
                continue
            cf[nc] = f
            cw[nc, 0] = wa
            cw[nc, 1] = wb
            cw[nc, 2] = wc
            cu[nc, 0] = sgn * nx
            cu[nc, 1] = sgn * ny
            cu[nc, 2] = sgn * nz
            cd[nc] = d
            cb[nc] = 1.0 if behind_face else 0.0
            ns = 0
            for k in range(3):
                if cw[nc, k] > BARY_TOL:
                    cs[nc, k] = faces[f, k]
                    ns += 1
                else:
                    cs[nc, k] = -1
            cn[nc] = ns
            nc += 1
        for j in range(nc):
            g = cf[j]
            dropped = False
            if nc > 1:
                for o in range(nc):
                    if o == j or cn[o] < cn[j] or (cn[o] == cn[j] and cf[o] > g):
                        continue
                    if cu[o, 0] * cu[j, 0] + cu[o, 1] * cu[j, 1] + cu[o, 2] * cu[j, 2] <= SAME_PLANE:
                        continue
                    sub = True
                    for k in range(3):
                        nd = cs[j, k]
                        if nd >= 0 and nd != cs[o, 0] and nd != cs[o, 1] and nd != cs[o, 2]:
                            sub = False
                    if sub:
                        dropped = True
                        break
            if dropped:
                continue
            ia = faces[g, 0]
            ib = faces[g, 1]
            ic = faces[g, 2]
            wa = cw[j, 0]
            wb = cw[j, 1]
            wc = cw[j, 2]
            if cb[j] != 0.0:
                behind += 1
            delta = hc - cd[j]
            vr = 0.0
            for k in range(3):
                vr += (v[i, k] - (wa * vn[ia, k] + wb * vn[ib, k] + wc * vn[ic, k])) * cu[j, k]
            if two_sided[g]:   # (a crossing of its plane was tested with the candidates)
                dmax2 = max(dmax2, delta / hc)
            acc = w2 * delta - zeta_w * vr
            if acc <= 0.0:
                continue
            F = m[i] * acc
            for k in range(3):
                uk = cu[j, k]
                a_out[i, k] += acc * uk
                f_nodes[ia, k] -= wa * F * uk
                f_nodes[ib, k] -= wb * F * uk
                f_nodes[ic, k] -= wc * F * uk
            kk = m[i] * w2
            vu = v[i, 0] * cu[j, 0] + v[i, 1] * cu[j, 1] + v[i, 2] * cu[j, 2]
            for k in range(3):
                for l in range(3):
                    ukl = kk * cu[j, k] * cu[j, l]
                    k_nodes[ia, 3 * k + l] += wa * ukl
                    k_nodes[ib, 3 * k + l] += wb * ukl
                    k_nodes[ic, 3 * k + l] += wc * ukl
                hk = kk * vu * cu[j, k]
                k_nodes[ia, 9 + k] += wa * hk
                k_nodes[ib, 9 + k] += wb * hk
                k_nodes[ic, 9 + k] += wc * hk
            ncont += 1
            fsum += abs(F)
            if delta / hc > dmax:
                dmax = delta / hc
    stats[0] += ncont
    stats[1] = max(stats[1], dmax)
    stats[2] += behind
    stats[3] += fsum
    if through is not None:
        through[0] = max(through[0], dmax2)


@njit(cache=True)
def _rows_by_gid(gid, n, row_of_gid):
    """row_of_gid[gid of row i] = i for the local rows, -1 for every other id."""
    row_of_gid[:] = -1
    for i in range(n):
        if gid[i] < row_of_gid.shape[0]:  # rows made after the ties (larger ids) hold no tie
            row_of_gid[gid[i]] = i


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
        _react_2d(f_nodes, xn, a, b, s, x[i, 0], x[i, 1], Fx, Fy, nx, ny, L)
        kk = m[i] * w2   # isotropic spring: k I with the weights of q
        k_nodes[a, 0] += (1.0 - s) * kk
        k_nodes[a, 4] += (1.0 - s) * kk
        k_nodes[b, 0] += s * kk
        k_nodes[b, 4] += s * kk
        k_nodes[a, 9] += (1.0 - s) * kk * v[i, 0]
        k_nodes[a, 10] += (1.0 - s) * kk * v[i, 1]
        k_nodes[b, 9] += s * kk * v[i, 0]
        k_nodes[b, 10] += s * kk * v[i, 1]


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


# ----------------------------------------------------------------------------- kernel completion
@njit(cache=True)
def _virtual_positions_2d(xn, faces, vf, vs, voff, vfrac, dl, xv, varea):
    """Current positions and areas of the virtual points (module docstring): point k of face
    vf[k] at q(vs[k]) + voff[k] n, area vfrac[k] L_f dl."""
    for k in range(vf.shape[0]):
        f = vf[k]
        a = faces[f, 0]
        b = faces[f, 1]
        tx = xn[b, 0] - xn[a, 0]
        ty = xn[b, 1] - xn[a, 1]
        L = math.sqrt(tx * tx + ty * ty)
        s = vs[k]
        xv[k, 0] = (1.0 - s) * xn[a, 0] + s * xn[b, 0] + voff[k] * ty / L
        xv[k, 1] = (1.0 - s) * xn[a, 1] + s * xn[b, 1] - voff[k] * tx / L
        xv[k, 2] = 0.0
        varea[k] = vfrac[k] * L * dl


@njit(cache=True)
def _point_grid_2d(xv, lo, inv_cell, ncx, ncy, start, items, fill):
    """Counting sort of the virtual points into the cells of a uniform 2D grid (CSR); fill
    (at least ncx ncy): the caller's scratch of the fill pointers (kept between calls: a
    copy of start here was an allocation every fluid step)."""
    nc = ncx * ncy
    for c in range(nc + 1):
        start[c] = 0
    for k in range(xv.shape[0]):
        cx = min(max(int(math.floor((xv[k, 0] - lo[0]) * inv_cell)), 0), ncx - 1)
        cy = min(max(int(math.floor((xv[k, 1] - lo[1]) * inv_cell)), 0), ncy - 1)
        start[cy * ncx + cx + 1] += 1
    for c in range(nc):
        start[c + 1] += start[c]
    for c in range(nc):
        fill[c] = start[c]
    for k in range(xv.shape[0]):
        cx = min(max(int(math.floor((xv[k, 0] - lo[0]) * inv_cell)), 0), ncx - 1)
        cy = min(max(int(math.floor((xv[k, 1] - lo[1]) * inv_cell)), 0), ncy - 1)
        c = cy * ncx + cx
        items[fill[c]] = k
        fill[c] += 1


@njit(cache=True)
def completion_2d(x, v, rho, p, m, kind, n, r0, r1, xv, vf, vs, varea, xn, vn, faces, kernel_id, h, snorm,
                  gx, gy, lo, inv_cell, ncx, ncy, start, items, dt, a_out, f_nodes, stats):
    """Kernel completion (module docstring) for fluid rows r0 <= i < r1: the pressure force of
    the virtual points within 2h into a_out, the reactions into f_nodes (weights of the
    point's face coordinate plus the couple that conserves the moment); stats[3] += |F|,
    stats[4] += the number of (particle, virtual point) pairs. With dt > 0 every fluid row
    0 <= i < n (all, so that ranks holding the same rows stay identical) also gets the
    virtual points' share of the continuity equation (paper eq. 1, m_v = rho_i A_v,
    v_v = the face velocity at q): rho_i += dt rho_i sum_v A_v (v_i - v_v) . grad_i W_iv.
    Without it the pressure of a particle squeezed against the face lags its approach and the
    pressure force pumps energy into the body (a floating box jumped out of the water)."""
    inv_h = 1.0 / h
    r2max = (SUPPORT * h) ** 2
    qc = 2.0 / 3.0 if kernel_id == 0 else 0.5       # where |dW/dq| peaks (cubic, Wendland C2)
    npair = 0
    fsum = 0.0
    for i in range(n):
        if kind[i] != FLUID:
            continue
        own = r0 <= i < r1
        if not own and dt <= 0.0:
            continue
        cx = int(math.floor((x[i, 0] - lo[0]) * inv_cell))
        cy = int(math.floor((x[i, 1] - lo[1]) * inv_cell))
        if cx < -1 or cy < -1 or cx > ncx or cy > ncy:
            continue
        ax = 0.0
        ay = 0.0
        drho = 0.0
        for ccy in range(max(cy - 1, 0), min(cy + 1, ncy - 1) + 1):
            for ccx in range(max(cx - 1, 0), min(cx + 1, ncx - 1) + 1):
                c = ccy * ncx + ccx
                for e in range(start[c], start[c + 1]):
                    k = items[e]
                    d0 = x[i, 0] - xv[k, 0]
                    d1 = x[i, 1] - xv[k, 1]
                    r2 = d0 * d0 + d1 * d1
                    if r2 >= r2max or r2 <= 1e-24 * h * h:
                        continue
                    r = math.sqrt(r2)
                    # grad_i W = F x_iv, |dW/dq| held at its maximum inside q_c (Thomas & Couchman
                    # 1992): the push must not weaken as a particle closes in on a point
                    F = dw_dq(kernel_id, max(r * inv_h, qc), snorm) * inv_h / r
                    f = vf[k]
                    a = faces[f, 0]
                    b = faces[f, 1]
                    s = vs[k]
                    if dt > 0.0:
                        u0 = v[i, 0] - (1.0 - s) * vn[a, 0] - s * vn[b, 0]
                        u1 = v[i, 1] - (1.0 - s) * vn[a, 1] - s * vn[b, 1]
                        drho += varea[k] * (u0 * d0 + u1 * d1) * F
                    if not own:
                        continue
                    pv = p[i] - rho[i] * (gx * d0 + gy * d1)     # hydrostatic extrapolation
                    coef = -varea[k] * max(p[i] + pv, 0.0) / rho[i] * F
                    if coef == 0.0:
                        continue
                    bx = coef * d0
                    by = coef * d1
                    ax += bx
                    ay += by
                    Fx = m[i] * bx
                    Fy = m[i] * by
                    tx = xn[b, 0] - xn[a, 0]
                    ty = xn[b, 1] - xn[a, 1]
                    L = math.sqrt(tx * tx + ty * ty)
                    nx = ty / L
                    ny = -tx / L
                    _react_2d(f_nodes, xn, a, b, s, x[i, 0], x[i, 1], Fx, Fy, nx, ny, L)
                    fsum += math.sqrt(Fx * Fx + Fy * Fy)
                    npair += 1
        a_out[i, 0] += ax
        a_out[i, 1] += ay
        rho[i] += dt * rho[i] * drho
    stats[3] += fsum
    stats[4] += npair


def virtual_points_2d(xn3, faces, two_sided, surf, dx, h):
    """Virtual points of the kernel completion (module docstring) in the configuration xn3:
    arrays (face, s, offset along n, share 1 / n_s of the face length), for one-sided faces;
    surf: offset of the wet surface from the face line along n [m]."""
    nl = int(math.ceil(SUPPORT * h / dx))
    fa, fb = xn3[faces[:, 0], :2], xn3[faces[:, 1], :2]
    t = fb - fa
    L = np.linalg.norm(t, axis=1)
    n = np.column_stack([t[:, 1], -t[:, 0]]) / L[:, None]
    cand = []
    for f in np.nonzero(~np.asarray(two_sided, dtype=bool))[0]:
        ns = max(1, int(round(L[f] / dx)))
        for j in range(ns):
            s = (j + 0.5) / ns
            for k in range(nl):
                cand.append((f, s, surf - (k + 0.5) * dx, 1.0 / ns, (k + 0.5) * dx))
    if not cand:
        return (np.zeros(0, np.int64), np.zeros(0), np.zeros(0), np.zeros(0))
    c = np.array(cand)
    f = c[:, 0].astype(np.int64)
    pos = fa[f] + c[:, 1:2] * t[f] + c[:, 2:3] * n[f]
    depth = c[:, 4]
    keep = np.ones(len(c), dtype=bool)
    tol = 1e-9 * dx
    for g in range(len(faces)):    # Voronoi cut: another face nearer (or the point in front of it)
        sg = ((pos - fa[g]) @ t[g]) / L[g] ** 2
        dg = (pos - fa[g]) @ n[g] - surf
        inside = (sg >= 0.0) & (sg <= 1.0) & (f != g)
        nearer = ((dg > -depth + tol) & (dg < SUPPORT * h)) | ((np.abs(dg + depth) <= tol) & (g < f))
        keep &= ~(inside & nearer)
    c = c[keep]
    return (c[:, 0].astype(np.int64), c[:, 1].copy(), c[:, 2].copy(), c[:, 3].copy())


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
        _check_config(cfg)
        self.hc = 0.5 * dx if cfg.thickness is None else float(cfg.thickness)
        if not (math.isfinite(self.hc) and self.hc > 0):
            raise ValueError(f"contact: default thickness 0.5 dx = {self.hc!r} m (dx {dx!r} m); allowed: a finite "
                             f"number > 0 (set field 'thickness')")
        self.omega = max(c0 / h, 2.0 * cfg.speed / self.hc) if cfg.omega is None else float(cfg.omega)
        if not (math.isfinite(self.omega) and self.omega > 0):
            raise ValueError(f"contact: default omega max(c0 / h, 2 speed / thickness) = {self.omega!r} 1/s (c0 "
                             f"{c0!r} m/s, h {h!r} m); allowed: a finite number > 0 (set field 'omega')")
        self.depth = self.hc if cfg.depth is None else float(cfg.depth)
        if cfg.end_thickness is not None and not float(cfg.end_thickness) <= self.hc:
            raise ValueError(f"contact: field 'end_thickness' = {cfg.end_thickness!r} m; allowed: "
                             f"(0, thickness {self.hc!r} m]")
        # a flat free end: the faces stand for a plate of half-thickness hc - end_thickness
        self.end_e = 0.0 if cfg.end_thickness is None else self.hc - float(cfg.end_thickness)
        self.w2 = self.omega ** 2
        self.zeta_w = 2.0 * cfg.damping * self.omega
        n_nodes = int(self.faces.max()) + 1 if nf else 0
        self.node_mass = np.full(n_nodes, np.inf) if node_mass is None else np.asarray(node_mass, dtype=float)
        # inflated by the farthest reach of a face: h_c in front, ``depth`` behind a one-sided face,
        # plus one drift (h_c / 2, dt_limit) behind it, where a particle that went past the
        # layer's back in one drift is still seen (penalty_2d)
        self.grid = FaceGrid(self.faces, max(self.hc, self.depth) + 0.5 * self.hc + 1e-12)
        self._ci, self._cr = np.zeros((0, 5), np.int64), np.zeros((0, 8))  # penalty_3d scratch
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
        self.stats = np.zeros(5)
        # the largest delta / h_c against a two-sided face in the last call (penalty_2d):
        # 1 at its mid-surface, where a particle goes over to the other side's push
        self.through = np.zeros(1)
        self.ties = None
        self.completion = None
        self.crossings = 0

    # -- time step ------------------------------------------------------------------------
    def dt_limit(self, m_max: float, v_rel_max: float) -> float:
        """The contact bound of the module docstring [s]."""
        z = self.cfg.damping
        M = float(np.min(self.node_mass)) if self.node_mass.size else math.inf
        ratio = 0.0 if not math.isfinite(M) else m_max / max(M, 1e-300)
        ze = z * math.sqrt(1.0 + ratio)        # the damping ratio of the two-mass mode
        # sqrt(1 + ze^2) - ze, without the cancellation at large ze
        dt = self.cfg.cfl * 2.0 / self.omega / (math.sqrt(1.0 + ze * ze) + ze) / math.sqrt(1.0 + ratio)
        if v_rel_max > 0:
            dt = min(dt, 0.5 * self.hc / v_rel_max)
        return dt

    # -- kernel completion ----------------------------------------------------------------
    def enable_completion(self, fluid_cfg, xn3: np.ndarray) -> int:
        """Fill the fluid kernel behind the one-sided faces with virtual points (module
        docstring), laid out in the configuration xn3 (n_nodes, 3); fluid_cfg: the fluid's
        FluidConfig (kernel, h, dx, gravity). Returns the number of virtual points (2D only)."""
        if self.dim != 2:
            raise NotImplementedError("kernel completion is implemented for 2D segments only")
        fc = fluid_cfg
        surf = self.hc - 0.5 * fc.dx            # the wet surface: where the particles' volumes end
        vf, vs, voff, vfrac = virtual_points_2d(np.asarray(xn3, dtype=float), self.faces, self.two_sided,
                                                surf, fc.dx, fc.h)
        kid = KERNELS[fc.kernel]
        g = np.asarray(fc.gvec, dtype=float)
        self.completion = dict(vf=vf, vs=vs, voff=voff, vfrac=vfrac, dl=float(fc.dx), h=float(fc.h), kid=kid,
                               snorm=sigma(kid, 2, fc.h), gx=float(g[0]), gy=float(g[1]),
                               xv=np.zeros((len(vf), 3)), area=np.zeros(len(vf)),
                               items=np.zeros(len(vf), np.int64), start=np.zeros(2, np.int64),
                               fill=np.zeros(1, np.int64))
        return len(vf)

    def _complete(self, P, xn3, vn3, a_out, f_nodes, r0, r1, dt) -> None:
        C = self.completion
        if not len(C["vf"]):
            return
        _virtual_positions_2d(xn3, self.faces, C["vf"], C["vs"], C["voff"], C["vfrac"], C["dl"], C["xv"], C["area"])
        xv = C["xv"]
        cell = SUPPORT * C["h"]
        lo = xv[:, :2].min(axis=0) - 1e-12
        nc = np.maximum(np.ceil((xv[:, :2].max(axis=0) - lo) / cell).astype(np.int64), 1)
        if C["start"].shape[0] < nc[0] * nc[1] + 1:
            C["start"] = np.zeros(nc[0] * nc[1] + 1, np.int64)
            C["fill"] = np.zeros(nc[0] * nc[1], np.int64)
        _point_grid_2d(xv, lo, 1.0 / cell, nc[0], nc[1], C["start"], C["items"], C["fill"])
        completion_2d(P.x, P.v, P.rho, P.p, P.m, P.kind, P.n_local, r0, r1, xv, C["vf"], C["vs"], C["area"], xn3,
                      vn3, self.faces, C["kid"], C["h"], C["snorm"], C["gx"], C["gy"], lo, 1.0 / cell, int(nc[0]),
                      int(nc[1]), C["start"], C["items"], float(dt), a_out, f_nodes, self.stats)

    # -- orientation ----------------------------------------------------------------------
    def wrong_side(self, P, xn3: np.ndarray):
        """Fluid particles on each side of the one-sided faces in the configuration xn3: arrays
        (behind, in front) (nf,) of the local fluid rows whose projection falls inside face f
        with -(h_c + depth) <= d < 0 (behind) or 0 <= d < h_c + depth (in front). A face
        oriented away from its water has its wet rows behind it. Each face looks only at the
        rows within its bounding sphere plus the reach (a k-d tree of the rows), so a large
        3D build does not scan every row per face."""
        from scipy.spatial import cKDTree
        n = P.n_local
        x = P.x[:n][P.kind[:n] == FLUID]
        nf = len(self.faces)
        behind = np.zeros(nf, np.int64)
        front = np.zeros(nf, np.int64)
        one = np.nonzero(~self.two_sided)[0]
        if not len(x) or not len(one):
            return behind, front
        reach = (self.hc + self.depth) * (1.0 + 1e-9)
        xn3 = np.asarray(xn3, dtype=float)
        corners = xn3[self.faces[one]]                      # (k, 2 or 3, 3)
        centre = corners.mean(axis=1)
        radius = np.sqrt(((corners - centre[:, None, :]) ** 2).sum(axis=2)).max(axis=1) + reach
        near = cKDTree(x).query_ball_point(centre, radius)
        for f, rows in zip(one, near):
            if not rows:
                continue
            r = x[rows] - xn3[self.faces[f, 0]]
            if self.dim == 2:
                t = xn3[self.faces[f, 1]] - xn3[self.faces[f, 0]]
                L2 = t[0] ** 2 + t[1] ** 2
                nrm = np.array([t[1], -t[0], 0.0]) / math.sqrt(L2)
                rt = r[:, :2] @ t[:2]
                inside = (rt >= 0.0) & (rt <= L2)
            else:
                e1 = xn3[self.faces[f, 1]] - xn3[self.faces[f, 0]]
                e2 = xn3[self.faces[f, 2]] - xn3[self.faces[f, 0]]
                nrm = np.cross(e1, e2)
                nrm /= np.linalg.norm(nrm)
                d11, d12, d22 = e1 @ e1, e1 @ e2, e2 @ e2
                r1, r2 = r @ e1, r @ e2
                den = d11 * d22 - d12 * d12
                wb = (d22 * r1 - d12 * r2) / den
                wc = (d11 * r2 - d12 * r1) / den
                inside = (wb >= -BARY_TOL) & (wc >= -BARY_TOL) & (1.0 - wb - wc >= -BARY_TOL)
            d = r @ nrm
            behind[f] = int(np.count_nonzero(inside & (d < 0.0) & (d >= -reach)))
            front[f] = int(np.count_nonzero(inside & (d >= 0.0) & (d < reach)))
        return behind, front

    def check_orientation(self, P, xn3: np.ndarray, what: str = "faces", reduce=None) -> None:
        """ValueError when one-sided faces have more fluid rows behind them than in front at
        the start (wrong_side): their normals point away from the water, and the contact would
        push the water through them (3D plate, dx 0.02 m, h_c 0.015 m: the first row went
        through to the dry side at 15 m/s with no message, and the run stopped later with
        'penetrated ...; raise the contact speed or omega'; with the default h_c = dx / 2 it
        stopped at once with that message). reduce: sums a vector over the fluid ranks (a
        decomposed fluid; every rank then decides alike)."""
        behind, front = self.wrong_side(P, xn3)
        if reduce is not None:
            tot = np.asarray(reduce(np.concatenate([behind, front]))).sum(axis=0).astype(np.int64)
            behind, front = tot[:len(behind)], tot[len(behind):]
        bad = np.nonzero((behind > 0) & (behind > front))[0]
        if not len(bad):
            return
        f = int(bad[np.argmax(behind[bad])])
        order = "(a, b) -> (b, a)" if self.dim == 2 else "(a, b, c) -> (a, c, b)"
        normal = "(t_y, -t_x), t = b - a" if self.dim == 2 else "(b - a) x (c - a)"
        raise ValueError(
            f"contact: {len(bad)} of {int(np.count_nonzero(~self.two_sided))} one-sided {what} have the water "
            f"behind them at the start ({int(behind[bad].sum())} particle-face pairs within h_c + depth = "
            f"{self.hc + self.depth:.3e} m behind, {int(front[bad].sum())} in front; face {f}: "
            f"{int(behind[f])} behind): their normals {normal} point away from the water, and the contact "
            f"would push it through them; allowed: normals into the water (reverse the node order "
            f"{order}), or two_sided for a structure wetted on both sides")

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
        self.row_of_gid = np.full(int(P.gid[:n].max()) + 1 if n else 0, -1, dtype=np.int64)
        return len(gids)

    # -- forces ---------------------------------------------------------------------------
    def check_penetration(self, deepest: float, through: float) -> None:
        """StabilityError when a particle is 90 % of the way through its contact layer:
        deepest (stats[1], delta / h_c) past 0.9 (1 + depth / h_c) (one-sided faces: the layer
        reaches ``depth`` behind the face), or through (delta / h_c against two-sided faces)
        past 0.9: their push changes sign at the mid-surface, so a particle that gets there
        is pushed on through the structure (at 8 m/s against omega_c h_c = 7.7 m/s it came
        out on the far side at 8.4 m/s and the run went on; review helper)."""
        # (a scene sets speed and omega from its own parameters: the advice names what a
        # command-line user can change too; a stress run's ring had turned inside out)
        advice = (f"raise the contact 'speed' (now {self.cfg.speed!r} m/s) or 'omega' (now {self.omega:.4g} 1/s) "
                  f"(ContactConfig; in a scene: a slower impact or a finer dx), or check that the structure "
                  f"has not collapsed under its load (a softer or lighter structure than it can carry)")
        if deepest > 0.9 * (1.0 + self.depth / self.hc):
            raise StabilityError(
                f"contact: a particle penetrated {deepest * self.hc:.3e} m into a face (contact "
                f"thickness {self.hc:.3e} m, depth {self.depth:.3e} m); {advice}")
        if through > 0.9:
            what = (f"crossed a two-sided face (now {(through - 1.0) * self.hc:.3e} m behind it)" if through > 1.0
                    else f"came within {(1.0 - through) * self.hc:.3e} m of a two-sided face, about to cross it")
            raise StabilityError(f"contact: a particle {what} (contact thickness {self.hc:.3e} m); {advice}")

    def compute(self, P, xn3, vn3, a_out, f_nodes, rows=None, dt_cross: float = 0.0, check: bool = True,
                k_nodes=None) -> None:
        """Contact accelerations of particle rows [r0, r1) (default all local rows) into
        a_out (added), reactions into f_nodes (added); xn3, vn3 (n_nodes, 3) node positions
        and velocities; dt_cross > 0 (the step just taken) also counts crossings of the last drift (2D) and adds
        the virtual points' continuity increment of the kernel completion; check: stop
        (StabilityError) when a particle is 90 % of the way through the contact layer;
        k_nodes (n_nodes, 12), if given: the lumped contact stiffness of each node (added;
        sum over its active springs of w m_i omega_c^2 u u^T, row-major 3 x 3) [N/m], then
        the sum of w m_i omega_c^2 u (u.v_i) [N/s] (coupling/coupled.py)."""
        n = P.n_local
        r0, r1 = (0, n) if rows is None else rows
        if k_nodes is None:
            if getattr(self, "_k_scratch", None) is None or self._k_scratch.shape[0] != xn3.shape[0]:
                self._k_scratch = np.zeros((xn3.shape[0], 12))
            k_nodes = self._k_scratch
        self.grid.build(xn3, self.dim)
        g = self.grid
        self.stats[:] = 0.0
        self.through[0] = 0.0
        if self.dim == 2:
            penalty_2d(P.x, P.v, P.m, P.kind, r0, r1, xn3, vn3, self.faces, self.two_sided, self.hc, self.depth,
                       self.w2, self.zeta_w, g.lo, g.inv_cell, g.ncell, g.start, g.items, a_out, f_nodes,
                       self.stats, self.prev, self.nxt, k_nodes, self.end_e, self.through, float(dt_cross))
        else:
            if self._ci.shape[0] < g.max_per_cell:
                self._ci = np.zeros((2 * g.max_per_cell, 5), np.int64)
                self._cr = np.zeros((2 * g.max_per_cell, 8))
            penalty_3d(P.x, P.v, P.m, P.kind, r0, r1, xn3, vn3, self.faces, self.two_sided, self.hc, self.depth,
                       self.w2, self.zeta_w, g.lo, g.inv_cell, g.ncell, g.start, g.items, a_out, f_nodes,
                       self.stats, k_nodes, self._ci, self._cr, self.through, float(dt_cross))
        if self.completion is not None:
            self._complete(P, xn3, vn3, a_out, f_nodes, r0, r1, dt_cross)
        if self.ties is not None and len(self.ties[0]):
            _rows_by_gid(P.gid, n, self.row_of_gid)
            tg, tf, ts, td = self.ties
            tied_2d(P.x, P.v, P.m, self.row_of_gid, r0, r1, tg, tf, ts, td, xn3, vn3, self.faces,
                    self.w2, self.zeta_w, a_out, f_nodes, k_nodes)
        if check:
            self.check_penetration(self.stats[1], self.through[0])
        if dt_cross > 0 and self.dim == 2:
            self.crossings += crossings_2d(P.x, P.v, P.kind, r0, r1, dt_cross, xn3, self.faces,
                                           g.lo, g.inv_cell, g.ncell, g.start, g.items)
