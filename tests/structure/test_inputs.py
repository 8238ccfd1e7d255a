"""Bad input gives a clear error naming the field, the value and the allowed range."""
import numpy as np
import pytest

from structure import (BeamSection, Material, MembraneSection, ShellSection, Structure,
                       StructureInputError, StructureMesh)
from structure.rigid import RigidBody


@pytest.mark.parametrize("kw, field", [(dict(E=-1.0, nu=0.3, rho=1.0), "E"),
                                        (dict(E=1.0, nu=0.5, rho=1.0), "nu"),
                                        (dict(E=1.0, nu=0.3, rho=0.0), "rho")])
def test_material_ranges(kw, field):
    with pytest.raises(StructureInputError, match=rf"'{field}' = .* allowed range"):
        Material(**kw)


def test_section_and_mesh_errors():
    m = Material(1e9, 0.3, 1000.0)
    with pytest.raises(StructureInputError, match=r"'t' = 0.0 is outside the allowed range \(0.0, inf\)"):
        ShellSection(m, 0.0)
    with pytest.raises(StructureInputError, match="'A'"):
        BeamSection(m, A=-1.0, I=1.0)
    with pytest.raises(StructureInputError, match="'n' = 0"):
        StructureMesh.line(0, 1.0)
    with pytest.raises(StructureInputError, match="points"):
        StructureMesh(np.zeros((3, 4)))
    with pytest.raises(StructureInputError, match="node 7; allowed: 0..2"):
        StructureMesh(np.zeros((3, 2)), node_sets={"a": [7]})


def test_structure_errors():
    m = Material(1e9, 0.3, 1000.0)
    s = Structure(StructureMesh.line(3, 1.0))
    with pytest.raises(StructureInputError, match="'I'"):
        s.add_beams(BeamSection(m, A=1e-4))  # 2D beam without I
    s.add_beams(BeamSection.rectangle(m, 0.01, 0.01))
    with pytest.raises(StructureInputError, match="DOF 'uz' unknown; allowed: ux, uy, rz"):
        s.fix("start", ["uz"])
    with pytest.raises(StructureInputError, match="no node or face set 'nope'"):
        s.fix("nope")
    with pytest.raises(StructureInputError, match="'kind'"):
        s.add_damping("viscous", 1.0)
    with pytest.raises(StructureInputError, match="'t_end'"):
        s.add_damping("mass", 1.0, t_start=2.0, t_end=1.0)
    with pytest.raises(StructureInputError, match="shells need a 3D mesh"):
        s.add_shells(ShellSection(m, 0.01))
    s.fix("start")
    s.finalize()
    with pytest.raises(StructureInputError, match=r"'dt' = .*allowed: \(0, "):
        s.advance(10.0 * s.stable_dt())
    with pytest.raises(StructureInputError, match=r"'f' has shape \(2, 2\); allowed: \(4, 2\)"):
        s.set_external_forces(np.zeros((2, 2)))
    with pytest.raises(StructureInputError, match="no face set 'wet'"):
        s.interface_faces("wet")


def test_massless_dof_is_reported():
    s = Structure(StructureMesh(np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]]), {"line": np.array([[0, 1]])}))
    s.add_beams(BeamSection.rectangle(Material(1e9, 0.3, 1000.0), 0.01, 0.01))
    with pytest.raises(StructureInputError, match="node 2 DOF ux has no mass"):
        s.finalize()


def test_rigid_body_and_airbag_errors():
    with pytest.raises(StructureInputError, match="principal moments"):
        RigidBody(3, 1.0, [1.0, -1.0, 1.0], [0, 0, 0])
    with pytest.raises(StructureInputError, match="'mass'"):
        RigidBody(3, 0.0, [1.0, 1.0, 1.0], [0, 0, 0])
    s = Structure(StructureMesh.sphere(1.0, 0))
    s.add_membranes(MembraneSection(Material(1e9, 0.3, 1000.0), 1e-3))
    with pytest.raises(StructureInputError, match="'mode' = 'hot'"):
        s.add_airbag("surface", mode="hot")
    inward = s.mesh.face_sets["surface"][:, ::-1]
    s.add_airbag(inward, name="inside_out")
    with pytest.raises(StructureInputError, match="volume .* <= 0"):
        s.finalize()


