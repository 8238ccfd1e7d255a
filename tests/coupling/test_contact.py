"""Contact kernel tests: conservation, resting, bounce, crossings, search, tied contact."""
import math

import numpy as np
import pytest

from coupling.contact import Contact, ContactConfig
from fluid.particles import Kind, Particles


def particles(x, v=None, m=1.0):
    x = np.atleast_2d(np.asarray(x, dtype=float))
    P = Particles(len(x))
    P.x[:len(x), :x.shape[1]] = x
    if v is not None:
        v = np.atleast_2d(np.asarray(v, dtype=float))
        P.v[:len(x), :v.shape[1]] = v
    P.m[:len(x)] = m
    P.kind[:len(x)] = Kind.FLUID
    P.gid[:len(x)] = np.arange(len(x))
    return P


def pad(a):
    out = np.zeros((len(a), 3))
    out[:, :a.shape[1]] = a
    return out


def leapfrog(P, contact, xn, vn, dt, steps, g=None, record=None):
    """Kick-drift-kick of the particles under contact (and gravity g (3,))."""
    n = P.n_local
    a = np.zeros((n, 3))
    fn = np.zeros((len(xn), 3))

    def acc():
        a[:] = 0.0
        fn[:] = 0.0
        contact.compute(P, xn, vn, a, fn, dt_cross=dt)
        if g is not None:
            a[:] += g
    acc()
    for k in range(steps):
        P.v[:n] += 0.5 * dt * a
        P.x[:n] += dt * P.v[:n]
        acc()
        P.v[:n] += 0.5 * dt * a
        if record is not None:
            record(k)


@pytest.mark.parametrize("two_sided", [False, True])
def test_action_reaction_force_and_moment(two_sided):
    rng = np.random.default_rng(1)
    nn = 12
    s = np.linspace(0, 1, nn)
    xn = pad(np.column_stack([s, 0.05 * np.sin(7 * s)])[:, :2])
    faces = np.column_stack([np.arange(nn - 1), np.arange(1, nn)])[:, ::-1].copy()  # normal up
    hc = 0.01
    P = particles(np.column_stack([rng.uniform(0, 1, 400), rng.uniform(-0.06, 0.07, 400)]),
                  rng.normal(size=(400, 2)), m=rng.uniform(0.5, 2.0, 400))
    c = Contact(faces, 2, dx=2 * hc, h=0.026, c0=20.0, cfg=ContactConfig(damping=0.3), two_sided=two_sided)
    vn = pad(rng.normal(size=(nn, 2)))
    a = np.zeros((400, 3))
    fn = np.zeros((nn, 3))
    c.compute(P, xn, vn, a, fn, check=False)
    assert c.stats[0] >= 20, "too few contacts to test anything"
    fp = P.m[:400, None] * a
    scale = np.abs(fp).sum()
    assert np.abs(fp.sum(axis=0) + fn.sum(axis=0)).max() < 1e-13 * scale
    mz = lambda r, f: (r[:, 0] * f[:, 1] - r[:, 1] * f[:, 0]).sum()
    assert abs(mz(P.x[:400], fp) + mz(xn, fn)) < 1e-13 * scale


def test_action_reaction_3d_triangles():
    rng = np.random.default_rng(2)
    xn = np.array([[0, 0, 0], [1, 0, 0.1], [1, 1, 0], [0, 1, -0.1]], dtype=float)
    faces = np.array([[0, 1, 2], [0, 2, 3]])
    P = particles(np.column_stack([rng.uniform(0, 1, 500), rng.uniform(0, 1, 500), rng.uniform(-0.05, 0.1, 500)]),
                  m=rng.uniform(0.5, 2.0, 500))
    c = Contact(faces, 3, dx=0.04, h=0.052, c0=20.0)
    a = np.zeros((500, 3))
    fn = np.zeros((4, 3))
    c.compute(P, xn, np.zeros((4, 3)), a, fn, check=False)
    assert c.stats[0] >= 20
    fp = P.m[:500, None] * a
    scale = np.abs(fp).sum()
    assert np.abs(fp.sum(0) + fn.sum(0)).max() < 1e-13 * scale
    M = np.cross(P.x[:500], fp).sum(0) + np.cross(xn, fn).sum(0)
    assert np.abs(M).max() < 1e-13 * scale


