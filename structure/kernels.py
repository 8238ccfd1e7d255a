"""Numba kernels of the explicit structural solver: corotational internal forces and the
central-difference update. Flat float64 arrays in, results written into preallocated arrays.

Corotational formulation (Rankin & Brogan 1986; Crisfield 1990, "A consistent co-rotational
formulation for non-linear three-dimensional beam elements", CMAME 81; Felippa & Haugen
2005, CMAME 194): each element carries a frame E (columns e1 e2 e3) that follows its nodes.
The deformation in that frame is d = (local displacements relative to the initial local
coordinates, local nodal rotations theta_i = log(E^T R_i E0)); the local element forces are
f_l = K_l d and are rotated back, f_i = E f_l,i. A rigid motion leaves d = 0 exactly, so it
produces no internal force. Strains are small; the consistent projector is omitted (its
effect is of the order of the strain).

Global DOF layout: ``ndn`` DOFs per node, 3 in 2D (ux uy thz), 6 in 3D (ux uy uz thx thy thz);
rotations and angular velocities are spatial (global axes). Nodal rotations are kept as
angles (2D) or rotation matrices R (n,3,3) (3D).
"""
from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def wrap_angle(a):
    """Angle wrapped to (-pi, pi]."""
    return np.arctan2(np.sin(a), np.cos(a))


@njit(cache=True)
def rot_log(R, out):
    """Rotation vector theta with R = exp(skew(theta)) (inverse Rodrigues formula)."""
    c = 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)
    if c > 1.0:
        c = 1.0
    elif c < -1.0:
        c = -1.0
    ang = np.arccos(c)
    s = np.sin(ang)
    if s > 1e-8:
        k = 0.5 * ang / s
    else:
        k = 0.5 + ang * ang / 12.0
    out[0] = k * (R[2, 1] - R[1, 2])
    out[1] = k * (R[0, 2] - R[2, 0])
    out[2] = k * (R[1, 0] - R[0, 1])


@njit(cache=True)
def rot_exp_left(th0, th1, th2, R):
    """R <- exp(skew(theta)) R (Rodrigues formula), in place, no temporaries."""
    a2 = th0 * th0 + th1 * th1 + th2 * th2
    if a2 == 0.0:
        return
    a = np.sqrt(a2)
    if a > 1e-4:
        s = np.sin(a) / a
        c = (1.0 - np.cos(a)) / a2
    else:
        s = 1.0 - a2 / 6.0
        c = 0.5 - a2 / 24.0
    q00 = 1.0 - c * (th1 * th1 + th2 * th2)
    q11 = 1.0 - c * (th0 * th0 + th2 * th2)
    q22 = 1.0 - c * (th0 * th0 + th1 * th1)
    q01 = -s * th2 + c * th0 * th1
    q10 = s * th2 + c * th0 * th1
    q02 = s * th1 + c * th0 * th2
    q20 = -s * th1 + c * th0 * th2
    q12 = -s * th0 + c * th1 * th2
    q21 = s * th0 + c * th1 * th2
    for j in range(3):
        r0 = R[0, j]
        r1 = R[1, j]
        r2 = R[2, j]
        R[0, j] = q00 * r0 + q01 * r1 + q02 * r2
        R[1, j] = q10 * r0 + q11 * r1 + q12 * r2
        R[2, j] = q20 * r0 + q21 * r1 + q22 * r2


@njit(cache=True)
def _damping_local(K, e, d, d_prev, cd, out):
    """out = cd K_e (d - d_prev[e]): the stiffness-proportional damping force of element e's
    local deformation rate (cd = -beta / dt)."""
    n = out.shape[0]
    for i in range(n):
        fi = 0.0
        for j in range(n):
            fi += K[e, i, j] * (d[j] - d_prev[e, j])
        out[i] = cd * fi


@njit(cache=True)
def _rotate_add(f, base, E, fl, off):
    """f[base : base + 6] += (E fl[off : off + 3], E fl[off + 3 : off + 6]): a node's local
    force and moment in global axes (E: the element frame's axes as columns)."""
    for i in range(3):
        fx = 0.0
        mx = 0.0
        for k in range(3):
            fx += E[i, k] * fl[off + k]
            mx += E[i, k] * fl[off + 3 + k]
        f[base + i] += fx
        f[base + 3 + i] += mx


