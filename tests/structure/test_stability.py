"""Stability guards: a structure whose motion blows up stops with StabilityError naming the
step, time, node (or body) and quantity, instead of handing NaN to the coupled fluid or
spinning in the rigid-body sub-steps."""
import math

import numpy as np
import pytest

from structure import BeamSection, Material, RigidBody, StabilityError, Structure, StructureMesh


def test_non_finite_motion_stops_the_structure_with_its_node():
    s = Structure(StructureMesh.line(8, 1.0))
    s.add_beams(BeamSection.rectangle(Material(E=70e9, nu=0.3, rho=2700.0), b=0.02, h=0.02))
    s.fix("start")
    # a prescription that leaves the reals at t = 2 ms (a user function gone wrong)
    s.prescribe("end", ["uy"], lambda t: 0.0 if t < 2e-3 else math.nan)
    s.finalize()
    dt = s.stable_dt()
    with pytest.raises(StabilityError, match=r"structure unstable at step \d+, t = .* node 8 has a "
                                             r"non-finite (position|velocity) \((uy|y)\)"):
        for _ in range(int(4e-3 / dt) + 2):
            s.advance(dt)
    assert s.t >= 2e-3 - dt


def test_a_blown_up_spin_stops_instead_of_sub_stepping_for_ever():
    b = RigidBody(3, 1.0, [1.0, 2.0, 3.0], [0.0, 0.0, 0.0], omega=[0.0, 0.0, 1e9], name="lid")
    q0 = b.q.copy()
    with pytest.raises(StabilityError, match=r"rigid body 'lid': angular momentum .* blown up"):
        b.step(1e-3)  # 1e6 rad in one step: 5e7 sub-steps of max_angle
    assert np.array_equal(b.q, q0)  # left where it was
    ok = RigidBody(3, 1.0, [1.0, 2.0, 3.0], [0.0, 0.0, 0.0], omega=[0.0, 0.0, 100.0])
    ok.step(1e-3)  # 0.1 rad: 5 sub-steps
    assert np.isclose(np.linalg.norm(ok.q), 1.0)


@pytest.mark.parametrize("kind", ["beam2d", "beam3d", "membrane", "shell"])
def test_a_collapsed_element_stops_with_a_stability_error(kind):
    """Two nodes of an element driven onto each other (a blown-up run, found by a review
    helper: a membrane at 1.05 x its limit reached |x| = 1.5e16 m, still finite, and then
    divided by a zero area): StabilityError naming the group, not numba's ZeroDivisionError,
    so that the runner records the run as unstable."""
    from structure import MembraneSection, ShellSection
    mat = Material(E=210e9, nu=0.3, rho=7850.0)
    if kind.startswith("beam"):
        s = Structure(StructureMesh.line(2, 1.0, dim=3 if kind == "beam3d" else 2))
        s.add_beams(BeamSection.rectangle(mat, 0.02, 0.02))
    else:
        s = Structure(StructureMesh.rectangle(2, 2, 1.0, 1.0))
        if kind == "membrane":
            s.add_membranes(MembraneSection(mat, 0.001))
        else:
            s.add_shells(ShellSection(mat, 0.01))
    s.finalize()
    s.x[1] = s.x[0]
    group = "beams" if kind.startswith("beam") else kind + "s"
    with pytest.raises(StabilityError, match=rf"an element of group '{group}' collapsed to zero length or "
                                             rf"area at step 0, t = 0 s"):
        s.advance()