def test_resting_on_inclined_face():
    """Frictionless incline at 30 deg: the normal gap settles at h_c - g cos(th) / omega^2 and
    the particle slides with g sin(th) along the face."""
    th = math.radians(30)
    L = 4.0
    xn = pad(np.array([[0.0, 0.0], [L * math.cos(th), -L * math.sin(th)]]))  # descending to +x
    faces = np.array([[1, 0]])  # normal (t_y, -t_x) of t = x0 - x1 points up-left
    n = np.array([math.sin(th), math.cos(th), 0.0])
    tdir = np.array([math.cos(th), -math.sin(th), 0.0])
    hc = 0.005
    c = Contact(faces, 2, dx=2 * hc, h=0.013, c0=20.0, cfg=ContactConfig(damping=1.0))
    P = particles([0.2 * tdir[:2] + hc * n[:2]])
    g = np.array([0.0, -9.81, 0.0])
    dt = c.dt_limit(1.0, 1.0)
    w2 = c.omega ** 2
    T = 0.3
    steps = int(T / dt)
    leapfrog(P, c, xn, np.zeros((2, 3)), dt, steps, g=g)
    r = P.x[0] - xn[0]
    gap = r @ n
    assert abs(gap - (hc - 9.81 * math.cos(th) / w2)) < 1e-3 * hc
    s_along = r @ tdir
    s_exp = 0.2 + 0.5 * 9.81 * math.sin(th) * (steps * dt) ** 2
    assert abs(s_along - s_exp) < 2e-3 * s_exp
    assert abs(P.v[0] @ n) < 1e-6


@pytest.mark.parametrize("speed", [1.0, 30.0])
def test_elastic_bounce(speed):
    """Undamped penalty: rebound speed equals impact speed, and the particle never reaches
    the face (d > 0)."""
    xn = pad(np.array([[1.0, 0.0], [0.0, 0.0]]))   # normal +y
    faces = np.array([[0, 1]])
    hc = 0.005
    c = Contact(faces, 2, dx=2 * hc, h=0.013, c0=20.0, cfg=ContactConfig(speed=speed))
    P = particles([[0.5, 2 * hc]], [[0.0, -speed]])
    dt = c.dt_limit(1.0, speed)
    dmin = [1.0]

    def rec(k):
        dmin[0] = min(dmin[0], P.x[0, 1])
    leapfrog(P, c, xn, np.zeros((2, 3)), dt, int(4 * hc / speed / dt) + int(20 / (c.omega * dt)), record=rec)
    ratio = P.v[0, 1] / speed
    print(f"bounce at {speed} m/s: rebound ratio {ratio:.6f}, min gap {dmin[0] / hc:.3f} h_c")
    assert P.x[0, 1] > hc  # left the contact layer
    assert abs(ratio - 1.0) < 1e-3
    assert dmin[0] > 0.0
    assert c.crossings == 0


def test_crossing_counter_counts_and_contact_prevents():
    rng = np.random.default_rng(3)
    nn = 21
    s = np.linspace(0, 1, nn)
    xn = pad(np.column_stack([s, 0.02 * np.cos(5 * s)]))
    faces = np.column_stack([np.arange(1, nn), np.arange(nn - 1)])  # normal up
    hc = 0.005
    V = 30.0
    pts = np.column_stack([rng.uniform(0.05, 0.95, 200), rng.uniform(0.03, 0.05, 200)])
    vel = np.column_stack([rng.uniform(-3, 3, 200), -V * np.ones(200)])
    c = Contact(faces, 2, dx=2 * hc, h=0.013, c0=20.0, cfg=ContactConfig(speed=V))
    P = particles(pts, vel)
    dt = c.dt_limit(1.0, V)
    leapfrog(P, c, xn, np.zeros((nn, 3)), dt, int(0.1 / V / dt) + 200)
    assert c.crossings == 0
    assert (P.v[:200, 1] > 0).all()
    # the counter itself: a soft contact (omega 100x lower) lets them through
    c2 = Contact(faces, 2, dx=2 * hc, h=0.013, c0=20.0, cfg=ContactConfig(omega=c.omega / 100, depth=1.0))
    c2.compute = lambda *a, **k: Contact.compute(c2, *a, **dict(k, check=False))
    P2 = particles(pts, vel)
    leapfrog(P2, c2, xn, np.zeros((nn, 3)), dt, int(0.1 / V / dt) + 200)
    assert c2.crossings > 100
    # and a contact too soft for the speed stops with a message naming the limit
    from coupling.contact import StabilityError
    c3 = Contact(faces, 2, dx=2 * hc, h=0.013, c0=20.0)
    with pytest.raises(StabilityError, match="speed"):
        leapfrog(particles(pts, vel), c3, xn, np.zeros((nn, 3)), dt, int(0.1 / V / dt) + 200)


