"""Regression tests of coupling defects found in review: the damped contact time-step bound
with light nodes, contact behind a one-sided face deeper than the contact thickness, the
Coupled argument checks, the completion pair counter over several fluid ranks, and no
per-particle arrays in the fluid's dt proposal."""
import math
import os
import sys
import tracemalloc
import types

import numpy as np
import pytest

from coupling.contact import Contact, ContactConfig
from coupling.coupled import Coupled, FluidSide

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from test_contact import pad, particles  # noqa: E402
from test_coupled import plate  # noqa: E402


def two_mass_amplitude(ratio, zeta, cfl, steps=400):
    """A particle (mass 1) preloaded against a face translating as one body of mass 1/ratio
    (the mass dt_limit sees at each node), stepped at Contact.dt_limit with the coupled k = 1
    scheme (coupling/coupled.py): the face's central difference with the force of the last
    evaluation and the secant velocity, the particle's kick-drift-kick. Returns the largest
    |offset from the equilibrium| / h_c over the last 50 steps and whether it is in contact."""
    m, M, hc = 1.0, 1.0 / ratio, 0.01
    xn = pad(np.array([[1.0, 0.0], [-1.0, 0.0]]))            # one face, normal +y
    c = Contact(np.array([[0, 1]]), 2, dx=2 * hc, h=0.026, c0=20.0,
                cfg=ContactConfig(damping=zeta, cfl=cfl), node_mass=np.array([M, M]))
    dt = c.dt_limit(m, 0.0)
    f0 = 0.5 * m * c.w2 * hc                                   # preload: equilibrium at delta = hc / 2
    P = particles([[0.0, 0.7 * hc]], m=m)                      # started 0.2 hc off it
    vn = np.zeros((2, 3))
    a, fn = np.zeros((1, 3)), np.zeros((2, 3))

    def acc():
        a[:] = 0.0
        fn[:] = 0.0
        c.compute(P, xn, vn, a, fn, check=False)
        a[0, 1] -= f0 / m
        return fn[:, 1].sum() + f0                              # on the face: reaction and -preload

    F, w, amp = acc(), 0.0, []
    for _ in range(steps):
        w += dt * F / M
        xn[:, 1] += dt * w
        vn[:, 1] = w
        P.v[0] += 0.5 * dt * a[0]
        P.x[0] += dt * P.v[0]
        F = acc()
        P.v[0] += 0.5 * dt * a[0]
        amp.append(abs(P.x[0, 1] - xn[0, 1] - 0.5 * hc) / hc)
    return max(amp[-50:]), c.stats[0]


@pytest.mark.parametrize("ratio, zeta, cfl", [(10.0, 0.5, 0.5), (100.0, 0.2, 0.5), (100.0, 0.2, 0.99)])
def test_damped_contact_bound_is_stable_with_light_nodes(ratio, zeta, cfl):
    """dt_limit must use the damping ratio of the two-mass mode, zeta sqrt(1 + m / M): with
    zeta alone the bound was 2-3 x too large for light nodes and the contact blew up at the
    default cfl 0.5 (offset 1.9e4 h_c after 400 steps for m / M = 100, zeta = 0.2; particle
    thrown off). Now the oscillation decays (measured < 1e-5 h_c)."""
    amp, contacts = two_mass_amplitude(ratio, zeta, cfl)
    assert contacts == 1, "the particle left the face"
    assert amp < 0.01


def test_damped_contact_bound_formula():
    c = Contact(np.array([[0, 1]]), 2, dx=0.02, h=0.026, c0=20.0,
                cfg=ContactConfig(damping=0.3, cfl=1.0), node_mass=np.array([0.25, 0.25]))
    r = 4.0                                                    # m_max 1 over M 0.25
    ze = 0.3 * math.sqrt(1.0 + r)
    w = c.omega * math.sqrt(1.0 + r)
    assert c.dt_limit(1.0, 0.0) == pytest.approx(2.0 / w * (math.sqrt(1.0 + ze * ze) - ze), rel=1e-12)
    # fixed nodes or no damping: the undamped / single-mass bound as before
    c0 = Contact(np.array([[0, 1]]), 2, dx=0.02, h=0.026, c0=20.0, cfg=ContactConfig(damping=0.3, cfl=1.0))
    assert c0.dt_limit(1.0, 0.0) == pytest.approx(2.0 / c0.omega * (math.sqrt(1.09) - 0.3), rel=1e-12)


@pytest.mark.parametrize("dim", [2, 3])
def test_particle_deeper_than_thickness_is_pushed_out_up_to_depth(dim):
    """ContactConfig.depth > thickness: a particle up to depth behind a one-sided face is
    pushed out. The face grid was inflated by the thickness only, so a particle more than
    h_c behind the face found no face (push 0 instead of 2.5 and 3.5 w^2 h_c)."""
    hc = 0.01
    if dim == 2:
        xn = pad(np.array([[1.0, 0.0], [-1.0, 0.0]]))
        faces = np.array([[0, 1]])
        P = particles([[0.0, -k * hc] for k in (0.5, 1.5, 2.5)])
    else:
        xn = np.array([[-1.0, -1.0, 0.0], [1.0, -1.0, 0.0], [0.0, 1.0, 0.0]])
        faces = np.array([[0, 1, 2]])
        P = particles([[0.0, 0.0, -k * hc] for k in (0.5, 1.5, 2.5)])
    c = Contact(faces, dim, dx=2 * hc, h=0.026, c0=20.0, cfg=ContactConfig(depth=3 * hc))
    a, fn = np.zeros((3, 3)), np.zeros((len(xn), 3))
    c.compute(P, xn, np.zeros_like(xn), a, fn)
    assert np.allclose(a[:, dim - 1] / (c.w2 * hc), [1.5, 2.5, 3.5], rtol=1e-12)
    assert c.stats[2] == 3                                     # all three behind the face
    assert np.abs(a.sum(axis=0) + fn.sum(axis=0)).max() < 1e-12 * np.abs(a).sum()


