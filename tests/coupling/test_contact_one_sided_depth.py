"""One-sided faces with a shallow ``depth``: a drift (up to h_c / 2 at Contact.dt_limit) can
carry a particle from in front of the penetration check's band, delta / h_c > 0.9 (1 + depth /
h_c), past the layer's back d = -depth, where the face no longer sees it. With depth = 0.05
h_c a particle at 9 m/s (omega_c h_c = 7.7 m/s) went through the face and on at 4.4 m/s, 0.26
m behind it, with no error (3D: not even the crossing counter saw it; review helper)."""
import os
import sys

import numpy as np
import pytest

from coupling.contact import Contact, ContactConfig, StabilityError

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from test_contact import leapfrog, pad, particles  # noqa: E402

HC = 0.005


def approach(dim, V, depth):
    if dim == 2:
        xn = pad(np.array([[1.0, 0.0], [0.0, 0.0]]))
        faces = np.array([[0, 1]])
        P = particles([[0.5, 2 * HC]], [[0.0, -V]])
    else:
        xn = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
        faces = np.array([[0, 1, 2]])
        P = particles([[0.2, 0.2, 2 * HC]], [[0.0, 0.0, -V]])
    c = Contact(faces, dim, dx=2 * HC, h=0.013, c0=20.0, cfg=ContactConfig(depth=depth))
    dt = c.dt_limit(1.0, V)
    leapfrog(P, c, xn, np.zeros_like(xn), dt, int(8 * HC / V / dt) + 200)
    return P.x[0, dim - 1]


@pytest.mark.parametrize("dim", [2, 3])
def test_drift_past_a_shallow_layer_stops_the_run(dim):
    with pytest.raises(StabilityError, match="penetrated"):
        approach(dim, 9.0, 0.05 * HC)


@pytest.mark.parametrize("dim", [2, 3])
def test_slow_particle_still_bounces_off_a_shallow_layer(dim):
    assert approach(dim, 4.0, 0.05 * HC) > HC
