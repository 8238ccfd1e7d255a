"""3D contact: shared edges and nodes of a triangle mesh are owned by one face (a particle
over a node or an edge is not counted on every face around it), the force is continuous
across edges, force and moment stay balanced; and the ContactConfig field checks."""
import math

import numpy as np
import pytest

from coupling.contact import Contact, ContactConfig
from fluid.particles import Kind, Particles

HC = 0.01


def rectangle(nx, ny, a, b):
    """The triangulation of StructureMesh.rectangle (alternating diagonals), z = 0; built here
    so that the test does not depend on structure/."""
    xs, ys = np.linspace(0, a, nx + 1), np.linspace(0, b, ny + 1)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    pts = np.column_stack([X.ravel(), Y.ravel(), np.zeros(X.size)])
    idx = lambda i, j: i * (ny + 1) + j
    tris = []
    for i in range(nx):
        for j in range(ny):
            p0, p1, p2, p3 = idx(i, j), idx(i + 1, j), idx(i + 1, j + 1), idx(i, j + 1)
            tris += [(p0, p1, p2), (p0, p2, p3)] if (i + j) % 2 == 0 else [(p0, p1, p3), (p1, p2, p3)]
    return pts, np.array(tris)


def rotation(seed):
    q, _ = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    return q * np.sign(np.linalg.det(q))


def particles(x, v=None, m=1.0):
    x = np.atleast_2d(np.asarray(x, dtype=float))
    P = Particles(len(x))
    P.x[:len(x)] = x
    if v is not None:
        P.v[:len(x)] = v
    P.m[:len(x)] = m
    P.kind[:len(x)] = Kind.FLUID
    P.gid[:len(x)] = np.arange(len(x))
    return P


def run(c, P, xn, vn=None):
    n = P.n_local
    a = np.zeros((n, 3))
    fn = np.zeros((len(xn), 3))
    c.compute(P, xn, np.zeros_like(xn) if vn is None else vn, a, fn, check=False)
    return a, fn


def balance(P, a, xn, fn):
    n = P.n_local
    fp = P.m[:n, None] * a
    scale = np.abs(fp).sum()
    F = np.abs(fp.sum(0) + fn.sum(0)).max() / scale
    M = np.abs(np.cross(P.x[:n], fp).sum(0) + np.cross(xn, fn).sum(0)).max() / scale
    return F, M


# points of the 4 x 4 mesh of the unit square: nodes (inside, on the boundary, a corner), edge
# midpoints (axis-parallel and both diagonal directions), face interiors
SPOTS = {
    "inner node": (0.5, 0.5), "node of 8 faces": (0.25, 0.25), "boundary node": (1.0, 0.5), "corner": (0.0, 0.0),
    "x edge": (0.375, 0.5), "y edge": (0.5, 0.625), "diagonal": (0.125, 0.125), "other diagonal": (0.375, 0.125),
    "boundary edge": (0.0, 0.375), "inside": (0.4, 0.3), "inside 2": (0.61, 0.93),
}


@pytest.mark.parametrize("seed", [None, 5, 6])
def test_node_edge_and_face_get_the_same_normal_acceleration(seed):
    """The review's case (a 4 x 4 mesh, a particle 5 mm above a node had 8 contacts, over an
    edge 2): each spot now has one contact and a = omega^2 (h_c - d) n to round-off, also
    with the mesh turned (seed: a random rotation and shift, so the coordinates are not
    round numbers and the barycentric ties fall either side of 0 by round-off)."""
    xn, faces = rectangle(4, 4, 1.0, 1.0)
    d = 0.005
    pts = np.array([[sx, sy, d] for sx, sy in SPOTS.values()])
    n = np.array([0.0, 0.0, 1.0])
    if seed is not None:
        R = rotation(seed)
        shift = np.random.default_rng(seed).uniform(-1, 1, 3)
        xn, pts, n = xn @ R.T + shift, pts @ R.T + shift, R @ n
    for two_sided in (False, True):
        c = Contact(faces, 3, dx=2 * HC, h=2.6 * HC, c0=20.0, two_sided=two_sided)
        exp = c.w2 * (HC - d)
        for name, p in zip(SPOTS, pts):
            P = particles(p, m=0.7)
            a, fn = run(c, P, xn)
            assert c.stats[0] == 1, (name, c.stats[0])
            assert np.abs(a[0] - exp * n).max() <= 1e-12 * exp, (name, a[0], exp)
            assert np.abs(fn.sum(0) + 0.7 * a[0]).max() <= 1e-12 * exp
        # all at once, with a lattice aligned with the mesh nodes (every particle on a node or
        # an edge) at several heights
        g = np.linspace(0.0, 1.0, 17)
        X, Y, Z = np.meshgrid(g, g, [0.002, 0.005, 0.008], indexing="ij")
        lat = np.column_stack([X.ravel(), Y.ravel(), Z.ravel()])
        if seed is not None:
            lat = lat @ R.T + shift
        P = particles(lat, m=1.3)
        a, fn = run(c, P, xn)
        assert c.stats[0] == len(lat)
        dd = np.tile([0.002, 0.005, 0.008], 17 * 17)
        assert np.abs(a - (c.w2 * (HC - dd))[:, None] * n).max() <= 1e-11 * c.w2 * HC
        F, M = balance(P, a, xn, fn)
        assert F < 1e-13 and M < 1e-13