@njit(cache=True)
def _beam2d_add(f, a, b, c, s, l, fl):
    """A 2D beam's local end forces fl (6) into f at nodes a, b by the chord's cos c, sin s,
    with the shear forces (M1 + M2) / l of the current length written into fl first."""
    fl[1] = (fl[2] + fl[5]) / l
    fl[4] = -fl[1]
    f[3 * a + 0] += c * fl[0] - s * fl[1]
    f[3 * a + 1] += s * fl[0] + c * fl[1]
    f[3 * a + 2] += fl[2]
    f[3 * b + 0] += c * fl[3] - s * fl[4]
    f[3 * b + 1] += s * fl[3] + c * fl[4]
    f[3 * b + 2] += fl[5]


@njit(cache=True)
def beam2d_forces(conn, L0, beta0, K, x, th, f, energy, fl_out, d_out, d_prev, cd, fd):
    """2D corotational Euler-Bernoulli beam (Crisfield 1991, vol. 1, sec. 7.3).

    Local deformation d = (0, 0, th1 - alpha, l - L0, 0, th2 - alpha), alpha = beta - beta0
    the rigid rotation of the chord; f_l = K d, except the shear forces (M1 + M2) / l of the
    current length l (K has L0: the forces were then not the gradient of the strain energy, and
    their moment about a point did not vanish: 1.8 % of the end moments at 1 % strain), as
    d alpha / d w = 1 / l gives them (Crisfield 1991, sec. 7.3); global forces by the current
    chord angle beta.
    Adds into f (3n), writes energy (ne) = d.K d / 2, fl_out (ne, 6) = f_l and d_out (ne, 6) = d.
    Stiffness-proportional damping (cd = -beta / dt, 0: none): adds cd K (d - d_prev) into fd,
    rotated like f_l (the rate of the local deformation: a rigid motion is not damped).
    """
    d = np.zeros(6)
    for e in range(conn.shape[0]):
        a = conn[e, 0]
        b = conn[e, 1]
        dx = x[b, 0] - x[a, 0]
        dy = x[b, 1] - x[a, 1]
        l = np.sqrt(dx * dx + dy * dy)
        c = dx / l
        s = dy / l
        beta = np.arctan2(dy, dx)
        alpha = beta - beta0[e]
        d[2] = wrap_angle(th[a] - alpha)
        d[3] = l - L0[e]
        d[5] = wrap_angle(th[b] - alpha)
        en = 0.0
        for i in range(6):
            fi = 0.0
            for j in (2, 3, 5):
                fi += K[e, i, j] * d[j]
            fl_out[e, i] = fi
            en += 0.5 * fi * d[i]
        energy[e] = en
        _beam2d_add(f, a, b, c, s, l, fl_out[e])
        if cd != 0.0:  # d_out[e] is the scratch of the damping force until d goes in below
            g = d_out[e]
            _damping_local(K, e, d, d_prev, cd, g)
            _beam2d_add(fd, a, b, c, s, l, g)
        for i in range(6):
            d_out[e, i] = d[i]