def test_face_grid_matches_brute_force():
    """Every contact found through the face grid equals the brute-force pass over all faces."""
    rng = np.random.default_rng(4)
    nn = 200
    ang = np.linspace(0, 2 * np.pi, nn, endpoint=False)
    xn = pad(np.column_stack([0.5 * np.cos(ang), 0.5 * np.sin(ang)]))
    faces = np.column_stack([np.arange(nn), (np.arange(nn) + 1) % nn])
    P = particles(rng.uniform(-0.6, 0.6, size=(3000, 2)))
    c = Contact(faces, 2, dx=0.02, h=0.026, c0=20.0, two_sided=True)
    a = np.zeros((3000, 3))
    fn = np.zeros((nn, 3))
    c.compute(P, xn, np.zeros((nn, 3)), a, fn, check=False)
    a_ref = np.zeros((3000, 3))
    cf = Contact(faces, 2, dx=0.02, h=0.026, c0=20.0, two_sided=True)
    cf.grid.cell0 = 1e3  # one cell holding every face: each particle tests all faces (brute force)
    cf.grid.build(xn, 2)
    assert int(np.prod(cf.grid.ncell)) == 1
    cf.compute(P, xn, np.zeros((nn, 3)), a_ref, np.zeros((nn, 3)), check=False)
    assert c.stats[0] > 50
    assert np.array_equal(a != 0, a_ref != 0)
    assert np.allclose(a, a_ref, rtol=1e-13, atol=0)


def test_tied_contact_holds_and_conserves():
    xn = pad(np.array([[1.0, 0.0], [0.0, 0.0]]))
    faces = np.array([[0, 1]])
    c = Contact(faces, 2, dx=0.01, h=0.013, c0=20.0, cfg=ContactConfig(tie_dist=0.008, damping=0.5))
    P = particles([[0.3, 0.005], [0.6, 0.004], [0.5, 0.05]], [[1.0, 0.5], [0, 0], [0, 0]])
    assert c.tie(P, xn) == 2
    x0 = P.x[:2].copy()
    a = np.zeros((3, 3))
    fn = np.zeros((2, 3))
    P.x[0, 0] += 0.002
    c.compute(P, xn, np.zeros((2, 3)), a, fn)
    fp = P.m[:3, None] * a
    assert np.abs(fp.sum(0) + fn.sum(0)).max() < 1e-13 * np.abs(fp).sum()
    mz = lambda r, f: (r[:, 0] * f[:, 1] - r[:, 1] * f[:, 0]).sum()
    assert abs(mz(P.x[:3], fp) + mz(xn, fn)) < 1e-13 * np.abs(fp).sum()
    P.x[0, 0] -= 0.002
    dt = c.dt_limit(1.0, 1.0)
    leapfrog(P, c, xn, np.zeros((2, 3)), dt, 2000, g=np.array([0, -9.81, 0]))
    assert np.abs(P.x[:2] - x0).max() < 0.05 * 0.01   # held within 5 % of a spacing


def test_tie_with_no_fluid_rows_ties_nothing():
    """A rank (or a scene) with no fluid rows at the time of tying: no ties, and the contact
    still computes (it stopped on the max of an empty gid array)."""
    xn = pad(np.array([[1.0, 0.0], [0.0, 0.0]]))
    c = Contact(np.array([[0, 1]]), 2, dx=0.01, h=0.013, c0=20.0, cfg=ContactConfig(tie_dist=0.008))
    P = particles(np.zeros((0, 2)))
    assert c.tie(P, xn) == 0 and len(c.ties[0]) == 0
    Q = particles([[0.3, 0.004]])
    a = np.zeros((1, 3))
    c.compute(Q, xn, np.zeros((2, 3)), a, np.zeros((2, 3)))
    assert a[0, 1] > 0  # the penalty layer still pushes


