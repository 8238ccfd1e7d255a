"""Shared builders of the structure tests (coarse meshes: the whole set runs in about 20 s warm)."""
from structure import BeamSection, Material, Structure, StructureMesh

STEEL = Material(E=210e9, nu=0.3, rho=7850.0)
L, B, H = 1.0, 0.02, 0.02


def cantilever(n, dim=2, load=None, damping=None):
    """Clamped at x = 0, n elements of length L/n, square B x H section; tip load (dim,)."""
    mesh = StructureMesh.line(n, L, dim=dim)
    s = Structure(mesh)
    sec = BeamSection.rectangle(STEEL, B, H)
    s.add_beams(sec)
    s.fix("start")
    if load is not None:
        s.add_load("end", load)
    if damping is not None:
        s.add_damping("mass", damping)
    return s.finalize(), sec