@njit(cache=True)
def beam3d_forces(conn, L0, E0, K, x, R, f, energy, fl_out, d_out, d_prev, cd, fd):
    """3D corotational Euler-Bernoulli beam (Crisfield 1990, CMAME 81, sec. 3-4).

    Current frame: e1 = chord / l, q = (R_a + R_b) E0[:,1] / 2, e3 = e1 x q / |.|, e2 = e3 x e1.
    d = (0,0,0, theta_a, l - L0, 0, 0, theta_b), theta_i = log(E^T R_i E0); f_l = K d.
    Writes d_out (ne, 12) = d; stiffness damping cd K (d - d_prev) into fd (beam2d_forces).
    """
    E = np.empty((3, 3))
    Rl = np.empty((3, 3))
    RE0 = np.empty((3, 3))
    th = np.empty(3)
    d = np.zeros(12)
    q = np.empty(3)
    e3 = np.empty(3)
    for e in range(conn.shape[0]):
        a = conn[e, 0]
        b = conn[e, 1]
        c0 = x[b, 0] - x[a, 0]
        c1 = x[b, 1] - x[a, 1]
        c2 = x[b, 2] - x[a, 2]
        l = np.sqrt(c0 * c0 + c1 * c1 + c2 * c2)
        E[0, 0] = c0 / l
        E[1, 0] = c1 / l
        E[2, 0] = c2 / l
        for i in range(3):
            q[i] = 0.0
            for k in range(3):
                q[i] += 0.5 * (R[a, i, k] + R[b, i, k]) * E0[e, k, 1]
        e3[0] = E[1, 0] * q[2] - E[2, 0] * q[1]
        e3[1] = E[2, 0] * q[0] - E[0, 0] * q[2]
        e3[2] = E[0, 0] * q[1] - E[1, 0] * q[0]
        n3 = np.sqrt(e3[0] ** 2 + e3[1] ** 2 + e3[2] ** 2)
        for i in range(3):
            E[i, 2] = e3[i] / n3
        E[0, 1] = E[1, 2] * E[2, 0] - E[2, 2] * E[1, 0]
        E[1, 1] = E[2, 2] * E[0, 0] - E[0, 2] * E[2, 0]
        E[2, 1] = E[0, 2] * E[1, 0] - E[1, 2] * E[0, 0]
        for i in range(12):
            d[i] = 0.0
        d[6] = l - L0[e]
        for n in range(2):
            node = a if n == 0 else b
            for i in range(3):
                for j in range(3):
                    s = 0.0
                    for k in range(3):
                        s += R[node, i, k] * E0[e, k, j]
                    RE0[i, j] = s
            for i in range(3):
                for j in range(3):
                    s = 0.0
                    for k in range(3):
                        s += E[k, i] * RE0[k, j]
                    Rl[i, j] = s
            rot_log(Rl, th)
            d[6 * n + 3] = th[0]
            d[6 * n + 4] = th[1]
            d[6 * n + 5] = th[2]
        en = 0.0
        for i in range(12):
            fi = 0.0
            for j in range(12):
                fi += K[e, i, j] * d[j]
            fl_out[e, i] = fi
            en += 0.5 * fi * d[i]
        energy[e] = en
        _rotate_add(f, 6 * a, E, fl_out[e], 0)
        _rotate_add(f, 6 * b, E, fl_out[e], 6)
        if cd != 0.0:  # d_out[e] is the scratch of the damping force until d goes in below
            g = d_out[e]
            _damping_local(K, e, d, d_prev, cd, g)
            _rotate_add(fd, 6 * a, E, g, 0)
            _rotate_add(fd, 6 * b, E, g, 6)
        for i in range(12):
            d_out[e, i] = d[i]


@njit(cache=True)
def _tri_frame(x, n0, n1, n2, X0l, E, p, w, q):
    """Current frame E of a triangle (e3 normal, in-plane axes by the best-fit (polar)
    rotation of the current local coordinates p onto the initial ones X0l) and the current
    local coordinates p (3,2) relative to the centroid, expressed in E. Scratch: w (6,3), q (3,2)."""
    xc = w[0]
    a = w[1]
    b = w[2]
    e3 = w[3]
    e1 = w[4]
    e2 = w[5]
    for i in range(3):
        xc[i] = (x[n0, i] + x[n1, i] + x[n2, i]) / 3.0
    for i in range(3):
        a[i] = x[n1, i] - x[n0, i]
        b[i] = x[n2, i] - x[n0, i]
    e3[0] = a[1] * b[2] - a[2] * b[1]
    e3[1] = a[2] * b[0] - a[0] * b[2]
    e3[2] = a[0] * b[1] - a[1] * b[0]
    n3 = np.sqrt(e3[0] ** 2 + e3[1] ** 2 + e3[2] ** 2)
    na = np.sqrt(a[0] ** 2 + a[1] ** 2 + a[2] ** 2)
    for i in range(3):
        e1[i] = a[i] / na
        e3[i] = e3[i] / n3
    e2[0] = e3[1] * e1[2] - e3[2] * e1[1]
    e2[1] = e3[2] * e1[0] - e3[0] * e1[2]
    e2[2] = e3[0] * e1[1] - e3[1] * e1[0]
    for k in range(3):
        nk = n0 if k == 0 else (n1 if k == 1 else n2)
        s1 = 0.0
        s2 = 0.0
        for i in range(3):
            r = x[nk, i] - xc[i]
            s1 += r * e1[i]
            s2 += r * e2[i]
        q[k, 0] = s1
        q[k, 1] = s2
    # best-fit in-plane rotation phi: q_k ~ R(phi) X0l_k
    sc = 0.0
    ss = 0.0
    for k in range(3):
        sc += X0l[k, 0] * q[k, 0] + X0l[k, 1] * q[k, 1]
        ss += X0l[k, 0] * q[k, 1] - X0l[k, 1] * q[k, 0]
    phi = np.arctan2(ss, sc)
    c = np.cos(phi)
    s = np.sin(phi)
    for i in range(3):
        E[i, 0] = c * e1[i] + s * e2[i]
        E[i, 1] = -s * e1[i] + c * e2[i]
        E[i, 2] = e3[i]
    for k in range(3):
        p[k, 0] = c * q[k, 0] + s * q[k, 1]
        p[k, 1] = -s * q[k, 0] + c * q[k, 1]