@pytest.mark.parametrize("two_sided", [False, True])
def test_convex_corner_and_free_end_hold_particles(two_sided):
    """Particles aimed at the convex corner of a box (diagonally, where no face's projection
    holds them) and at the free end of an open segment chain bounce off the vertex and never
    enter; the vertex reaction keeps force and moment balanced."""
    B = 0.2
    sq = np.array([[0, 0], [B, 0], [B, B], [0, B]], dtype=float)     # counter-clockwise: normals out
    xn = pad(sq)
    faces = np.array([[0, 1], [1, 2], [2, 3], [3, 0]])
    hc, V = 0.005, 1.0
    c = Contact(faces, 2, dx=2 * hc, h=0.013, c0=20.0, cfg=ContactConfig(speed=V), two_sided=two_sided)
    d = 0.02 / math.sqrt(2)
    pts = np.array([[-d, -d], [B + d, -d], [B + d, B + d], [-d, B + d]])
    vel = -V * (pts - 0.5 * B) / np.linalg.norm(pts - 0.5 * B, axis=1)[:, None]
    P = particles(pts, vel)
    dt = 0.25 * c.dt_limit(1.0, V)
    inside = []
    leapfrog(P, c, xn, np.zeros((4, 3)), dt, int(0.04 / V / dt),
             record=lambda k: inside.append(((P.x[:4, :2] > 0) & (P.x[:4, :2] < B)).all(axis=1).any()))
    assert not any(inside)
    vr = (P.v[:4, :2] * (pts - 0.5 * B)).sum(axis=1) / np.linalg.norm(pts - 0.5 * B, axis=1)
    assert np.all(vr > 0.9 * V)                          # bounced back, nearly elastically
    # an open chain: the free end pushes too (two-sided, e.g. the tip of a gate)
    line = pad(np.array([[0.0, 0.0], [0.0, -0.1]]))
    cl = Contact(np.array([[0, 1]]), 2, dx=2 * hc, h=0.013, c0=20.0, two_sided=True)
    Pl = particles([[0.0, -0.1 - 0.5 * hc], [0.3 * hc, 0.5 * hc]])
    a = np.zeros((2, 3))
    fn = np.zeros((2, 3))
    cl.compute(Pl, line, np.zeros((2, 3)), a, fn)
    assert a[0, 1] < 0 and a[1, 1] > 0                  # pushed away from both free ends
    assert np.abs(a[:2].sum(axis=0) + fn.sum(axis=0)).max() < 1e-12
    cross = lambda r, f: (r[:, 0] * f[:, 1] - r[:, 1] * f[:, 0]).sum()
    mom = cross(Pl.x[:2], a[:2]) + cross(line, fn)
    assert abs(mom) < 1e-12


