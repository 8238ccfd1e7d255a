"""The mean-current hold of the wave scenes (fluid/mean_current.py): an exact, order-free
momentum sum, the relaxation it applies, and the floor-fed current it takes out."""
import math

import numpy as np
import pytest

from fluid.mean_current import MeanCurrentHold, fixed_momentum
from fluid.particles import Kind, Particles
from fluid.stokes import StokesWave
from fluid.wavemaker import WaveMaker


def test_fixed_point_momentum_is_exact_and_order_free():
    rng = np.random.default_rng(1)
    n = 5000
    m = rng.uniform(50.0, 300.0, n)
    v = rng.normal(0.0, 2.0, (n, 3))
    kind = rng.choice([int(Kind.FLUID), int(Kind.BOUNDARY)], n, p=[0.8, 0.2]).astype(np.int8)
    q = 2.0 ** (math.ceil(math.log2(m.sum() * 1e3)) - 62)
    a = np.zeros(3, dtype=np.int64)
    fixed_momentum(m, v, kind, n, 1.0 / q, a)
    f = kind == Kind.FLUID
    ref = np.array([math.fsum(m[f] * v[f, d]) for d in range(3)])
    assert np.allclose(a * q, ref, rtol=0.0, atol=n * q)
    # any order of the rows, and any split of them between ranks, adds the same integers
    p = rng.permutation(n)
    b = np.zeros(3, dtype=np.int64)
    fixed_momentum(m[p], v[p], kind[p], n, 1.0 / q, b)
    parts = np.zeros(3, dtype=np.int64)
    for lo, hi in ((0, 1234), (1234, 4000), (4000, n)):
        c = np.zeros(3, dtype=np.int64)
        fixed_momentum(m[p][lo:hi], v[p][lo:hi], kind[p][lo:hi], hi - lo, 1.0 / q, c)
        parts += c
    assert np.array_equal(a, b) and np.array_equal(a, parts)


class _Solver:
    """What the hook reads of a FluidSolver: P, t and the rank sum."""

    def __init__(self, P):
        self.P, self.t = P, 0.0

    def allreduce_sum(self, value):
        return value


def _layer(dim, heading=(1.0, 0.0)):
    wave = StokesWave(4.0, L=73.5, depth=6.0, deep=True, direction=heading)
    maker = WaveMaker(wave, dim=dim, t_ramp=2.0 * wave.T)
    n = 400
    P = Particles(n)
    rng = np.random.default_rng(3)
    up = dim - 1
    P.x0[:n, 0] = rng.uniform(0.0, 73.5, n)
    P.x0[:n, up] = rng.uniform(-6.0, 0.0, n)
    P.x[:n] = P.x0[:n]
    P.m[:n] = 1000.0 * rng.uniform(0.9, 1.1, n)
    P.kind[:n] = Kind.FLUID
    P.kind[:40] = Kind.BOUNDARY
    return wave, maker, P, n


@pytest.mark.parametrize("dim, heading", [(2, (1.0, 0.0)), (3, (1.0, 1.0))])
def test_hold_relaxes_the_mean_horizontal_velocity(dim, heading):
    """A uniform current u0 decays to the mean drift <U_s> along the heading (past the ramp)
    at the rate 1/tau; walls, the vertical and (2D) the third axis are left alone."""
    wave, maker, P, n = _layer(dim, heading)
    up = dim - 1
    hold = MeanCurrentHold(maker, P, dim, tau=2.0)
    f = P.kind[:n] == Kind.FLUID
    us = np.sum(P.m[:n][f] * wave.stokes_drift(P.x0[:n][f, up])) / np.sum(P.m[:n][f])
    assert hold.us_mean == pytest.approx(us, rel=1e-12)
    S = _Solver(P)
    S.t = 1.5 * maker.t_ramp  # past the ramp: r = 1
    u0 = np.array([0.7, -0.2, 0.3])
    P.v[:n] = u0
    P.a[:n] = 0.0
    hold(S)
    e = np.zeros(3)
    e[: 2 if dim == 3 else 1] = wave.direction[: 2 if dim == 3 else 1]
    h = np.arange(3) < dim - 1  # the horizontal axes (2D: x; 3D: x, y)
    want = np.where(h, -(u0 - us * e) / 2.0, 0.0)
    assert np.allclose(P.a[:n][f], want, rtol=1e-12, atol=1e-15)
    assert not np.any(P.a[:n][~f])
    S.t = 0.5 * maker.t_ramp  # half way up the half-cosine ramp: r = 1/2, target <U_s>/4
    P.a[:n] = 0.0
    hold(S)
    assert np.allclose(P.a[:n][f], np.where(h, -(u0 - 0.25 * us * e) / 2.0, 0.0), rtol=1e-12, atol=1e-15)
    S.t = 1.5 * maker.t_ramp
    # explicit relaxation over 3 tau: the gap shrinks by exp(-3) (to first order in dt)
    dt, steps = 0.002, 3000
    for _ in range(steps):
        P.a[:n] = 0.0
        hold(S)
        P.v[:n] += dt * P.a[:n]
    u = hold.mean_velocity(S)
    gap0 = (u0 - us * e)[h]
    gap = (u - us * e)[h]
    assert np.allclose(gap, gap0 * math.exp(-steps * dt / 2.0), rtol=2e-3)
    assert np.allclose(u[~h], u0[~h], rtol=0.0, atol=1e-12)


def test_bad_relaxation_time_refused():
    wave, maker, P, n = _layer(2)
    for tau in (0.0, -1.0, math.inf):
        with pytest.raises(ValueError, match="tau"):
            MeanCurrentHold(maker, P, 2, tau=tau)


def test_hold_takes_out_the_floor_fed_current():
    """stokes-73.5 from the developed start at dx 0.75 m (1,078 particles), 3 periods: the
    floor's work drives the water's mean u to 1.21 x the theory's mean drift (measured);
    with ``hold_current`` it stays within 3 % of it."""
    from cases.scenes import get

    ratios = {}
    for hold in (False, True):
        sc = get("stokes-73.5-developed")
        cfg = sc.resolve({"dx": "0.75", "hold_current": str(hold).lower(), "output_dt": "0"})
        model = sc.build(cfg)
        S = model.solver
        probe = MeanCurrentHold(model.maker, S.P, 2, tau=1.0)
        while S.t < 3.0 * model.wave.T:
            S.step()
        ratios[hold] = probe.mean_velocity(S)[0] / probe.us_mean
    assert ratios[False] > 1.1, ratios
    assert abs(ratios[True] - 1.0) < 0.05, ratios