@njit(cache=True)
def shell_forces(conn, X0l, E0, K, x, R, f, energy, d_out, d_prev, cd, fd):
    """Corotational flat-facet triangular shell (membrane P1 + Morley bending + drilling).

    d per node (u, v, 0, theta) with (u, v) = p - X0l, theta = log(E^T R_i E0) (Felippa &
    Haugen 2005, sec. 5); f_l = K d (18). Writes d_out (ne, 18) for the stress output;
    stiffness damping cd K (d - d_prev) into fd (beam2d_forces).
    """
    E = np.empty((3, 3))
    p = np.empty((3, 2))
    RE0 = np.empty((3, 3))
    Rl = np.empty((3, 3))
    th = np.empty(3)
    d = np.zeros(18)
    fl = np.zeros(18)
    w = np.empty((6, 3))
    q = np.empty((3, 2))
    for e in range(conn.shape[0]):
        n0 = conn[e, 0]
        n1 = conn[e, 1]
        n2 = conn[e, 2]
        _tri_frame(x, n0, n1, n2, X0l[e], E, p, w, q)
        for k in range(3):
            node = conn[e, k]
            d[6 * k + 0] = p[k, 0] - X0l[e, k, 0]
            d[6 * k + 1] = p[k, 1] - X0l[e, k, 1]
            d[6 * k + 2] = 0.0
            for i in range(3):
                for j in range(3):
                    s = 0.0
                    for m in range(3):
                        s += R[node, i, m] * E0[e, m, j]
                    RE0[i, j] = s
            for i in range(3):
                for j in range(3):
                    s = 0.0
                    for m in range(3):
                        s += E[m, i] * RE0[m, j]
                    Rl[i, j] = s
            rot_log(Rl, th)
            d[6 * k + 3] = th[0]
            d[6 * k + 4] = th[1]
            d[6 * k + 5] = th[2]
        en = 0.0
        for i in range(18):
            fi = 0.0
            for j in range(18):
                fi += K[e, i, j] * d[j]
            fl[i] = fi
            en += 0.5 * fi * d[i]
            d_out[e, i] = d[i]
        energy[e] = en
        for k in range(3):
            _rotate_add(f, 6 * conn[e, k], E, fl, 6 * k)
        if cd != 0.0:  # fl is free again once f has it: the damping force goes into it
            _damping_local(K, e, d, d_prev, cd, fl)
            for k in range(3):
                _rotate_add(fd, 6 * conn[e, k], E, fl, 6 * k)


@njit(cache=True)
def membrane_forces(conn, X0l, K, x, f, ndn, energy, d_out, d_prev, cd, fd):
    """Corotational P1 membrane triangle (no bending): d = (p - X0l) in the best-fit frame,
    f_l = K d (6); f adds E f_l at each node's first 3 DOFs (ndn DOFs per node); stiffness
    damping cd K (d - d_prev) into fd (beam2d_forces)."""
    E = np.empty((3, 3))
    p = np.empty((3, 2))
    d = np.zeros(6)
    fl = np.zeros(6)
    w = np.empty((6, 3))
    q = np.empty((3, 2))
    for e in range(conn.shape[0]):
        _tri_frame(x, conn[e, 0], conn[e, 1], conn[e, 2], X0l[e], E, p, w, q)
        for k in range(3):
            d[2 * k] = p[k, 0] - X0l[e, k, 0]
            d[2 * k + 1] = p[k, 1] - X0l[e, k, 1]
        en = 0.0
        for i in range(6):
            fi = 0.0
            for j in range(6):
                fi += K[e, i, j] * d[j]
            fl[i] = fi
            en += 0.5 * fi * d[i]
            d_out[e, i] = d[i]
        energy[e] = en
        for k in range(3):
            node = conn[e, k]
            for i in range(3):
                f[ndn * node + i] += E[i, 0] * fl[2 * k] + E[i, 1] * fl[2 * k + 1]
        if cd != 0.0:
            _damping_local(K, e, d, d_prev, cd, fl)
            for k in range(3):
                node = conn[e, k]
                for i in range(3):
                    fd[ndn * node + i] += E[i, 0] * fl[2 * k] + E[i, 1] * fl[2 * k + 1]