@pytest.mark.parametrize("dim", [2, 3])
def test_node_stiffness_is_the_tangent_of_the_node_forces(dim):
    """k_nodes (the lumped contact stiffness the sub-cycled structure uses) is the exact
    derivative of the nodal reactions when a face translates along its normal: moving every
    node by e n changes f_nodes by -K e n (to round-off; the springs are linear); and its
    columns 9-11, H = sum k u (u.v_i), the derivative when every particle moves on by e v_i:
    f_nodes changes by +H e (node by node for motion along the normal; summed over the nodes
    for any motion: a tangential one also shifts the particle's split between the nodes)."""
    rng = np.random.default_rng(3)
    hc = 0.01
    if dim == 2:
        xn = pad(np.array([[1.0, 0.0], [0.0, 0.0]]))           # one face, normal +y
        faces = np.array([[0, 1]])
        x = np.column_stack([rng.uniform(0.05, 0.95, 20), rng.uniform(0.002, 0.008, 20)])
        nrm = np.array([0.0, 1.0, 0.0])
    else:
        xn = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])  # normal +z
        faces = np.array([[0, 1, 2]])
        u = rng.uniform(0.05, 0.45, (20, 2))
        x = np.column_stack([u, rng.uniform(0.002, 0.008, 20)])
        nrm = np.array([0.0, 0.0, 1.0])
    v = np.zeros((20, 3))
    v[:, :dim] = rng.normal(0.0, 1.0, (20, dim))
    vn = rng.normal(0.0, 1.0, (20, 1)) * nrm          # along the normal only
    P = particles(x, v=v, m=0.3)
    c = Contact(faces, dim, 2 * hc, 2.6 * hc, 10.0, ContactConfig(thickness=hc))
    nn = len(xn)

    def forces(shift, moved=0.0):
        a = np.zeros((20, 3))
        fn = np.zeros((nn, 3))
        K = np.zeros((nn, 12))
        P.x[:20] = 0.0
        P.x[:20, :dim] = x
        P.x[:20] += moved * v
        c.compute(P, xn + shift * nrm, np.zeros((nn, 3)), a, fn, check=False, k_nodes=K)
        return fn, K
    f0, K = forces(0.0)
    e = 1e-4
    f1, _ = forces(e)
    assert c.stats[0] == 20
    dF = f1 - f0
    pred = -np.einsum("aij,j->ai", K[:, :9].reshape(nn, 3, 3), e * nrm)
    assert np.abs(dF - pred).max() <= 1e-9 * np.abs(f0).max()
    assert np.abs(pred).max() > 1e-3 * np.abs(f0).max()
    # total stiffness = sum of the springs m omega_c^2 along n n
    assert K[:, :9].reshape(nn, 3, 3).sum(axis=0) @ nrm == pytest.approx(20 * 0.3 * c.w2 * nrm, rel=1e-12)
    # the particles moving on (every one in contact before and after: e |v| << the gaps' margin)
    f2, _ = forces(0.0, moved=e)
    assert c.stats[0] == 20
    assert np.abs((f2 - f0).sum(axis=0) - e * K[:, 9:12].sum(axis=0)).max() <= 1e-9 * np.abs(f0).max()
    assert np.abs(e * K[:, 9:12]).max() > 1e-4 * np.abs(f0).max()
    P.v[:20] = vn
    f0, K = forces(0.0)
    v = vn
    f2, _ = forces(0.0, moved=e)
    assert np.abs((f2 - f0) - e * K[:, 9:12]).max() <= 1e-9 * np.abs(f0).max()
    assert np.abs(e * K[:, 9:12]).max() > 1e-4 * np.abs(f0).max()


def test_flat_free_end_of_a_thick_plate():
    """A plate of half-thickness e on its mid-line (contact thickness hc = e + hc_end, the
    gate of dam-break-gate): with end_thickness = hc_end its free end is cut square at the end
    node, so the plate is not longer than it is. A particle straight beyond the end is pushed
    along the axis only within hc_end (a round end of radius hc would push it up to hc); one
    beside the end's edge is pushed off the edge; force and moment stay balanced."""
    e, hce = 0.0025, 0.00125
    hc = e + hce
    line = pad(np.array([[0.0, 0.0], [0.0, -0.1]]))          # tip at y = -0.1, axis pointing down
    flat = Contact(np.array([[0, 1]]), 2, dx=2 * hce, h=0.00325, c0=25.0,
                   cfg=ContactConfig(thickness=hc, end_thickness=hce), two_sided=True)
    rnd = Contact(np.array([[0, 1]]), 2, dx=2 * hce, h=0.00325, c0=25.0, cfg=ContactConfig(thickness=hc),
                  two_sided=True)
    pts = [[0.001, -0.1 - 0.8 * hce],       # beyond the end, within the flat end's layer
           [-0.002, -0.1 - 2.0 * hce],      # beyond the end, outside it (the round end holds it)
           [0.0033, -0.1 - 0.5 * hce]]      # beside the edge (|r.n| > e)
    out = {}
    for name, c in (("flat", flat), ("round", rnd)):
        P = particles(pts, m=np.array([1.0, 2.0, 0.5]))
        a = np.zeros((3, 3))
        fn = np.zeros((2, 3))
        c.compute(P, line, np.zeros((2, 3)), a, fn)
        out[name] = a.copy()
        fp = P.m[:3, None] * a
        assert np.abs(fp.sum(axis=0) + fn.sum(axis=0)).max() < 1e-12 * np.abs(fp).sum()
        cross = lambda r, f: (r[:, 0] * f[:, 1] - r[:, 1] * f[:, 0]).sum()
        assert abs(cross(P.x[:3], fp) + cross(line, fn)) < 1e-12 * np.abs(fp).sum()
    a = out["flat"]
    w2 = flat.w2
    assert a[0, 0] == 0.0 and math.isclose(a[0, 1], -w2 * 0.2 * hce, rel_tol=1e-9)   # along the axis
    assert np.all(a[1] == 0.0) and out["round"][1, 1] < 0.0
    r = math.hypot(0.0033 - e, 0.5 * hce)
    assert math.isclose(math.hypot(a[2, 0], a[2, 1]), w2 * (hce - r), rel_tol=1e-9)
    assert a[2, 0] > 0.0 and a[2, 1] < 0.0                 # off the edge, outward and down


