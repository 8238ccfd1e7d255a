"""Element matrices in each element's local frame, assembled with scikit-fem.

Every element group is assembled in ONE scikit-fem call on a mesh whose elements share no
nodes (each element placed in its own local coordinates); the element blocks are then read
back with ``basis.element_dofs`` and combined into the corotational element matrices.

Forms (small-strain linear elasticity, e.g. Zienkiewicz & Taylor, "The Finite Element
Method", vol. 2, ch. 1 (beams), 4 (plates), 7 (shells)):

- bar axial          a(u, v) = int EA u' v' dx                      (``ElementLineP1``)
- torsion            a(t, s) = int GJ t' s' dx                      (``ElementLineP1``)
- Euler-Bernoulli    a(w, v) = int EI w'' v'' dx                    (``ElementLineHermite``)
- plane stress       a(u, v) = int t C eps(u) : eps(v) dA, C = E/(1-nu^2)[(1-nu) I4 + nu I(x)I]
                                                                    (vector ``ElementTriP1``)
- Kirchhoff plate    a(w, v) = int D [(1-nu) w,ab v,ab + nu lap w lap v] dA,
                     D = E t^3 / (12 (1 - nu^2))                    (``ElementTriMorley``)

The Morley element's degrees of freedom are the vertex deflections and the normal slopes at
edge midpoints. The shell uses vertex rotations instead: the slope at the midpoint of edge
(a, b) is taken as the mean of the vertex slopes, s_ab = nu_ab . (g_a + g_b) / 2 with
g = grad w = (-theta_y, theta_x); this is exact for the quadratic fields the Morley element
represents, so the shell keeps Morley's constant-curvature patch test.

Lumped mass: HRZ (Hinton, Rock & Zienkiewicz 1976): the diagonal of the consistent mass,
scaled so that each translational direction carries the element mass.

Local DOF orders:
  beam 2D (6):   u1 w1 th1 u2 w2 th2
  beam 3D (12):  per node u v w thx thy thz (x along the beam)
  shell (18):    per node u v w thx thy thz (z normal to the facet)
  membrane (6):  per node u v
"""
from __future__ import annotations

import numpy as np
from skfem import (Basis, BilinearForm, ElementLineHermite, ElementLineP1, ElementTriMorley,
                   ElementTriP1, ElementVector, MeshLine, MeshTri)
from skfem.helpers import dd, ddot, dot, grad, sym_grad, trace


@BilinearForm
def _stiff_p1_line(u, v, w):
    return dot(grad(u), grad(v))


@BilinearForm
def _mass(u, v, w):
    return u * v


@BilinearForm
def _stiff_hermite(u, v, w):
    return dd(u)[0, 0] * dd(v)[0, 0]


def _blocks(A, basis) -> np.ndarray:
    """Element blocks (ne, k, k) of a matrix assembled on a mesh whose elements share no DOF."""
    A = A.tocsr()
    dofs = basis.element_dofs  # (k, ne)
    k, ne = dofs.shape
    r = np.broadcast_to(dofs.T[:, :, None], (ne, k, k)).ravel()
    c = np.broadcast_to(dofs.T[:, None, :], (ne, k, k)).ravel()
    return np.asarray(A[r, c]).reshape(ne, k, k)


def _line_mesh(L0: np.ndarray) -> MeshLine:
    """Disconnected 1D mesh: element e spans [0, L0[e]] with its own two nodes."""
    ne = L0.size
    p = np.zeros(2 * ne)
    p[1::2] = L0
    t = np.vstack([np.arange(0, 2 * ne, 2), np.arange(1, 2 * ne, 2)])
    return MeshLine(p, t)


def line_blocks(L0: np.ndarray):
    """Unit-coefficient 1D blocks for elements of lengths L0.

    Returns (Kp1 (ne,2,2) of int u'v', Mp1 (ne,2,2) of int uv,
             Kh (ne,4,4) of int w''v'', Mh (ne,4,4) of int wv), Hermite order w1 w1' w2 w2'.
    """
    L0 = np.asarray(L0, dtype=float)
    m = _line_mesh(L0)
    b1 = Basis(m, ElementLineP1())
    bh = Basis(m, ElementLineHermite())
    Kp1 = _blocks(_stiff_p1_line.assemble(b1), b1)
    Mp1 = _blocks(_mass.assemble(b1), b1)
    Kh = _blocks(_stiff_hermite.assemble(bh), bh)
    Mh = _blocks(_mass.assemble(bh), bh)
    # the element's first node must be the local node at x = 0
    assert np.allclose(m.p[0, m.t[0]], 0.0)
    return Kp1, Mp1, Kh, Mh


