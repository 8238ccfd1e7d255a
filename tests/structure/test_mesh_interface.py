"""Meshes through meshio with named sets; the coupling interface and frame output."""
import meshio
import numpy as np

from structure import BeamSection, Material, MembraneSection, Structure, StructureMesh


def test_meshio_named_sets_roundtrip(tmp_path):
    sph = StructureMesh.sphere(1.0, 1)
    tri = sph.cells["triangle"]
    m = meshio.Mesh(sph.points, [("triangle", tri)],
                    point_sets={"pole": np.array([0])},
                    cell_sets={"wet": [np.arange(10)], "all": [np.arange(len(tri))]})
    sm = StructureMesh.from_meshio(m)
    assert sm.dim == 3 and sm.face_sets["wet"].shape == (10, 3)
    assert np.array_equal(sm.node_sets["pole"], [0])
    s = Structure(sm)
    s.add_membranes(MembraneSection(Material(1e8, 0.3, 1000.0), 1e-3), "all")
    s.finalize()
    assert np.array_equal(s.interface_faces("wet"), tri[:10])
    # file round trip through a format that keeps the cells
    path = tmp_path / "m.vtu"
    meshio.write(path, m)
    assert StructureMesh.read(str(path)).cells["triangle"].shape == tri.shape


def test_coupling_interface_roundtrip():
    """Forces set through the interface move the structure; positions and velocities of the
    interface nodes come back; total force on the structure equals the force sent."""
    s = Structure(StructureMesh.ring(40, 0.15))
    s.add_beams(BeamSection.rectangle(Material(75e9, 0.34, 2700.0), 1.0, 0.003, plane_strain=True))
    s.finalize()
    faces = s.interface_faces("outer")
    assert faces.shape == (40, 2)
    # the right-hand normal of each segment points outward
    x = s.positions()
    t = x[faces[:, 1]] - x[faces[:, 0]]
    n = np.column_stack([t[:, 1], -t[:, 0]])
    mid = 0.5 * (x[faces[:, 0]] + x[faces[:, 1]])
    assert np.all((n * mid).sum(axis=1) > 0)
    f = np.zeros((s.n_nodes, 2))
    f[:, 1] = 1.0  # 40 N upward in total
    s.set_external_forces(f)
    dt = s.stable_dt()
    for _ in range(100):
        s.advance(dt)
    vy = s.velocities()[:, 1]
    # momentum: sum m v(n-1/2) = F t(n - 1/2) exactly (internal forces cancel)
    p = (s.mass_vector().reshape(-1, 3)[:, 1] * vy).sum()
    assert np.isclose(p, 40.0 * (s.t - 0.5 * dt), rtol=1e-9)
    fr = s.frame_data()
    assert fr["points"].shape == (40, 3) and fr["cells"][0][0] == "line"
    assert fr["point_data"]["displacement"].shape == (40, 3)
    assert fr["cell_data"]["stress"][0].shape == (40,)