def test_2d_particle_at_a_shared_node_of_a_straight_chain_is_held_once():
    """A straight chain of faces whose nodes have non-round coordinates: a particle right
    over a node, or 1e-12 to 1e-9 along the line from it, gets the force of one face. The
    half-open test on the segment parameter alone rounded differently on the two faces
    (measured before: 7 of 7,000 such particles counted twice, 466 not at all)."""
    rng = np.random.default_rng(5)
    hc = 0.01
    for _ in range(50):
        nn = 9
        s = np.sort(rng.uniform(0, 1, nn))
        s[0], s[-1] = 0.0, 1.0
        xn = pad(np.column_stack([s * 1.37 + 0.11, 0.013 + 0.07133 * s * 1.37]))
        faces = np.column_stack([np.arange(nn - 1), np.arange(1, nn)])[:, ::-1].copy()
        c = Contact(faces, 2, dx=2 * hc, h=0.013, c0=20.0)
        t = xn[-1, :2] - xn[0, :2]
        t /= np.linalg.norm(t)
        nrm = np.array([-t[1], t[0]])  # the side the reversed faces push to
        pts = [xn[k, :2] + off * t + 0.5 * hc * nrm for k in range(1, nn - 1)
               for off in (-1e-9, -1e-12, 0.0, 1e-12, 1e-9)]
        P = particles(np.array(pts))
        a = np.zeros((len(pts), 3))
        fn = np.zeros((nn, 3))
        c.compute(P, xn, np.zeros_like(xn), a, fn, dt_cross=1e-4)
        expect = c.omega ** 2 * 0.5 * hc  # one face: omega^2 (h_c - d) at d = h_c / 2
        assert np.allclose(np.linalg.norm(a, axis=1), expect, rtol=1e-6)


@pytest.mark.parametrize("wdt, tol", [(0.96, 0.08), (0.48, 0.04), (0.24, 2e-3)])
def test_bounce_accuracy_against_omega_dt(wdt, tol):
    """An undamped penalty bounce is elastic only to the leap-frog error of the entry and exit
    of the spring's layer, which depends on where in a step the particle enters: over 20 entry
    phases the rebound speed / impact speed is 0.9445-1.0647 at omega_c dt = 0.96 (mean
    kinetic energy ratio 1.0055), 0.9715-1.0286 at 0.48 (1.0011), 0.9985-1.0015 at 0.24
    (1.0000), as measured when the test was written. The fluid's own step gives
    omega_c dt = cfl = 0.7 (omega_c = c0 / h). (test_elastic_bounce runs at omega_c dt = 1,
    where the bounce takes a whole number of steps and the error cancels.)"""
    xn = pad(np.array([[1.0, 0.0], [0.0, 0.0]]))
    faces = np.array([[0, 1]])
    hc, speed = 0.005, 1.0
    c = Contact(faces, 2, dx=2 * hc, h=0.013, c0=20.0, cfg=ContactConfig())
    dt = wdt / c.omega
    ratios = []
    for k in range(20):
        P = particles([[0.5, 1.5 * hc + k / 20 * speed * dt]], [[0.0, -speed]])
        leapfrog(P, c, xn, np.zeros((2, 3)), dt, int(2 * hc / speed / dt) + int(12 / wdt))
        assert P.x[0, 1] > hc and P.v[0, 1] > 0.0   # out of the layer, on its way back
        ratios.append(P.v[0, 1] / speed)
    ratios = np.array(ratios)
    print(f"omega dt {wdt}: rebound {ratios.min():.4f}-{ratios.max():.4f}, mean KE ratio {np.mean(ratios**2):.4f}")
    assert np.abs(ratios - 1.0).max() < tol
