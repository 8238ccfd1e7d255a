"""A rigid rotation by 90 degrees of any element gives zero internal force (validation.md 4),
and a rotated deformed state gives the rotated forces (objectivity)."""
import numpy as np
import pytest

from structure import (BeamSection, Material, MembraneSection, ShellSection, Structure,
                       StructureMesh)

STEEL = Material(E=210e9, nu=0.3, rho=7850.0)


def rot(axis, angle):
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


Q = rot([1.0, 2.0, 0.5], 0.5 * np.pi)


def build(kind):
    if kind == "beam3d":
        s = Structure(StructureMesh.line(4, 1.0, dim=3, direction=[1.0, 0.3, -0.2]))
        s.add_beams(BeamSection.rectangle(STEEL, 0.02, 0.03))
    elif kind == "shell":
        s = Structure(StructureMesh.rectangle(3, 2, 1.0, 0.7))
        s.add_shells(ShellSection(STEEL, 0.01))
    else:
        s = Structure(StructureMesh.rectangle(3, 2, 1.0, 0.7))
        s.add_membranes(MembraneSection(STEEL, 1e-3))
    return s.finalize()


def stiffness_scale(s):
    """max |K| * max |X|: the size of f for an O(1) displacement, for the round-off bound."""
    return abs(s.stiffness_matrix()).max() * np.abs(s.X0).max()


@pytest.mark.parametrize("kind", ["beam3d", "shell", "membrane"])
def test_rigid_rotation_gives_zero_force_3d(kind):
    s = build(kind)
    c = s.X0.mean(axis=0)
    s.x[:] = c + (s.X0 - c) @ Q.T + np.array([3.0, -1.0, 2.0])
    s.R[:] = Q
    f = s.internal_forces()
    rel = np.abs(f).max() / stiffness_scale(s)
    print(f"{kind}: |f| / (|K| |X|) after a 90 degree rotation = {rel:.1e}")
    assert rel < 1e-13
    assert sum(g.energy.sum() for g in s.groups) < 1e-20 * stiffness_scale(s)


def test_rigid_rotation_gives_zero_force_2d_beam():
    s = Structure(StructureMesh.ring(12, 0.3))
    s.add_beams(BeamSection.rectangle(STEEL, 1.0, 0.01))
    s.finalize()
    c, sn = np.cos(0.5 * np.pi), np.sin(0.5 * np.pi)
    Q2 = np.array([[c, -sn], [sn, c]])
    s.x[:] = s.X0 @ Q2.T + [1.0, 2.0]
    s.th[:] = 0.5 * np.pi + 2 * np.pi  # a full extra turn must not matter either
    rel = np.abs(s.internal_forces()).max() / stiffness_scale(s)
    assert rel < 1e-13


@pytest.mark.parametrize("kind", ["beam3d", "shell", "membrane"])
def test_rotated_deformation_gives_rotated_forces(kind):
    s = build(kind)
    rng = np.random.default_rng(1)
    L = np.abs(s.X0).max()
    u = 1e-4 * L * rng.standard_normal(s.X0.shape)
    th = 1e-4 * rng.standard_normal(s.X0.shape)
    Rn = np.array([rot(t, np.linalg.norm(t)) for t in th])
    s.x[:] = s.X0 + u
    s.R[:] = Rn
    f0 = s.internal_forces().reshape(-1, 6).copy()
    s.x[:] = (s.X0 + u) @ Q.T
    s.R[:] = Q @ Rn
    f1 = s.internal_forces().reshape(-1, 6)
    rotated = np.column_stack([f0[:, :3] @ Q.T, f0[:, 3:] @ Q.T])
    assert np.abs(f1 - rotated).max() < 1e-9 * np.abs(f0).max()


def test_2d_beam_forces_are_the_gradient_of_its_strain_energy():
    """The 2D corotational beam's internal forces are dU/dx of its strain energy in any
    deformed state (so they carry no net force or moment: Newton's third law for moments).
    With the shear forces (M1 + M2) / L0 of the initial length they missed both: in this
    state (1 % stretch) the moment of the ring's forces about the origin was 8.6e-5 of
    max |f| R + max |m_z| (a review helper's ring at 1 % strain: 1.8 % of the end moments);
    with the current length l it vanishes to round-off and f is the energy's
    finite-difference gradient."""
    s = Structure(StructureMesh.ring(12, 0.3))
    s.add_beams(BeamSection.rectangle(STEEL, 1.0, 0.01))
    s.finalize()
    rng = np.random.default_rng(3)
    s.x[:] = 1.01 * s.X0 + 2e-3 * rng.standard_normal(s.X0.shape)   # 1 % stretch and a bend
    s.th[:] = 0.05 * rng.standard_normal(s.th.shape)

    def U():
        s.internal_forces()
        return sum(g.energy.sum() for g in s.groups)

    f = s.internal_forces().copy().reshape(-1, 3)
    # net force and moment about the origin: sum x f_y - y f_x + m_z
    scale = np.abs(f[:, :2]).max() * 0.3 + np.abs(f[:, 2]).max()
    M = (s.x[:, 0] * f[:, 1] - s.x[:, 1] * f[:, 0] + f[:, 2]).sum()
    assert np.abs(f[:, :2].sum(axis=0)).max() < 1e-12 * np.abs(f[:, :2]).max()
    assert abs(M) < 1e-12 * scale, M / scale
    # f = dU/dx by central differences on a few DOFs (translations and rotations)
    for node in (0, 5):
        for k, h in ((0, 1e-7), (1, 1e-7), (2, 1e-6)):
            def shift(dlt):
                if k < 2:
                    s.x[node, k] += dlt
                else:
                    s.th[node] += dlt
            shift(h)
            up = U()
            shift(-2 * h)
            dn = U()
            shift(h)
            fd = (up - dn) / (2 * h)
            assert abs(fd - f[node, k]) < 1e-5 * np.abs(f[:, k if k < 2 else 2]).max() + 1e-6, \
                (node, k, fd, f[node, k])
