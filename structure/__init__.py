"""structure: explicit finite-element structural solver (no fluid, no MPI).

Equations: corotational small-strain elements (kernels.py), scikit-fem assembled local
matrices (assembly.py), central-difference time integration with lumped (HRZ/row-sum)
mass, Rayleigh and nodal mass-proportional damping with time windows, 6-DOF rigid bodies
(rigid.py), control-volume airbags (airbag.py) and an energy account every step.

Building a model::

    from structure import Structure, StructureMesh, Material, BeamSection
    mesh = StructureMesh.line(20, 1.0)                      # or StructureMesh.read("part.msh")
    s = Structure(mesh)
    s.add_beams(BeamSection.rectangle(Material(E=210e9, nu=0.3, rho=7850), b=0.02, h=0.02))
    s.fix("start")
    s.finalize(safety=0.9)                                  # lumped mass, stable dt
    s.advance(s.stable_dt())

Elements: ``add_beams`` (2D: ux uy rz per node; 3D: 6 DOF per node), ``add_shells``
(flat-facet triangles, 3D), ``add_membranes`` (airbag fabric). Conditions: ``fix``,
``prescribe`` (displacement or velocity as functions of t), ``add_load``, ``set_gravity``,
``add_point_mass``, ``add_damping('mass'|'stiffness', coef, t_start, t_end, nodes)``,
``add_rayleigh_damping``, ``add_rigid_body`` (nodes follow the body; beams attach to its
``ref_node``), ``add_airbag`` (closed face set, gas law, mass flow(t), porosity).
Linear analysis: ``stiffness_matrix()``, ``mass_vector()``, ``static_solve(f)``,
``modes(k)``; reference formulas and spectral peaks in :mod:`structure.analysis`.
``BeamSection(rotary_scale=...)`` scales the lumped rotary inertia (the ring of the
water-entry scene: dt 2.75e-7 s at 4.1 mm elements unscaled, 6.59e-7 s with 16).

Coupling interface (what coupling/ uses; node indices are the mesh's):

- ``interface_faces(face_set) -> (nf, 2) | (nf, 3) int``: segments (2D) / triangles (3D)
  of a named face set; the right-hand normal points out of the structure.
- ``positions() -> (n, dim)``: node positions x(n) (after the last ``advance``).
- ``velocities() -> (n, dim)``: node velocities v(n-1/2) of the last step.
- ``set_external_forces(f, nodes=None)``: nodal forces (n, dim) [N] for the next
  ``advance``; they persist until set again (gravity, loads and airbag pressure are added
  by the structure itself).
- ``stable_dt() -> float``: safety * 2 / omega_max (seconds); sub-cycle with it.
- ``advance(dt)``: one central-difference step of size dt <= stable_dt() / safety.
- ``t``, ``steps``, ``n_nodes``, ``dim``; ``rigid_bodies`` (force, torque, pose) and
  ``airbags`` (p, V, m, T) for coupled outputs.

Sub-cycling: the coupling layer calls ``advance(dt_s)`` k times per fluid step with
dt_s = dt_fluid / ceil(dt_fluid / stable_dt()), keeping the forces fixed.

Output: ``frame_data()`` returns points (n, 3), meshio cells, point_data displacement and
velocity (n, 3), cell_data stress (one array per cell block) — scenes wrap it into
``cases.scene.Frame``; ``energy`` (:class:`EnergyAccount`) holds t, kinetic, internal,
external_work, damping_work, balance per step (at most ``max_rows`` rows: a long run keeps
every 2^k-th step) and ``energy.write_csv(path)`` writes it.
``state()``/``load_state()`` restart exactly.
"""
from .airbag import Airbag
from .mesh import StructureMesh
from .model import DampingWindow, EnergyAccount, Structure
from .rigid import RigidBody
from .sections import (BeamSection, Material, MembraneSection, ShellSection, StabilityError,
                       StructureInputError)

__all__ = ["Airbag", "BeamSection", "DampingWindow", "EnergyAccount", "Material", "MembraneSection",
           "RigidBody", "ShellSection", "StabilityError", "Structure", "StructureInputError",
           "StructureMesh"]
