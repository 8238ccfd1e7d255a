"""Element groups: one section, connectivity, local matrices, corotational kernels.

Each group offers
- ``forces(x, th, R, f, cd=0, fd=None)``: add internal forces at the current configuration
  into f, keep the local deformation in ``d``; with cd = -beta / dt != 0 also add the
  stiffness-proportional damping force cd K (d - d_prev) of the local deformation rate into
  fd (a rigid motion is not damped); ``d_prev`` is the owner's to update after a step;
- ``energy``: strain energy per element (after ``forces``);
- ``lumped_mass()``: (ne, k) lumped element masses on the element's global DOFs ``dofs``;
- ``global_blocks()``: element stiffness in global axes at the initial configuration,
  (ne, k, k), on ``dofs`` (ne, k) (for modal and static analysis);
- ``omega_max()``: the largest natural frequency of each element alone with its lumped mass;
- ``cell_block()`` and ``stress()``: meshio cells and a per-element stress measure.
"""
from __future__ import annotations

import numpy as np

from . import assembly, kernels
from .sections import BeamSection, MembraneSection, ShellSection, StructureInputError


def _check_conn(what: str, conn, n_nodes: int, k: int) -> np.ndarray:
    conn = np.ascontiguousarray(conn, dtype=np.int64)
    if conn.ndim != 2 or conn.shape[1] != k or conn.shape[0] == 0:
        raise StructureInputError(f"{what}: field 'connectivity' has shape {conn.shape}; allowed: (ne >= 1, {k})")
    if conn.min() < 0 or conn.max() >= n_nodes:
        raise StructureInputError(f"{what}: field 'connectivity' references node {int(conn.max())}; "
                                  f"allowed: 0..{n_nodes - 1}")
    return conn


def _node_dofs(conn, ndn, comps):
    return (conn[:, :, None] * ndn + np.asarray(comps)[None, None, :]).reshape(conn.shape[0], -1)


def _omega_max(K, m):
    """sqrt of the largest eigenvalue of M^-1/2 K M^-1/2 per element (ne,)."""
    s = 1.0 / np.sqrt(m)
    A = K * s[:, :, None] * s[:, None, :]
    return np.sqrt(np.maximum(np.linalg.eigvalsh(A)[:, -1], 0.0))


def _frame_from_triangle(X):
    """Initial frame (3,3) (columns e1 along edge 01, e3 normal) and local coordinates
    (3,2) relative to the centroid, for a triangle X (3,3)."""
    a, b = X[1] - X[0], X[2] - X[0]
    e3 = np.cross(a, b)
    area2 = np.linalg.norm(e3)
    if area2 <= 1e-14 * (np.linalg.norm(a) * np.linalg.norm(b) + 1e-300):
        raise StructureInputError("triangle element: zero area (collinear nodes)")
    e3 /= area2
    e1 = a / np.linalg.norm(a)
    e2 = np.cross(e3, e1)
    E = np.column_stack([e1, e2, e3])
    c = X.mean(axis=0)
    xy = (X - c) @ E[:, :2]
    return E, xy