def hrz(Mc: np.ndarray, trans: list[int], total: np.ndarray) -> np.ndarray:
    """HRZ lumping of consistent blocks Mc (ne,k,k): diag scaled so sum(diag[trans]) = total."""
    d = np.einsum("eii->ei", Mc).copy()
    s = total / d[:, trans].sum(axis=1)
    return d * s[:, None]


def beam2d_local(L0, EA, EI, rhoA):
    """Local stiffness (ne,6,6) and HRZ lumped mass (ne,6) of 2D Euler-Bernoulli beams."""
    L0 = np.asarray(L0, dtype=float)
    ne = L0.size
    Kp1, Mp1, Kh, Mh = line_blocks(L0)
    K = np.zeros((ne, 6, 6))
    ia = [0, 3]           # axial u1, u2
    ib = [1, 2, 4, 5]     # bending w1 th1 w2 th2 (th = w')
    for a in range(2):
        for b in range(2):
            K[:, ia[a], ia[b]] = EA * Kp1[:, a, b]
    for a in range(4):
        for b in range(4):
            K[:, ib[a], ib[b]] = EI * Kh[:, a, b]
    m_ax = hrz(rhoA * Mp1, [0, 1], rhoA * L0)
    m_b = hrz(rhoA * Mh, [0, 2], rhoA * L0)
    M = np.zeros((ne, 6))
    M[:, 0], M[:, 3] = m_ax[:, 0], m_ax[:, 1]
    M[:, 1], M[:, 2], M[:, 4], M[:, 5] = m_b[:, 0], m_b[:, 1], m_b[:, 2], m_b[:, 3]
    return K, M


def beam3d_local(L0, EA, GJ, EIy, EIz, rhoA, rhoIp):
    """Local stiffness (ne,12,12) and lumped mass (ne,12) of 3D Euler-Bernoulli beams.

    Bending in x-y: (v, thz) with thz = v'; in x-z: (w, thy) with thy = -w'.
    Rotary inertia per node is isotropic (one value for the three axes, as explicit codes
    use): the larger of the HRZ bending value rho A L^3/78 and the torsional rho Ip L / 2.
    Where the bending value is the larger, the twist sees that inertia and its frequencies come
    out low (a review helper's 20 x 30 mm cantilever of 10 elements: first torsion 2,781 rad/s
    against 4,282, 35 % low); bending and axial modes are unaffected.
    """
    L0 = np.asarray(L0, dtype=float)
    ne = L0.size
    Kp1, Mp1, Kh, Mh = line_blocks(L0)
    K = np.zeros((ne, 12, 12))
    ax = [0, 6]
    tor = [3, 9]
    bxy, sxy = [1, 5, 7, 11], np.array([1.0, 1.0, 1.0, 1.0])
    bxz, sxz = [2, 4, 8, 10], np.array([1.0, -1.0, 1.0, -1.0])
    for a in range(2):
        for b in range(2):
            K[:, ax[a], ax[b]] = EA * Kp1[:, a, b]
            K[:, tor[a], tor[b]] = GJ * Kp1[:, a, b]
    for a in range(4):
        for b in range(4):
            K[:, bxy[a], bxy[b]] = EIz * Kh[:, a, b] * sxy[a] * sxy[b]
            K[:, bxz[a], bxz[b]] = EIy * Kh[:, a, b] * sxz[a] * sxz[b]
    m_t = hrz(rhoA * Mh, [0, 2], rhoA * L0)          # w1 w1' w2 w2'
    m_tor = hrz(rhoIp * Mp1, [0, 1], rhoIp * L0)     # polar inertia per node
    M = np.zeros((ne, 12))
    for n in range(2):
        M[:, 6 * n:6 * n + 3] = m_t[:, 2 * n][:, None]
        M[:, 6 * n + 3:6 * n + 6] = np.maximum(m_t[:, 2 * n + 1], m_tor[:, n])[:, None]
    return K, M


def _tri_mesh(xy: np.ndarray) -> tuple[MeshTri, np.ndarray]:
    """Disconnected triangle mesh from local coordinates xy (ne,3,2); returns mesh and the
    permutation perm (3,ne) with skfem local vertex k of element e = our node perm[k, e]."""
    ne = xy.shape[0]
    p = xy.reshape(3 * ne, 2).T.copy()
    t = np.arange(3 * ne).reshape(ne, 3).T.copy()
    m = MeshTri(p, t)
    perm = m.t - 3 * np.arange(ne)[None, :]
    return m, perm


