"""Flat-facet shells: simply supported square plate, constant-curvature patch test."""
import numpy as np

from structure import Material, ShellSection, Structure, StructureMesh
from structure.analysis import plate_omega11

STEEL = Material(E=210e9, nu=0.3, rho=7850.0)
A, T = 1.0, 0.01


def plate(n):
    s = Structure(StructureMesh.rectangle(n, n, A, A))
    s.add_shells(ShellSection(STEEL, T))
    s.fix("edge", ["uz"])
    s.fix("all", ["ux", "uy", "rz"])  # in-plane and drilling modes out of the way
    return s.finalize()


def test_simply_supported_plate_first_frequency():
    s = plate(8)
    w, _ = s.modes(3)
    ref = plate_omega11(A, T, STEEL.E, STEEL.nu, STEEL.rho)
    err = abs(w[0] / ref - 1)
    print(f"SS plate first frequency error (8x8x2 triangles): {err:.2e}")
    assert err < 3e-2
    assert abs(w[1] / w[2] - 1) < 1e-6  # (1,2) and (2,1) degenerate
    assert abs(w[1] / (2.5 * ref) - 1) < 0.1  # (1,2): 5/2 of (1,1)


def test_no_spurious_zero_energy_modes():
    s = plate(4)
    w, _ = s.modes(1)
    assert w[0] > 0.5 * plate_omega11(A, T, STEEL.E, STEEL.nu, STEEL.rho)


def test_constant_curvature_patch():
    """w = (kx x^2 + ky y^2)/2 + cxy x y with matching rotations: every element reports the
    same constant curvature and the interior nodes carry no force (patch test)."""
    s = Structure(StructureMesh.rectangle(3, 3, 1.0, 1.0))
    g = s.add_shells(ShellSection(STEEL, T))
    s.finalize()
    kx, ky, cxy = 0.02, -0.01, 0.005
    X, Y = s.X0[:, 0], s.X0[:, 1]
    u = np.zeros((s.n_nodes, 6))
    u[:, 2] = 0.5 * kx * X ** 2 + 0.5 * ky * Y ** 2 + cxy * X * Y
    u[:, 3] = ky * Y + cxy * X        # thx = dw/dy
    u[:, 4] = -(kx * X + cxy * Y)     # thy = -dw/dx
    f = s.stiffness_matrix() @ u.ravel()
    interior = np.setdiff1d(np.arange(s.n_nodes), s.mesh.node_sets["edge"])
    F = f.reshape(-1, 6)
    scale = np.abs(F).max()
    assert np.abs(F[interior]).max() < 1e-9 * scale
    ib = [2, 3, 4, 8, 9, 10, 14, 15, 16]
    # curvature per element from its local frame: the mesh lies in z = 0 with e3 = +z
    d = u[g.conn].reshape(g.conn.shape[0], 18)
    loc = np.zeros_like(d)
    for e in range(g.conn.shape[0]):
        E = g.E0[e]
        for k in range(3):
            loc[e, 6 * k:6 * k + 3] = E.T @ d[e, 6 * k:6 * k + 3]
            loc[e, 6 * k + 3:6 * k + 6] = E.T @ d[e, 6 * k + 3:6 * k + 6]
    kap = np.einsum("eij,ej->ei", g.Bk, loc[:, ib])
    # back to global axes: kappa is a tensor; compare invariants trace and determinant
    tr = kap[:, 0] + kap[:, 1]
    det = kap[:, 0] * kap[:, 1] - (0.5 * kap[:, 2]) ** 2
    assert np.allclose(tr, -(kx + ky), rtol=1e-10)
    assert np.allclose(det, kx * ky - cxy ** 2, rtol=1e-10)