@pytest.mark.parametrize("path", ["diagonal", "x edge", "through a node"])
def test_force_is_continuous_across_an_edge(path):
    """A particle sliding across an edge (or through a node) of a flat mesh whose nodes move
    (damping: the relative velocity uses the velocity interpolated at q): the acceleration
    and the nodal reactions vary smoothly, also in the round-off band around the edge
    (offsets of 1e-12 .. 1e-9 of the face size either side) and exactly on it."""
    xn, faces = rectangle(4, 4, 1.0, 1.0)
    R = rotation(11)
    xn = xn @ R.T
    n = R @ np.array([0.0, 0.0, 1.0])
    rng = np.random.default_rng(4)
    vn = rng.normal(scale=0.05, size=xn.shape)
    c = Contact(faces, 3, dx=2 * HC, h=2.6 * HC, c0=20.0, cfg=ContactConfig(damping=0.2))
    p0, t = {"diagonal": ((0.125, 0.125), (1.0, -1.0)), "x edge": ((0.375, 0.5), (0.0, 1.0)),
             "through a node": ((0.5, 0.25), (1.0, 0.3))}[path]
    t = np.array(t) / np.hypot(*t)
    off = np.concatenate([np.linspace(-0.02, 0.02, 41), np.array([-1e-9, -1e-10, -1e-11, -1e-12, 0.0,
                                                                  1e-12, 1e-11, 1e-10, 1e-9]) * 0.25])
    off = np.unique(off)
    xy = np.array(p0) + off[:, None] * t
    pts = np.column_stack([xy, np.full(len(off), 0.004)]) @ R.T
    v = np.tile(R @ np.array([0.1, 0.0, -0.2]), (len(off), 1))
    acc, fns = [], []
    for k in range(len(off)):
        P = particles(pts[k], v[k], m=1.0)
        a, fn = run(c, P, xn, vn)
        assert c.stats[0] == 1, (off[k], c.stats[0])
        acc.append(a[0] @ n)
        fns.append(fn)
        assert np.abs(a[0] - (a[0] @ n) * n).max() <= 1e-12 * abs(a[0] @ n)
    acc = np.array(acc)
    fns = np.array(fns)
    # Lipschitz: the velocity of q is linear in the position on each face and continuous
    # across the edges, so |da| <= C |d off| with C of the order of the node velocity spread
    steps = np.diff(off)
    small = steps < 1e-6
    grad = np.abs(np.diff(acc)) / steps
    assert grad[~small].max() <= 2 * c.zeta_w * np.abs(vn).max() * 4 * 4
    assert np.abs(np.diff(acc))[small].max() <= 1e-10 * np.abs(acc).max()   # no jump on the edge
    jumps = np.abs(np.diff(fns, axis=0)).max(axis=(1, 2))
    assert jumps[small].max() <= 1e-6 * np.abs(fns).max()    # no jump on the edge