def test_non_finite_inputs_are_refused():
    nan, inf = float("nan"), float("inf")
    m = Material(1e9, 0.3, 1000.0)
    s = Structure(StructureMesh.line(3, 1.0))
    s.add_beams(BeamSection.rectangle(m, 0.01, 0.01))
    with pytest.raises(StructureInputError, match=r"set_gravity: field 'g' = \[0.0, nan\]; allowed: finite"):
        s.set_gravity([0.0, nan])
    with pytest.raises(StructureInputError, match=r"add_load: field 'force' = \[inf, 0.0\]; allowed: finite"):
        s.add_load("end", [inf, 0.0])
    s.fix("start")
    s.finalize()
    f = np.zeros((4, 2))
    f[2, 1] = nan
    with pytest.raises(StructureInputError, match=r"set_external_forces: field 'f' .*row 2; allowed: finite"):
        s.set_external_forces(f)
    with pytest.raises(StructureInputError, match="'moments'"):
        s.set_external_forces(np.zeros((4, 2)), moments=np.full(4, nan))


nan, inf = float("nan"), float("inf")


@pytest.mark.parametrize("kw, msg", [(dict(cg=[nan, 0.0]), r"'cg' = \[nan, 0.0\]; allowed: finite"),
                                     (dict(velocity=[0.0, inf]), r"'velocity' = \[0.0, inf\]; allowed: finite"),
                                     (dict(omega=nan), r"'omega' = \[nan\]; allowed: finite"),
                                     (dict(inertia=nan), r"'inertia' = nan has non-finite"),
                                     (dict(mass=nan), r"'mass' = nan is outside")])
def test_rigid_body_non_finite_fields(kw, msg):
    s = Structure(StructureMesh(np.array([[0.0, 0.0], [1.0, 0.0]]), {}))
    s.add_point_mass([0, 1], 1.0, rotary=0.1)
    s.add_rigid_body([0, 1], **kw)
    with pytest.raises(StructureInputError, match=msg):
        s.finalize()


def test_rigid_body_inertia_nan_is_not_called_asymmetric():
    with pytest.raises(StructureInputError, match="'inertia' .* non-finite"):
        RigidBody(3, 1.0, [[1.0, 0, 0], [0, nan, 0], [0, 0, 1.0]], [0, 0, 0])


def test_rigid_body_nodes_may_not_be_fixed_and_need_a_cg():
    pts = np.array([[0.0, 0.0], [1.0, 0.0]])
    s = Structure(StructureMesh(pts, {}))
    s.add_point_mass([0, 1], 1.0, rotary=0.1)
    s.add_rigid_body([0, 1], name="box")
    s.fix(1, ["uy"])
    with pytest.raises(StructureInputError, match="node 1 DOF uy is fixed or prescribed but carried by rigid body 'box'"):
        s.finalize()
    s = Structure(StructureMesh(pts, {}))
    s.add_point_mass([0, 1], 1.0, rotary=0.1)
    s.add_rigid_body([0, 1], name="box")
    s.prescribe(0, ["ux"], lambda t: 0.0)
    with pytest.raises(StructureInputError, match="node 0 DOF ux is fixed or prescribed"):
        s.finalize()
    s = Structure(StructureMesh(pts, {}))
    s.add_rigid_body([0, 1], mass=10.0, inertia=1.0, name="box")  # massless nodes
    with pytest.raises(StructureInputError, match="field 'cg' = None"):
        s.finalize()


@pytest.mark.parametrize("alpha, beta, field", [(-1.0, 0.0, "alpha"), (float("nan"), 0.0, "alpha"),
                                                (0.0, -1e-5, "beta"), (1.0, float("inf"), "beta")])