def membrane_local(xy, E, nu, t):
    """Plane-stress P1 stiffness (ne,6,6) in order u1 v1 u2 v2 u3 v3, and the constant
    strain-displacement matrices B (ne,3,6) (eps_xx, eps_yy, gamma_xy) and areas (ne,)."""
    m, perm = _tri_mesh(xy)
    e = ElementVector(ElementTriP1())
    basis = Basis(m, e)
    lam = E * nu / (1.0 - nu ** 2) * t
    mu = E / (2.0 * (1.0 + nu)) * t

    @BilinearForm
    def plane_stress(u, v, w):
        eu, ev = sym_grad(u), sym_grad(v)
        return 2.0 * mu * ddot(eu, ev) + lam * trace(eu) * trace(ev)

    Kb = _blocks(plane_stress.assemble(basis), basis)
    ne = xy.shape[0]
    # map skfem element dofs to our order (node, component)
    nod = basis.nodal_dofs  # (2, npoints)
    order = np.empty((ne, 6), dtype=np.int64)
    edofs = basis.element_dofs.T  # (ne, 6)
    for n in range(3):
        for c in range(2):
            g = nod[c, 3 * np.arange(ne) + n]
            order[:, 2 * n + c] = np.argmax(edofs == g[:, None], axis=1)
    K = np.take_along_axis(np.take_along_axis(Kb, order[:, :, None], 1), order[:, None, :], 2)
    # constant-strain B and area, directly from the P1 gradients
    x, y = xy[:, :, 0], xy[:, :, 1]
    A2 = (x[:, 1] - x[:, 0]) * (y[:, 2] - y[:, 0]) - (x[:, 2] - x[:, 0]) * (y[:, 1] - y[:, 0])
    bx = np.stack([y[:, 1] - y[:, 2], y[:, 2] - y[:, 0], y[:, 0] - y[:, 1]], 1) / A2[:, None]
    by = np.stack([x[:, 2] - x[:, 1], x[:, 0] - x[:, 2], x[:, 1] - x[:, 0]], 1) / A2[:, None]
    B = np.zeros((ne, 3, 6))
    B[:, 0, 0::2] = bx
    B[:, 1, 1::2] = by
    B[:, 2, 0::2] = by
    B[:, 2, 1::2] = bx
    return K, B, 0.5 * A2


