"""One-sided faces oriented away from their water (review helper, 3D two-sided plate check).
The contact pushes a particle behind a one-sided face along +n, so faces whose normals point
away from the water push the water through the structure: a vertical 3D shell plate with its
water on the +x side and normals -x (dx 0.02 m, h_c 0.015 m) shot the first row of 40
particles through to the dry side at about 15 m/s with no message, crossings 0, and the run
stopped only later with 'penetrated ...; raise the contact speed or omega'; with the default
h_c = dx / 2 it stopped at once with that message. Coupled now refuses such faces by name."""
import numpy as np
import pytest

from coupling.contact import ContactConfig
from coupling.coupled import Coupled
from fluid.geometry import lattice
from fluid.particles import Kind, Particles
from fluid.solver import FluidConfig, FluidSolver
from structure import BeamSection, Material, ShellSection, Structure, StructureMesh

DX = 0.02


def fluid(dim, pts):
    fc = FluidConfig(dim=dim, dx=DX, c0=20.0)
    fc.domain = ((-1.0, -1.0, -1.0), (1.0, 1.0, 1.0))
    P = Particles(len(pts))
    P.x[:len(pts)] = pts
    P.kind[:len(pts)] = Kind.FLUID
    P.rho[:len(pts)] = 1000.0
    P.m[:len(pts)] = 1000.0 * DX ** dim
    P.gid[:len(pts)] = np.arange(len(pts))
    return FluidSolver(fc, P)


def plate_3d(flip):
    """Vertical plate x = 0.2, y, z in [0, 0.08]; its triangles' normals +x (flip: -x)."""
    base = StructureMesh.rectangle(2, 2, 0.08, 0.08)
    pts = np.column_stack([np.full(len(base.points), 0.2), base.points[:, 0], base.points[:, 1]])
    tris = base.cells["triangle"]
    mesh = StructureMesh(pts, {"triangle": tris}, dict(base.node_sets),
                         {"wet": tris[:, ::-1].copy() if flip else tris.copy()})
    s = Structure(mesh)
    s.add_shells(ShellSection(Material(3e9, 0.3, 1200.0), 0.01))
    s.fix("all")
    s.finalize()
    return s, lattice((0.2, 0.0, 0.0), (0.28, 0.08, 0.06), DX, 3)   # water on the +x side


def plate_2d(flip):
    """Horizontal plate y = 0, x in [0, 0.08]; segment normals +y (flip: -y), water above."""
    base = StructureMesh.line(4, 0.08)
    conn = base.cells["line"]
    mesh = StructureMesh(base.points, {"line": conn}, dict(base.node_sets),
                         {"wet": conn.copy() if flip else conn[:, ::-1].copy()})
    s = Structure(mesh)
    s.add_beams(BeamSection.rectangle(Material(3e9, 0.3, 1200.0), 1.0, 0.01, plane_strain=True))
    s.fix("all")
    s.finalize()
    return s, lattice((0.0, 0.0), (0.08, 0.06), DX, 2)


@pytest.mark.parametrize("dim", [3, 2])
@pytest.mark.parametrize("thickness", [None, 0.75 * DX])
def test_faces_pointing_away_from_the_water_are_refused(dim, thickness):
    s, water = (plate_3d if dim == 3 else plate_2d)(flip=True)
    with pytest.raises(ValueError, match=r"one-sided faces of \['wet'\] have the water behind them .* "
                                         r"point away from the water"):
        Coupled(fluid(dim, water), s, "wet", contact=ContactConfig(thickness=thickness))


@pytest.mark.parametrize("dim", [3, 2])
def test_faces_into_the_water_or_two_sided_are_accepted(dim):
    make = plate_3d if dim == 3 else plate_2d
    s, water = make(flip=False)
    c = Coupled(fluid(dim, water), s, "wet")
    behind, front = c.contact.wrong_side(c.fluid_solver.P, c.F.xn)
    assert behind.sum() == 0 and front.sum() > 0
    s, water = make(flip=True)
    Coupled(fluid(dim, water), s, "wet", two_sided=True)     # wetted on both sides: no orientation