def test_rayleigh_damping_coefficients_are_checked(alpha, beta, field):
    """A negative or non-finite coefficient was silently dropped (no window, no error)."""
    s = Structure(StructureMesh.line(2, 1.0))
    with pytest.raises(StructureInputError, match=rf"add_rayleigh_damping: field '{field}' = .* allowed range \[0.0, inf\)"):
        s.add_rayleigh_damping(alpha, beta)
    assert s.damping == []


def test_airbag_faces_are_checked_and_need_an_open_model():
    s = Structure(StructureMesh.sphere(1.0, 0))
    s.add_membranes(MembraneSection(Material(1e9, 0.3, 1000.0), 1e-3))
    with pytest.raises(StructureInputError, match="field 'faces' = 'skin' is no face set; known: surface"):
        s.add_airbag("skin")  # was a bare KeyError
    bad = s.mesh.face_sets["surface"].copy()
    bad[3, 1] = 500  # was read out of bounds by the numba volume kernel
    with pytest.raises(StructureInputError, match=r"field 'faces' references node 500; allowed: 0..11"):
        s.add_airbag(bad)
    assert s.airbags == []
    s.finalize()
    with pytest.raises(StructureInputError, match="already finalized"):
        s.add_airbag("surface")  # was accepted, its gas never started: p = nan, x = nan


def test_fixing_a_prescribed_dof_is_refused():
    """fix() after prescribe() on the same DOF silently dropped the prescription (the node
    stayed at 0 instead of moving at 0.1 m/s)."""
    s = Structure(StructureMesh.line(4, 1.0))
    s.add_beams(BeamSection.rectangle(Material(1e9, 0.3, 1000.0), 0.01, 0.01))
    s.prescribe("end", "uy", lambda t: 0.1, kind="velocity")
    with pytest.raises(StructureInputError, match="fix: node 4 DOF uy is prescribed"):
        s.fix("end")
    s.fix("end", ["ux", "rz"])  # the other DOFs of the node may be fixed
    s.finalize()
    for _ in range(20):
        s.advance()
    assert abs(s.x[4, 1] - 0.1 * s.t) < 1e-12
    assert s.x[4, 0] == 1.0


def test_load_state_needs_a_finalized_model():
    s = Structure(StructureMesh.line(2, 1.0))
    s.add_beams(BeamSection.rectangle(Material(1e9, 0.3, 1000.0), 0.01, 0.01))
    with pytest.raises(StructureInputError, match="load_state: call finalize"):
        s.load_state({"x": s.x})  # was AttributeError/KeyError deep inside


def _beam(n=4):
    s = Structure(StructureMesh.line(n, 1.0))
    s.add_beams(BeamSection.rectangle(Material(210e9, 0.3, 7850.0), 0.02, 0.02))
    return s