@njit(cache=True)
def pressure_forces(faces, x, dp, f, ndn):
    """Uniform pressure dp on closed triangle faces (outward normal by the right-hand rule):
    each node gets dp * (x1 - x0) x (x2 - x0) / 6. Returns the enclosed volume
    V = sum x0 . (x1 x x2) / 6 (divergence theorem) and the surface area."""
    V = 0.0
    area = 0.0
    for e in range(faces.shape[0]):
        a = faces[e, 0]
        b = faces[e, 1]
        c = faces[e, 2]
        u0 = x[b, 0] - x[a, 0]
        u1 = x[b, 1] - x[a, 1]
        u2 = x[b, 2] - x[a, 2]
        w0 = x[c, 0] - x[a, 0]
        w1 = x[c, 1] - x[a, 1]
        w2 = x[c, 2] - x[a, 2]
        n0 = u1 * w2 - u2 * w1
        n1 = u2 * w0 - u0 * w2
        n2 = u0 * w1 - u1 * w0
        area += 0.5 * np.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
        V += (x[a, 0] * (x[b, 1] * x[c, 2] - x[b, 2] * x[c, 1])
              + x[a, 1] * (x[b, 2] * x[c, 0] - x[b, 0] * x[c, 2])
              + x[a, 2] * (x[b, 0] * x[c, 1] - x[b, 1] * x[c, 0])) / 6.0
        for node in (a, b, c):
            f[ndn * node + 0] += dp * n0 / 6.0
            f[ndn * node + 1] += dp * n1 / 6.0
            f[ndn * node + 2] += dp * n2 / 6.0
    return V, area


@njit(cache=True)
def first_non_finite(a):
    """Index of the first non-finite entry of the flat array a, -1 if none."""
    for i in range(a.shape[0]):
        if not np.isfinite(a[i]):
            return i
    return -1


@njit(cache=True)
def scatter_add_scaled(nodes, f_local, scale, f, ndn):
    """f[ndn * nodes[k] + i] += scale * f_local[3 k + i], i < 3 (gathered nodal forces back
    into the global vector, in place)."""
    for k in range(nodes.shape[0]):
        for i in range(3):
            f[ndn * nodes[k] + i] += scale * f_local[3 * k + i]


@njit(cache=True)
def mass_scaled_norm2(nodes, f_local, m, free, ndn):
    """sum_k sum_{i<3} f_local[3 k + i]^2 / m[ndn nodes[k] + i] over the free DOFs (free == 1;
    a rigid body's and a prescribed DOF are not the nodes' to move): |M^(-1/2) a|^2 of a
    gathered nodal vector a (the gas stiffness's eigenvalue, airbag.py)."""
    s = 0.0
    for k in range(nodes.shape[0]):
        for i in range(3):
            j = ndn * nodes[k] + i
            if free[j] == 1.0:
                s += f_local[3 * k + i] * f_local[3 * k + i] / m[j]
    return s


@njit(cache=True)
def body_scaled_norm2(idx, f_local, x_local, cg, mass, I_min):
    """|F|^2 / M + |T|^2 / I_min of the nodal vector a on a rigid body's nodes idx (gathered
    numbering): F = sum a_k, T = sum (x_k - cg) x a_k, the body's share of |M^(-1/2) a|^2 (its
    translation, and its rotation bounded by the least principal inertia)."""
    F0 = F1 = F2 = T0 = T1 = T2 = 0.0
    for n in range(idx.shape[0]):
        k = idx[n]
        a0 = f_local[3 * k]
        a1 = f_local[3 * k + 1]
        a2 = f_local[3 * k + 2]
        r0 = x_local[k, 0] - cg[0]
        r1 = x_local[k, 1] - cg[1]
        r2 = x_local[k, 2] - cg[2]
        F0 += a0
        F1 += a1
        F2 += a2
        T0 += r1 * a2 - r2 * a1
        T1 += r2 * a0 - r0 * a2
        T2 += r0 * a1 - r1 * a0
    return (F0 * F0 + F1 * F1 + F2 * F2) / mass + (T0 * T0 + T1 * T1 + T2 * T2) / I_min