def test_balance_and_concave_crease_still_pushes_from_both_faces():
    """Action and reaction (force and moment) on a folded, rotated mesh with two-sided faces,
    damping and moving nodes, particles on a lattice aligned with the nodes; faces at an angle
    are not merged: a particle in the corner of a floor and a wall gets both pushes."""
    # floor z = 0 for x in [0, 1] and wall x = 0 for z in [0, 1]; the wall's normal is +x
    xf, ff = rectangle(4, 4, 1.0, 1.0)
    xw = xf[:, [2, 1, 0]].copy()                   # (x, y) -> (z, y) at x = 0
    fw = ff[:, ::-1] + len(xf)                     # reversed: normal +x
    xn = np.vstack([xf, xw])
    faces = np.vstack([ff, fw])
    # one corner particle
    c = Contact(faces, 3, dx=2 * HC, h=2.6 * HC, c0=20.0)
    P = particles([0.004, 0.375, 0.003])
    a, fn = run(c, P, xn)
    assert c.stats[0] == 2
    assert a[0] == pytest.approx([c.w2 * (HC - 0.004), 0.0, c.w2 * (HC - 0.003)], rel=1e-12, abs=1e-9)
    # balance on the folded mesh, turned and shifted
    R = rotation(8)
    xn = xn @ R.T + 0.3
    rng = np.random.default_rng(9)
    g = np.linspace(0.0, 1.0, 9)
    X, Y, Z = np.meshgrid(g, g, [-0.006, -0.002, 0.0, 0.003, 0.007], indexing="ij")
    lat = np.vstack([np.column_stack([X.ravel(), Y.ravel(), Z.ravel()]),
                     np.column_stack([Z.ravel(), Y.ravel(), X.ravel()]),
                     rng.uniform([-0.01, 0, -0.01], [0.02, 1, 0.02], (200, 3))])
    lat = lat @ R.T + 0.3
    P = particles(lat, rng.normal(size=(len(lat), 3)), m=rng.uniform(0.5, 2.0, len(lat)))
    vn = rng.normal(size=xn.shape)
    for two_sided in (False, True):
        c = Contact(faces, 3, dx=2 * HC, h=2.6 * HC, c0=20.0, cfg=ContactConfig(damping=0.3),
                    two_sided=two_sided)
        a, fn = run(c, P, xn, vn)
        assert c.stats[0] >= 300
        F, M = balance(P, a, xn, fn)
        assert F < 1e-13 and M < 1e-13


@pytest.mark.parametrize("field, value", [
    ("thickness", -0.01), ("thickness", math.nan), ("thickness", math.inf), ("thickness", 0.0),
    ("omega", -1.0), ("omega", math.nan), ("depth", -0.001), ("depth", math.nan),
    ("end_thickness", -0.001), ("end_thickness", math.nan), ("end_thickness", 0.0),
    ("speed", -1.0), ("speed", math.nan), ("damping", -0.1), ("damping", math.inf),
    ("cfl", 0.0), ("cfl", 1.5), ("cfl", math.nan), ("tie_dist", -1.0), ("tie_dist", "x"),
])
def test_config_fields_are_checked_one_by_one(field, value):
    """Each bad field is reported by name with its value and the allowed range (the end
    thickness check no longer runs first: thickness -0.01 used to be reported as a bad
    end_thickness None; a negative speed was ignored)."""
    cfg = ContactConfig(**{field: value})
    with pytest.raises(ValueError) as err:
        Contact(np.array([[0, 1, 2]]), 3, dx=0.02, h=0.026, c0=20.0, cfg=cfg)
    msg = str(err.value)
    assert f"field '{field}' = {value!r}" in msg and "allowed" in msg, msg
    if field != "end_thickness":
        assert "end_thickness" not in msg


def test_end_thickness_must_not_exceed_thickness_and_defaults_are_checked():
    with pytest.raises(ValueError, match=r"field 'end_thickness' = 0.02 m; allowed: \(0, thickness 0.01 m\]"):
        Contact(np.array([[0, 1]]), 2, dx=0.02, h=0.026, c0=20.0, cfg=ContactConfig(thickness=0.01,
                                                                                     end_thickness=0.02))
    Contact(np.array([[0, 1]]), 2, dx=0.02, h=0.026, c0=20.0, cfg=ContactConfig(thickness=0.01, end_thickness=0.01))
    with pytest.raises(ValueError, match="default thickness 0.5 dx"):
        Contact(np.array([[0, 1]]), 2, dx=math.nan, h=0.026, c0=20.0)
    with pytest.raises(ValueError, match="default omega"):
        Contact(np.array([[0, 1]]), 2, dx=0.02, h=0.026, c0=-20.0)