@pytest.mark.parametrize("make, words", [
    (lambda: StructureMesh([[0, 0], [np.nan, 0], [1, 0]], {"line": [[0, 1], [1, 2]]}), "node 1 at"),
    (lambda: StructureMesh.line(4, np.nan), "'L' = nan"),
    (lambda: StructureMesh.line(2, 1.0, direction=[0, 0]), "not all zero"),
    (lambda: StructureMesh.line(2, 1.0, direction=[1, 0, 0]), "2 finite components"),
    (lambda: StructureMesh.line(2.5, 1.0), "'n' = 2.5"),
    (lambda: StructureMesh.ring(12, np.nan), "'R' = nan"),
    (lambda: StructureMesh.ring(12, -1.0), r"'R' = -1.0 is outside the allowed range \(0.0, inf\)"),
    (lambda: StructureMesh.ring(3.5, 1.0), "'n' = 3.5; allowed: a whole number >= 3"),
    (lambda: StructureMesh.sphere(-1.0), "'R' = -1.0"),
    (lambda: StructureMesh.sphere(1.0, center=(0, 0)), "'center'"),
    (lambda: StructureMesh.rectangle(2, 2, -1.0, 1.0), "'a' = -1.0"),
    (lambda: StructureMesh.rectangle(2, 2, 1.0, 1.0, dim=5), "'dim' = 5; allowed: 2 or 3"),
    (lambda: StructureMesh(np.zeros((3, 2)), {}, {}, {"f": [[0, 1, 2]]}), r"face set 'f' has shape \(1, 3\)"),
    (lambda: StructureMesh(np.zeros((3, 2)), {"line": [[0.5, 1.2]]}), "the index 0.5"),
    (lambda: StructureMesh(np.zeros((3, 2)), {}, {"a": [0.7]}), "node set 'a' has the index 0.7"),
])
def test_mesh_refuses_non_finite_points_and_non_integer_indices(make, words):
    """NaN nodes failed in the eigen-solve of finalize ('Eigenvalues did not converge'), a zero
    direction gave NaN points, a float index was cut to an integer without a word."""
    with pytest.raises(StructureInputError, match=words):
        make()


def test_functions_and_nodes_are_checked_where_they_are_given():
    """Not callable / out of range: refused at the call, not by a TypeError deep in advance()."""
    s = _beam()
    with pytest.raises(StructureInputError, match="'fn' = 5.0; allowed: a function"):
        s.prescribe("end", "uy", 5.0)
    with pytest.raises(StructureInputError, match="'fn' = 3.0; allowed: None or a function"):
        s.add_load("end", [0.0, 1.0], fn=3.0)
    for ref in (99, -1, 1.5):
        with pytest.raises(StructureInputError, match=f"'ref_node' = {ref}; allowed: a node number in 0..4"):
            s.add_rigid_body("all", ref_node=ref)
    s.fix("start")
    s.finalize()
    with pytest.raises(StructureInputError, match="'k' = 0"):
        s.modes(0)
    w, _ = s.modes(2)
    assert w[0] > 0
    t = _beam(1)
    t.fix("all")
    t.finalize()
    with pytest.raises(StructureInputError, match="0 free DOF"):
        t.modes(2)
    sph = StructureMesh.sphere(1.0, refine=1)
    from structure.airbag import Airbag
    for m0 in (0.0, -1.0, "x"):
        with pytest.raises(StructureInputError, match="'m0'"):
            Airbag(sph.face_sets["surface"], m0=m0)
    with pytest.raises(StructureInputError, match="'mass_flow' = 0.1"):
        Airbag(sph.face_sets["surface"], mass_flow=0.1)


def test_an_open_airbag_surface_and_a_singular_static_solve_are_refused():
    """An open surface's 'volume' depended on the origin (0.086 / 0.104 m^3 for one bag moved);
    a static solve of an unsupported structure returned NaN with a warning only."""
    from structure.airbag import Airbag
    sph = StructureMesh.sphere(1.0, refine=1)
    with pytest.raises(StructureInputError, match=r"not a closed surface \(\d+ edge\(s\) on one face only"):
        Airbag(sph.face_sets["surface"][:-10])
    Airbag(sph.face_sets["surface"])  # closed: accepted
    s = _beam()
    s.finalize()
    with pytest.raises(StructureInputError, match="singular on the free DOFs"):
        s.static_solve(np.ones(s.n_nodes * s.ndn))
    s = _beam()
    s.fix("start")
    s.finalize()
    with pytest.raises(StructureInputError, match="'f' has 3 entries"):
        s.static_solve(np.ones(3))
    assert np.isfinite(s.static_solve(np.ones(s.n_nodes * s.ndn))).all()


def test_an_infinite_index_is_refused_by_name():
    with pytest.raises(StructureInputError, match="the index inf"):
        StructureMesh(np.array([[0, 0], [1, 0], [2, 0.0]]), {"line": np.array([[0, 1], [1, np.inf]])})