@njit(cache=True)
def central_difference(v, x, th, R, a_force, m, free, alpha, hk, dt, dim, du):
    """Central-difference (leap-frog) step, Belytschko, Liu & Moran, "Nonlinear Finite
    Elements for Continua and Structures", box 6.1:

    1. v(n+1/2) = [(1 - alpha hk/2) v(n-1/2) + hk f(n)/m] / (1 + alpha hk/2)
       (mass-proportional damping alpha [1/s] per DOF, time-centred; hk = t(n+1/2) - t(n-1/2) =
       (dt(n-1) + dt(n)) / 2, or dt/2 on the first step where v(0) is given); v = 0 where fixed;
    2. du = dt v(n+1/2); x(n+1) = x(n) + du (translations);
    3. rotations: 2D th += du_thz; 3D R <- exp(skew(du_th)) R (spatial angular velocity;
       isotropic nodal rotary inertia, so no gyroscopic term).

    ``free`` is 1.0 for integrated DOFs, 0.0 for fixed ones and -1.0 for DOFs whose v(n+1/2)
    was already set by the caller (prescribed motion, rigid-body nodes).
    """
    ndn = 3 if dim == 2 else 6
    n = x.shape[0]
    for i in range(v.shape[0]):
        fr = free[i]
        if fr > 0.0:
            c = 0.5 * alpha[i] * hk
            v[i] = ((1.0 - c) * v[i] + hk * a_force[i] / m[i]) / (1.0 + c)
        elif fr == 0.0:
            v[i] = 0.0
        du[i] = dt * v[i]
    for k in range(n):
        for i in range(dim):
            x[k, i] += du[ndn * k + i]
        if dim == 2:
            th[k] += du[3 * k + 2]
        else:
            rot_exp_left(du[6 * k + 3], du[6 * k + 4], du[6 * k + 5], R[k])


@njit(cache=True)
def energy_step(m_ke, v_old, v, alpha, free, first, hk, a_force, m, f_damp, du_prev,
                f_ext_prev, f_ext, f_react_prev, f_react, f_dmp_prev, f_dmp, wb):
    """Energy terms of one central-difference step at t(n).

    KE = sum m v(n-1/2) v(n+1/2) / 2 (first step: m v(0)^2 / 2) - with the strain energy it
    is exactly conserved by central difference for an undamped linear system. After a
    change of step size, wb = dt(n-1) / (dt(n-1) + dt(n)) != 1/2, the velocity at t(n) is
    interpolated in time, vb = (1 - wb) v(n-1/2) + wb v(n+1/2), and KE = m (vb^2 - (v(n+1/2)
    - v(n-1/2))^2 / 4) / 2 (the same as the product for wb = 1/2; in free fall the velocity at
    t(n) is exact and the balance keeps the method's offset m g^2 h^2 / 8);
    reactions of prescribed DOFs r = m (v+ - v-) / hk - a_force;
    damping force f_dmp = f_damp (stiffness part) - alpha m (v- + v+) / 2, the alpha part on
    integrated DOFs only (free > 0: on a prescribed DOF it is not applied, the reaction
    takes its place);
    work over the last step by the trapezoidal rule, dW = du(n-1) . (F(n-1) + F(n)) / 2.
    Writes f_react and f_dmp; returns (KE, dW_ext (external + reactions), dW_damp dissipated).
    """
    ke = 0.0
    dwe = 0.0
    dwd = 0.0
    for i in range(v.shape[0]):
        if first:
            ke += 0.5 * m_ke[i] * v_old[i] * v_old[i]
            vm = v_old[i]
        else:
            if wb == 0.5:
                ke += 0.5 * m_ke[i] * v_old[i] * v[i]
            else:
                vb = (1.0 - wb) * v_old[i] + wb * v[i]
                dv = 0.5 * (v[i] - v_old[i])
                ke += 0.5 * m_ke[i] * (vb * vb - dv * dv)
            vm = 0.5 * (v_old[i] + v[i])
        fr = free[i]
        if fr < 0.0 and m_ke[i] > 0.0:
            f_react[i] = m[i] * (v[i] - v_old[i]) / hk - a_force[i]
        else:
            f_react[i] = 0.0
        if fr > 0.0:
            f_dmp[i] = f_damp[i] - alpha[i] * m_ke[i] * vm
        else:  # prescribed / fixed: central_difference applies no alpha term there
            f_dmp[i] = f_damp[i]
        if not first:
            dwe += 0.5 * du_prev[i] * (f_ext_prev[i] + f_react_prev[i] + f_ext[i] + f_react[i])
            dwd -= 0.5 * du_prev[i] * (f_dmp_prev[i] + f_dmp[i])
    return ke, dwe, dwd