def plate_local(xy, E, nu, t, gamma=1.0):
    """Morley plate stiffness mapped to vertex DOFs (w, thx, thy): (ne,9,9), and the constant
    curvature matrices Bk (ne,3,9) (kxx, kyy, 2kxy) with kappa = -grad grad w.

    The mapped element alone has 3 zero-energy modes besides the rigid ones (vertex rotations
    enter only through edge means), which form checkerboard mechanisms on a mesh. They are
    removed by a discrete-Kirchhoff penalty tying each vertex slope g_i to the slope of the
    element's Morley field there: energy gamma D sum_i |g_i - grad w_M(x_i)|^2 / 2. It
    vanishes for every quadratic w (so the constant-curvature patch test is kept) and is
    O(h^2) relative to the bending energy for smooth fields."""
    m, perm = _tri_mesh(xy)
    ne = xy.shape[0]
    D = E * t ** 3 / (12.0 * (1.0 - nu ** 2))

    @BilinearForm
    def kirchhoff(u, v, w):
        hu, hv = dd(u), dd(v)
        return D * ((1.0 - nu) * ddot(hu, hv) + nu * trace(hu) * trace(hv))

    basis = Basis(m, ElementTriMorley())
    Km = _blocks(kirchhoff.assemble(basis), basis)  # order: 3 vertex w (skfem local), 3 edges
    # edge midpoints in reference coordinates for skfem local edges (0,1), (1,2), (0,2)
    Xq = np.array([[0.5, 0.5, 0.0], [0.0, 0.5, 0.5]])
    bq = Basis(m, ElementTriMorley(), quadrature=(Xq, np.ones(3) / 6.0))
    edges = ((0, 1), (1, 2), (0, 2))
    T = np.zeros((ne, 6, 9))  # Morley dofs (skfem order) <- our (w, thx, thy) per our node
    for k in range(3):
        T[np.arange(ne), k, 3 * perm[k]] = 1.0
    for k, (a, b) in enumerate(edges):
        g = bq.basis[3 + k][0].grad[:, :, k]  # (2, ne): = unit normal nu_k of the dof
        nrm = np.sqrt((g ** 2).sum(axis=0))
        if not np.allclose(nrm, 1.0, atol=1e-8):
            raise RuntimeError("unexpected ElementTriMorley edge-dof convention")
        for node in (perm[a], perm[b]):
            # s = nu . g_node / 2, g = (-thy, thx)
            T[np.arange(ne), 3 + k, 3 * node + 1] += 0.5 * g[1]
            T[np.arange(ne), 3 + k, 3 * node + 2] += -0.5 * g[0]
    K = np.einsum("eai,eab,ebj->eij", T, Km, T)
    # discrete-Kirchhoff penalty: r_i = g_i - grad w_M(x_i) at the 3 vertices
    Xv = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    bv = Basis(m, ElementTriMorley(), quadrature=(Xv, np.ones(3) / 6.0))
    G = np.zeros((ne, 3, 2, 6))  # vertex (skfem local), component, Morley dof
    for k in range(6):
        G[:, :, :, k] = np.transpose(bv.basis[k][0].grad, (1, 2, 0))
    GT = np.einsum("eqck,ekj->eqcj", G, T)
    for q in range(3):
        Bq = -GT[:, q]  # (ne, 2, 9)
        node = perm[q]
        Bq[np.arange(ne), 0, 3 * node + 2] += -1.0  # g_x = -thy
        Bq[np.arange(ne), 1, 3 * node + 1] += 1.0   # g_y = thx
        K += gamma * D * np.einsum("eci,ecj->eij", Bq, Bq)
    # curvature of the Morley field (constant): kappa = -[w_xx, w_yy, 2 w_xy]
    H = np.zeros((ne, 3, 6))
    for k in range(6):
        h = basis.basis[k][0].hess[:, :, :, 0]  # (2, 2, ne)
        H[:, 0, k], H[:, 1, k], H[:, 2, k] = -h[0, 0], -h[1, 1], -2.0 * h[0, 1]
    Bk = np.einsum("eak,ekj->eaj", H, T)
    return K, Bk


def drill_local(xy, G, t, alpha, area):
    """Drilling stabilisation (ne,9,9) on (u, v, thz) per node (order u1 v1 t1 u2 v2 t2 ...):
    energy 1/2 alpha G t A / 3 sum_i (thz_i - omega)^2, omega = (v,x - u,y)/2 the P1 in-plane
    rotation (zero for rigid motion; cf. Hughes & Brezzi 1989 drilling rotations)."""
    ne = xy.shape[0]
    x, y = xy[:, :, 0], xy[:, :, 1]
    A2 = 2.0 * area
    bx = np.stack([y[:, 1] - y[:, 2], y[:, 2] - y[:, 0], y[:, 0] - y[:, 1]], 1) / A2[:, None]
    by = np.stack([x[:, 2] - x[:, 1], x[:, 0] - x[:, 2], x[:, 1] - x[:, 0]], 1) / A2[:, None]
    bw = np.zeros((ne, 9))
    bw[:, 0::3] = -0.5 * by
    bw[:, 1::3] = 0.5 * bx
    K = np.zeros((ne, 9, 9))
    k = alpha * G * t * area / 3.0
    for i in range(3):
        r = -bw.copy()
        r[:, 3 * i + 2] += 1.0
        K += k[:, None, None] * r[:, :, None] * r[:, None, :]
    return K


def shell_local(xy, E, nu, t, drill, gamma=1.0):
    """Flat-facet shell: (ne,18,18) stiffness, membrane B (ne,3,6), curvature Bk (ne,3,9), area."""
    ne = xy.shape[0]
    Km, Bm, area = membrane_local(xy, E, nu, t)
    Kb, Bk = plate_local(xy, E, nu, t, gamma)
    Kd = drill_local(xy, E / (2.0 * (1.0 + nu)), t, drill, area)
    K = np.zeros((ne, 18, 18))
    im = np.array([6 * n + c for n in range(3) for c in (0, 1)])
    ib = np.array([6 * n + c for n in range(3) for c in (2, 3, 4)])
    idr = np.array([6 * n + c for n in range(3) for c in (0, 1, 5)])
    K[:, im[:, None], im[None, :]] += Km
    K[:, ib[:, None], ib[None, :]] += Kb
    K[:, idr[:, None], idr[None, :]] += Kd
    return K, Bm, Bk, area