class Beam2DGroup:
    """2D Euler-Bernoulli beams (3 DOF per node: ux uy thz), corotational (kernels.beam2d_forces)."""

    kind = "line"

    def __init__(self, conn, X, section: BeamSection, name="beams"):
        section.check_2d()
        self.name = name
        self.section = section
        self.conn = _check_conn(f"beam group '{name}'", conn, X.shape[0], 2)
        self.set_geometry(X)

    def set_geometry(self, X):
        s = self.section
        dx = X[self.conn[:, 1]] - X[self.conn[:, 0]]
        self.L0 = np.sqrt((dx ** 2).sum(axis=1))
        if self.L0.min() <= 0:
            raise StructureInputError(f"beam group '{self.name}': element of zero length")
        self.beta0 = np.arctan2(dx[:, 1], dx[:, 0])
        self.K, self.M = assembly.beam2d_local(self.L0, s.E_eff * s.A, s.E_eff * s.I, s.material.rho * s.A)
        self.M[:, [2, 5]] *= s.rotary_scale
        self.dofs = _node_dofs(self.conn, 3, [0, 1, 2])
        ne = self.conn.shape[0]
        self.energy = np.zeros(ne)
        self.fl = np.zeros((ne, 6))
        self.d = np.zeros((ne, 6))
        self.d_prev = np.zeros((ne, 6))

    def forces(self, x, th, R, f, cd=0.0, fd=None):
        kernels.beam2d_forces(self.conn, self.L0, self.beta0, self.K, x, th, f, self.energy, self.fl,
                              self.d, self.d_prev, cd, f if fd is None else fd)

    def lumped_mass(self):
        return self.M

    def global_blocks(self):
        c, s = np.cos(self.beta0), np.sin(self.beta0)
        ne = c.size
        T = np.zeros((ne, 6, 6))
        for n in range(2):
            o = 3 * n
            T[:, o, o], T[:, o, o + 1] = c, s
            T[:, o + 1, o], T[:, o + 1, o + 1] = -s, c
            T[:, o + 2, o + 2] = 1.0
        return np.einsum("eai,eab,ebj->eij", T, self.K, T)

    def omega_max(self):
        return _omega_max(self.K, self.M)

    def cell_block(self):
        return ("line", self.conn)

    def stress(self):
        """Outer-fibre stress |N|/A + max(|M1|, |M2|) c / I [Pa] (after ``forces``)."""
        s = self.section
        N = self.fl[:, 3]
        Mb = np.maximum(np.abs(self.fl[:, 2]), np.abs(self.fl[:, 5]))
        return np.abs(N) / s.A + Mb * s.fibre(s.I) / s.I


class Beam3DGroup:
    """3D Euler-Bernoulli beams (6 DOF per node), corotational (kernels.beam3d_forces).

    ``orientation``: a vector in the local x-y plane (default: global z x e1, or global y
    when the beam is along z)."""

    kind = "line"

    def __init__(self, conn, X, section: BeamSection, orientation=None, name="beams"):
        section.check_3d()
        self.name = name
        self.section = section
        if orientation is not None:
            o = np.asarray(orientation, dtype=float)
            if o.shape != (3,) or not np.isfinite(o).all() or not np.linalg.norm(o) > 0:
                raise StructureInputError(f"beam group '{name}': field 'orientation' = {np.asarray(orientation).tolist()}; "
                                          f"allowed: 3 finite components, not all zero (a vector in the "
                                          f"local x-y plane)")
        self.orientation = orientation
        self.conn = _check_conn(f"beam group '{name}'", conn, X.shape[0], 2)
        self.set_geometry(X)

    def set_geometry(self, X):
        s, m = self.section, self.section.material
        ne = self.conn.shape[0]
        dx = X[self.conn[:, 1]] - X[self.conn[:, 0]]
        self.L0 = np.sqrt((dx ** 2).sum(axis=1))
        if self.L0.min() <= 0:
            raise StructureInputError(f"beam group '{self.name}': element of zero length")
        E0 = np.zeros((ne, 3, 3))
        for e in range(ne):
            e1 = dx[e] / self.L0[e]
            if self.orientation is not None:
                y = np.asarray(self.orientation, dtype=float)
            else:
                y = np.cross([0.0, 0.0, 1.0], e1)
                if np.linalg.norm(y) < 1e-8:
                    y = np.array([0.0, 1.0, 0.0])
            y = y - (y @ e1) * e1
            if np.linalg.norm(y) < 1e-10:
                raise StructureInputError(f"beam group '{self.name}': field 'orientation' = "
                                          f"{self.orientation} is parallel to element {e}")
            y /= np.linalg.norm(y)
            E0[e] = np.column_stack([e1, y, np.cross(e1, y)])
        self.E0 = E0
        self.K, self.M = assembly.beam3d_local(self.L0, m.E * s.A, m.G * s.J, m.E * s.Iy, m.E * s.Iz,
                                               m.rho * s.A, m.rho * (s.Iy + s.Iz))
        self.M[:, [3, 4, 5, 9, 10, 11]] *= s.rotary_scale
        self.dofs = _node_dofs(self.conn, 6, range(6))
        self.energy = np.zeros(ne)
        self.fl = np.zeros((ne, 12))
        self.d = np.zeros((ne, 12))
        self.d_prev = np.zeros((ne, 12))

    def forces(self, x, th, R, f, cd=0.0, fd=None):
        kernels.beam3d_forces(self.conn, self.L0, self.E0, self.K, x, R, f, self.energy, self.fl,
                              self.d, self.d_prev, cd, f if fd is None else fd)

    def lumped_mass(self):
        return self.M

    def global_blocks(self):
        ne = self.conn.shape[0]
        T = np.zeros((ne, 12, 12))
        Et = np.transpose(self.E0, (0, 2, 1))
        for b in range(4):
            T[:, 3 * b:3 * b + 3, 3 * b:3 * b + 3] = Et
        return np.einsum("eai,eab,ebj->eij", T, self.K, T)

    def omega_max(self):
        return _omega_max(self.K, self.M)

    def cell_block(self):
        return ("line", self.conn)

    def stress(self):
        """Outer-fibre stress |N|/A + |My| c_z/Iy + |Mz| c_y/Iz (max of both ends) [Pa]."""
        s = self.section
        N = np.abs(self.fl[:, 6])
        My = np.maximum(np.abs(self.fl[:, 4]), np.abs(self.fl[:, 10]))
        Mz = np.maximum(np.abs(self.fl[:, 5]), np.abs(self.fl[:, 11]))
        return N / s.A + My * s.fibre(s.Iy) / s.Iy + Mz * s.fibre_y() / s.Iz


