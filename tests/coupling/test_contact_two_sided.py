"""Two-sided faces (a gate or a plate wetted on both sides): a particle that reaches or
crosses the mid-surface is a lost contact and stops the run (review helper). Their push
changes sign at d = 0, so stats[1] (delta / h_c <= 1) never reached the penetration check's
0.9 (1 + depth / h_c) = 1.8: at 8 m/s against omega_c h_c = 7.7 m/s a particle went through
the face, came out on the far side at 8.4 m/s and the run went on (in 3D not even the
crossing counter saw it)."""
import os
import sys
import types

import numpy as np
import pytest

from coupling.contact import Contact, StabilityError
from coupling.coupled import FluidSide

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from test_contact import leapfrog, pad, particles  # noqa: E402

HC = 0.005


def one_face(dim, z, vz):
    """One two-sided face through the origin, normal +y (2D) / +z (3D), and a particle at
    height z with normal speed vz."""
    if dim == 2:
        xn = pad(np.array([[1.0, 0.0], [0.0, 0.0]]))
        faces = np.array([[0, 1]])
        P = particles([[0.5, z]], [[0.0, vz]])
    else:
        xn = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
        faces = np.array([[0, 1, 2]])
        P = particles([[0.2, 0.2, z]], [[0.0, 0.0, vz]])
    c = Contact(faces, dim, dx=2 * HC, h=0.013, c0=20.0, two_sided=True)
    return xn, c, P


def approach(dim, V):
    """Kick-drift-kick of a particle coming at V at a two-sided face at Contact.dt_limit.
    Returns (final normal position, final normal speed)."""
    xn, c, P = one_face(dim, 2 * HC, -V)
    dt = c.dt_limit(1.0, V)
    leapfrog(P, c, xn, np.zeros_like(xn), dt, int(8 * HC / V / dt) + 200)
    return P.x[0, dim - 1], P.v[0, dim - 1]


@pytest.mark.parametrize("dim", [2, 3])
def test_particle_through_a_two_sided_face_stops_the_run(dim):
    # omega_c h_c = 7.69 m/s: 8 m/s is more than the layer can stop
    with pytest.raises(StabilityError, match="two-sided face"):
        approach(dim, 8.0)


@pytest.mark.parametrize("dim", [2, 3])
def test_slower_particle_bounces_off_a_two_sided_face(dim):
    z, vz = approach(dim, 3.0)          # stopped within 0.39 h_c: no stop, an elastic rebound
    assert z > HC and abs(vz - 3.0) < 1e-3 * 3.0


@pytest.mark.parametrize("dim", [2, 3])
def test_a_drift_over_the_mid_surface_is_seen(dim):
    """A drift may be h_c / 2 long (the dt bound): from +0.15 h_c to -0.15 h_c it jumps the
    band |d| < 0.1 h_c; the crossing of the face in the last drift is seen from d < dt v_rel."""
    xn, c, P = one_face(dim, -0.15 * HC, -10.0)
    dt = 0.3 * HC / 10.0
    assert dt <= c.dt_limit(1.0, 10.0)
    a, fn = np.zeros((1, 3)), np.zeros((len(xn), 3))
    with pytest.raises(StabilityError, match="crossed a two-sided face"):
        c.compute(P, xn, np.zeros_like(xn), a, fn, dt_cross=dt)
    # the same particle sliding along the face: not a crossing (0.85 of the layer)
    P.v[0, :] = 0.0
    P.v[0, 0] = 10.0
    c.compute(P, xn, np.zeros_like(xn), a, fn, dt_cross=dt)


def test_two_sided_crossing_is_reduced_over_fluid_ranks():
    """Several fluid ranks: the check runs on the reduced counters; a crossing on another
    rank stops this one too."""
    C = Contact(np.array([[0, 1]]), 2, dx=0.02, h=0.026, c0=20.0, two_sided=True)
    C.stats[:] = [3.0, 0.2, 0.0, 5.0, 0.0]
    C.through[0] = 0.2
    other = np.array([4.0, 0.4, 0.0, 6.0, 0.0, 0.0, 1.05])     # the second rank: a crossing

    class TwoRanks:
        def fluid_gather(self, vec):
            return np.vstack([np.asarray(vec, dtype=float), other])

    side = types.SimpleNamespace(contact=C, tr=TwoRanks())
    with pytest.raises(StabilityError, match="crossed a two-sided face"):
        FluidSide._reduce_counters(side, 0, 0)


def test_a_drift_over_the_mid_surface_near_an_edge_is_seen():
    """The same drift (normal -10 m/s, from +0.15 h_c to -0.15 h_c) over the diagonal edge of
    two coplanar triangles, with a tangential 5 m/s each way: it crossed the plane in face 0
    and now projects on face 1, which saw no crossing of its own (the crossing point is outside
    it) and pushed the particle on through (a_z -1.0e4 m/s^2, through 0.85 < 0.9, no stop;
    review helper). Every two-sided face in the particle's cell now tests its own crossing."""
    xn = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]])
    faces = np.array([[0, 1, 2], [0, 2, 3]])             # the edge (0, 2) on y = x
    c = Contact(faces, 3, dx=2 * HC, h=0.013, c0=20.0, two_sided=True)
    dt = 0.3 * HC / 10.0
    assert dt <= c.dt_limit(1.0, 11.2)
    p, v = np.array([0.4999, 0.5001, -0.15 * HC]), np.array([-5.0, 5.0, -10.0])
    back = p - (p[2] / v[2]) * v                         # where it crossed the plane z = 0
    assert back[1] < back[0] and p[1] > p[0]             # in face 0; now over face 1
    a, fn = np.zeros((1, 3)), np.zeros((len(xn), 3))
    with pytest.raises(StabilityError, match="crossed a two-sided face"):
        c.compute(particles([p], [v]), xn, np.zeros_like(xn), a, fn, dt_cross=dt)


def test_a_drift_over_the_line_near_a_shared_node_is_seen_2d():
    """2D analogue: two collinear two-sided segments meeting at x = 0.5; a drift from +0.15 h_c
    to -0.15 h_c with a tangential 5 m/s crosses the line in segment 0 and ends over segment 1.
    Segment 0 no longer held the particle (s >= 1: its crossing test was never reached) and
    segment 1's crossing point lay outside it: no stop (through 0.85), and segment 1 pushed
    the particle on to the far side. Every two-sided face in the cell now tests its own."""
    xn = pad(np.array([[0.0, 0.0], [0.5, 0.0], [1.0, 0.0]]))
    faces = np.array([[1, 0], [2, 1]])                    # normal +y, node 1 shared
    c = Contact(faces, 2, dx=2 * HC, h=0.013, c0=20.0, two_sided=True)
    dt = 0.3 * HC / 10.0
    assert dt <= c.dt_limit(1.0, 11.2)
    p, v = np.array([0.5001, -0.15 * HC]), np.array([5.0, -10.0])
    back = p - (p[1] / v[1]) * v                          # where it crossed y = 0
    assert back[0] < 0.5 < p[0]                           # in segment 0; now over segment 1
    a, fn = np.zeros((1, 3)), np.zeros((len(xn), 3))
    with pytest.raises(StabilityError, match="crossed a two-sided face"):
        c.compute(particles([p], [v]), xn, np.zeros_like(xn), a, fn, dt_cross=dt)