def test_sections_spheres_orientations_steps_and_planar_inertia_are_checked():
    """BeamSection(None, ...) raised AttributeError, sphere(refine=-1) was accepted, a 2-vector
    orientation failed in a matmul, advance('1e-6') raised TypeError, and a 2D body given two
    inertias took the first."""
    from structure.groups import Beam3DGroup
    from structure.rigid import RigidBody
    with pytest.raises(StructureInputError, match="'material' = None"):
        BeamSection(None, A=1.0, I=1.0)
    for r in (-1, 2.5, 9):
        with pytest.raises(StructureInputError, match="'refine'"):
            StructureMesh.sphere(1.0, refine=r)
    m = StructureMesh.line(2, 1.0, dim=3)
    sec = BeamSection.rectangle(Material(210e9, 0.3, 7850.0), 0.02, 0.02)
    for o in ([0, 1], [np.nan, 0, 1], [0, 0, 0]):
        with pytest.raises(StructureInputError, match="'orientation'"):
            Beam3DGroup(m.cells["line"], m.points, sec, orientation=o)
    s = _beam()
    s.fix("start")
    s.finalize()
    with pytest.raises(StructureInputError, match="'dt' = '1e-6'"):
        s.advance("1e-6")
    with pytest.raises(StructureInputError, match="allowed in 2D: one moment"):
        RigidBody(2, 1.0, [1.0, 2.0], [0.0, 0.0])


def test_load_state_names_what_is_missing_or_of_another_model():
    s = _beam()
    s.fix("start")
    s.finalize()
    s.advance()
    st = s.state()
    t = _beam()
    t.fix("start")
    t.finalize()
    with pytest.raises(StructureInputError, match="the state lacks x"):
        t.load_state({k: v for k, v in st.items() if k != "x"})
    other = _beam(6)
    other.fix("start")
    other.finalize()
    with pytest.raises(StructureInputError, match=r"field 'x' has shape \(5, 2\), this model's \(7, 2\)"):
        other.load_state(st)
    t.load_state(st)
    assert np.array_equal(t.x, s.x)


def test_a_prescription_of_the_wrong_length_is_named():
    """(a NaN one is the stability guard's: test_stability)"""
    s = _beam()
    s.prescribe(np.array([0, 4]), "uy", lambda t: np.zeros(3))
    s.finalize()
    with pytest.raises(StructureInputError, match=r"fn\(.*\) = \[0.0, 0.0, 0.0\]; allowed: a scalar or 2 values"):
        s.advance()


def test_rigid_body_ref_node_off_its_nodes_mass_centre_is_refused():
    """A body whose mass and inertia come from its nodes has its CG at their mass centre; a
    ref_node elsewhere made that node the CG without a word (the body then turned about it)."""
    s = Structure(StructureMesh.line(4, 1.0))
    s.add_beams(BeamSection.rectangle(Material(210e9, 0.3, 7850.0), 0.02, 0.02))
    s.add_rigid_body([2, 3, 4], ref_node=2)
    with pytest.raises(StructureInputError, match=r"'ref_node' = 2 lies at \[0\.5, 0\.0\], not at the centre"):
        s.finalize()
    s = Structure(StructureMesh.line(4, 1.0))
    s.add_beams(BeamSection.rectangle(Material(210e9, 0.3, 7850.0), 0.02, 0.02))
    s.add_rigid_body([2, 3, 4], ref_node=2, mass=5.0, inertia=0.1)  # an explicit body: CG at ref_node
    s.finalize()
    assert np.allclose(s.rigid_bodies[0].x, [0.5, 0.0])
    s = Structure(StructureMesh.line(4, 1.0))
    s.add_beams(BeamSection.rectangle(Material(210e9, 0.3, 7850.0), 0.02, 0.02))
    s.add_rigid_body([1, 2, 3], ref_node=2)  # at the centre of equal nodal masses
    s.finalize()
    assert np.allclose(s.rigid_bodies[0].x, [0.5, 0.0])