class _TriGroup:
    kind = "triangle"

    def _geometry(self, X):
        if X.shape[1] != 3:
            raise StructureInputError(f"{self.what} '{self.name}': needs a 3D mesh, got points of dim {X.shape[1]}")
        ne = self.conn.shape[0]
        self.E0 = np.zeros((ne, 3, 3))
        self.X0l = np.zeros((ne, 3, 2))
        for e in range(ne):
            self.E0[e], self.X0l[e] = _frame_from_triangle(X[self.conn[e]])

    @staticmethod
    def _von_mises(sx, sy, txy):
        return np.sqrt(sx ** 2 - sx * sy + sy ** 2 + 3.0 * txy ** 2)


class ShellGroup(_TriGroup):
    """Flat-facet triangular Kirchhoff shells (6 DOF per node): membrane P1 + Morley bending
    with vertex rotations + drilling stabilisation, corotational (kernels.shell_forces).

    Lumped mass: rho t A / 3 per node; isotropic rotary inertia (rho t A / 3)(t^2/12 + A/12)
    (the A/12 term, as in explicit shell codes, keeps rotational frequencies below the
    membrane ones; it adds O(h^2) inertia to bending modes)."""

    what = "shell group"

    def __init__(self, conn, X, section: ShellSection, name="shells"):
        self.name = name
        self.section = section
        self.conn = _check_conn(f"shell group '{name}'", conn, X.shape[0], 3)
        self.set_geometry(X)

    def set_geometry(self, X):
        self._geometry(X)
        s, m = self.section, self.section.material
        self.K, self.Bm, self.Bk, self.area = assembly.shell_local(self.X0l, m.E, m.nu, s.t, s.drill, s.kirchhoff)
        ne = self.conn.shape[0]
        mt = m.rho * s.t * self.area / 3.0
        J = mt * (s.t ** 2 / 12.0 + self.area / 12.0)
        self.M = np.tile(np.column_stack([mt, mt, mt, J, J, J]), (1, 3))
        self.dofs = _node_dofs(self.conn, 6, range(6))
        self.energy = np.zeros(ne)
        self.d = np.zeros((ne, 18))
        self.d_prev = np.zeros((ne, 18))

    def forces(self, x, th, R, f, cd=0.0, fd=None):
        kernels.shell_forces(self.conn, self.X0l, self.E0, self.K, x, R, f, self.energy, self.d,
                             self.d_prev, cd, f if fd is None else fd)

    def lumped_mass(self):
        return self.M

    def global_blocks(self):
        ne = self.conn.shape[0]
        T = np.zeros((ne, 18, 18))
        Et = np.transpose(self.E0, (0, 2, 1))
        for b in range(6):
            T[:, 3 * b:3 * b + 3, 3 * b:3 * b + 3] = Et
        return np.einsum("eai,eab,ebj->eij", T, self.K, T)

    def omega_max(self):
        return _omega_max(self.K, self.M)

    def cell_block(self):
        return ("triangle", self.conn)

    def stress(self):
        """Largest von Mises stress of the top and bottom surfaces [Pa] (after ``forces``)."""
        m, t = self.section.material, self.section.t
        im = [0, 1, 6, 7, 12, 13]
        ib = [2, 3, 4, 8, 9, 10, 14, 15, 16]
        eps = np.einsum("eij,ej->ei", self.Bm, self.d[:, im])
        kap = np.einsum("eij,ej->ei", self.Bk, self.d[:, ib])
        c = m.E / (1.0 - m.nu ** 2)
        out = np.zeros(self.conn.shape[0])
        for z in (-0.5 * t, 0.5 * t):
            e = eps + z * kap
            sx = c * (e[:, 0] + m.nu * e[:, 1])
            sy = c * (e[:, 1] + m.nu * e[:, 0])
            txy = c * 0.5 * (1.0 - m.nu) * e[:, 2]
            out = np.maximum(out, self._von_mises(sx, sy, txy))
        return out