@pytest.fixture(scope="module")
def plate_model():
    return plate()


@pytest.mark.parametrize("kw, field", [
    (dict(dt_max=math.nan), "dt_max"), (dict(dt_max=-1.0), "dt_max"), (dict(dt_max=0.0), "dt_max"),
    (dict(dt_max="x"), "dt_max"), (dict(two_sided=[False, True]), "two_sided"),
    (dict(face_sets=[]), "face_sets"),
])
def test_coupled_arguments_are_checked(plate_model, kw, field):
    """dt_max nan was dropped silently by min() (the run went on without a cap), <= 0 failed
    later with a message blaming the limits, two_sided with more entries than face sets was
    truncated by zip, no face set failed inside numpy."""
    c = plate_model.c
    kw = dict(kw)
    names = kw.pop("face_sets", "wet")
    with pytest.raises(ValueError, match=rf"field '{field}' = .*; allowed: "):
        Coupled(c.fluid_solver, c.structure, names, **kw)


def test_completion_pair_counter_is_reduced_over_fluid_ranks():
    """FluidSide._reduce_counters reduced stats[0:4] but left stats[4] (the kernel
    completion's pair count) at this rank's part: an MPI run reported another number than
    the serial one."""
    C = Contact(np.array([[0, 1]]), 2, dx=0.02, h=0.026, c0=20.0)
    C.stats[:] = [3.0, 0.2, 1.0, 5.0, 7.0]
    other = np.array([4.0, 0.4, 0.0, 6.0, 11.0, 2.0])          # the second rank's counters, 2 crossings

    class TwoRanks:
        def fluid_gather(self, vec):
            return np.vstack([np.asarray(vec, dtype=float), other])

    side = types.SimpleNamespace(contact=C, tr=TwoRanks())
    FluidSide._reduce_counters(side, 10, 1)
    assert C.stats.tolist() == [7.0, 0.4, 1.0, 11.0, 18.0]
    assert C.crossings == 13


def test_fluid_proposal_allocates_no_particle_arrays():
    """FluidSide.limit ran every window; it built a mask, a masked mass copy and a node speed
    array (measured 4.9 kB for 562 particles). Now it allocates no array of particle size."""
    m = plate(dx=0.05)
    F = m.c.F
    n = F.solver.P.n_local
    F.limit()
    tracemalloc.start()
    tracemalloc.reset_peak()
    F.limit()
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert n > 500
    assert peak < 4 * n, (peak, n)


def test_interface_mass_of_a_partly_constrained_node_is_its_mass():
    """interface_masses gave inf (no bound on the contact dt from that node) to a node with
    any translation fixed (a roller, free along y) or with any prescribed DOF (a driven
    rotation only), though the contact pushes it along its free translation; measured
    [inf, 5, inf] for lumped masses [2.5, 5, 2.5]. Only a node with no free translation is
    immovable."""
    from structure import BeamSection, Material, Structure, StructureMesh
    from coupling.coupled import interface_masses

    def beam(constrain):
        s = Structure(StructureMesh.line(3, 1.0), name="beam")
        s.add_beams(BeamSection.rectangle(Material(1e9, 0.3, 1000.0), 1.0, 0.01, plane_strain=True))
        constrain(s)
        s.finalize()
        return s, s.m_nodal.reshape(-1, s.ndn)[:, 0]

    def partly(s):
        s.fix("start", "ux")                                   # roller
        s.prescribe("end", "rz", lambda t: 0.0, kind="velocity")   # only its rotation driven

    s, lumped = beam(partly)
    assert np.array_equal(interface_masses(s, np.arange(4)), lumped)

    def fully(s):
        s.fix("start", "translations")
        s.fix("end", "uy")
        s.prescribe("end", "ux", lambda t: 0.0, kind="velocity")

    s, lumped = beam(fully)
    m = interface_masses(s, np.arange(4))
    assert np.isinf(m[[0, 3]]).all() and np.array_equal(m[1:3], lumped[1:3])


def test_airbag_structure_restart_at_its_stable_step_is_exact():
    """A structure with an airbag stepped at its own stable dt (the bag's gas stiffness is in
    it, from the unit-pressure load of the last refresh), stopped, saved through an npz as the
    runner saves, loaded into a fresh model and continued: the same bits as the uninterrupted
    run. Before, load_state recomputed the unit load at the loaded x, not at the last refresh's
    (one drift earlier): the first continued dt moved by 1.0e-11 s of 2.67e-4 s and x by 3.7e-12 m."""
    import io

    from structure import Material, MembraneSection, Structure, StructureMesh

    def build():
        s = Structure(StructureMesh.sphere(0.5, refine=2))
        s.add_membranes(MembraneSection(Material(1e8, 0.3, 1000.0), 5e-4))
        s.add_airbag("surface", R_gas=287.0, T=293.15, p_ambient=101325.0, mass_flow=lambda t: 0.01,
                     porosity=1e-6)
        return s.finalize()

    s = build()
    for _ in range(50):
        s.advance()
    buf = io.BytesIO()
    np.savez(buf, **s.state())
    buf.seek(0)
    with np.load(buf) as z:
        st = {k: z[k] for k in z.files}
    dt = s.stable_dt()
    for _ in range(50):
        s.advance()
    s2 = build()
    s2.load_state(st)
    assert s2.stable_dt() == dt
    for _ in range(50):
        s2.advance()
    assert np.array_equal(s2.x, s.x) and np.array_equal(s2.v, s.v)
    assert s2.energy.last == s.energy.last
    assert s2.sample() == s.sample()