class MembraneGroup(_TriGroup):
    """Membrane triangles (translations only), corotational P1 plane stress
    (kernels.membrane_forces). Lumped mass rho t A / 3 per node (row sum)."""

    what = "membrane group"

    def __init__(self, conn, X, section: MembraneSection, ndn: int, name="membranes"):
        self.name = name
        self.section = section
        self.ndn = ndn
        self.conn = _check_conn(f"membrane group '{name}'", conn, X.shape[0], 3)
        self.set_geometry(X)

    def set_geometry(self, X):
        self._geometry(X)
        s, m = self.section, self.section.material
        self.K, self.Bm, self.area = assembly.membrane_local(self.X0l, m.E, m.nu, s.t)
        ne = self.conn.shape[0]
        mt = m.rho * s.t * self.area / 3.0
        self.M = np.repeat(mt[:, None], 9, axis=1)
        self.dofs = _node_dofs(self.conn, self.ndn, [0, 1, 2])
        self.energy = np.zeros(ne)
        self.d = np.zeros((ne, 6))
        self.d_prev = np.zeros((ne, 6))

    def forces(self, x, th, R, f, cd=0.0, fd=None):
        kernels.membrane_forces(self.conn, self.X0l, self.K, x, f, self.ndn, self.energy, self.d,
                                self.d_prev, cd, f if fd is None else fd)

    def lumped_mass(self):
        return self.M

    def global_blocks(self):
        ne = self.conn.shape[0]
        # local (u, v) per node -> global (x, y, z): u = e1 . U, v = e2 . U
        T = np.zeros((ne, 6, 9))
        for n in range(3):
            T[:, 2 * n, 3 * n:3 * n + 3] = self.E0[:, :, 0]
            T[:, 2 * n + 1, 3 * n:3 * n + 3] = self.E0[:, :, 1]
        return np.einsum("eai,eab,ebj->eij", T, self.K, T)

    def omega_max(self):
        # out-of-plane DOFs carry no stiffness: the in-plane problem bounds the frequency
        mt = self.M[:, 0]
        return _omega_max(self.K, np.repeat(mt[:, None], 6, axis=1))

    def cell_block(self):
        return ("triangle", self.conn)

    def stress(self):
        """Von Mises membrane stress [Pa] (after ``forces``)."""
        m = self.section.material
        eps = np.einsum("eij,ej->ei", self.Bm, self.d)
        c = m.E / (1.0 - m.nu ** 2)
        sx = c * (eps[:, 0] + m.nu * eps[:, 1])
        sy = c * (eps[:, 1] + m.nu * eps[:, 0])
        txy = c * 0.5 * (1.0 - m.nu) * eps[:, 2]
        return self._von_mises(sx, sy, txy)
