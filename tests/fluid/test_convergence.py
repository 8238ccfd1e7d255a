"""Convergence order of the solver's own SPH operators on a periodic lattice (no walls): the
continuity rate D rho/Dt = -rho div v (paper eq. 1) and the pressure part of Dv/Dt = -grad p / rho
(paper eq. 2), as the constructor of FluidSolver computes them (symmetric.py half lists and
forces.py full lists), for smooth periodic fields at fixed h/dx = 1.3 and several dx.

What converges, and what does not. On a regular lattice at fixed h/dx the SPH gradient has a
zeroth-order error: it is the exact gradient times 1 + eps, eps = (1/d) sum_j dx^d r_ij (-dW/dr)
- 1 the lattice's gradient normalisation (test_kernels.test_moments checks it at h = 2 dx; at
h = 1.3 dx it is +1.05 % in 2D and -0.65 % in 3D for the cubic spline, -2.6 % and -2.1 % for
Wendland C2). The error against the exact -rho0 div v therefore levels off at about |eps|: it
falls from 15 % (N = 8) to 0.01 % (N = 32, where the two errors cancel) and climbs back to 0.99 %
(N = 128), 2D cubic spline. What falls like (k h)^2 is the smoothing error, the error against
(1 + eps) x the exact: for a single Fourier mode on a lattice the operator is exactly
a(kh)/(kh) x the exact, a an odd analytic function, a(kh)/(kh) = 1 + eps - c (kh)^2 + ..., so
the slope of that error against N at fixed h/dx is 2. eps is computed here from the kernels'
formulas, not from the solver: a gradient off by a factor 1.01 leaves a 1 % floor, and its slope
falls to about zero.

Measured (N particles per period, 2D N = 16, 32, 64, 3D N = 12, 16, 24; error relative to the
exact's L2 norm; both loops give the same numbers to the digits shown):
                        against the exact        against (1 + eps) x exact     slopes
continuity 2D cubic     3.2e-2 1.3e-4 7.9e-3     4.20e-2 1.07e-2 2.68e-3      1.979 1.995
continuity 2D Wendland  6.1e-2 3.5e-2 2.8e-2     3.51e-2 8.89e-3 2.23e-3      1.982 1.995
continuity 3D cubic     7.4e-2 4.5e-2 2.4e-2     6.78e-2 3.87e-2 1.74e-2      1.950 1.975
continuity 3D Wendland  7.9e-2 5.4e-2 3.6e-2     5.80e-2 3.30e-2 1.48e-2      1.959 1.979
pressure   2D cubic     3.2e-2 7.1e-4 7.9e-3     4.22e-2 1.07e-2 2.69e-3      1.978 1.995
pressure   2D Wendland  6.1e-2 3.5e-2 2.8e-2     3.53e-2 8.93e-3 2.24e-3      1.981 1.995
pressure   3D cubic     7.5e-2 4.5e-2 2.4e-2     6.81e-2 3.89e-2 1.75e-2      1.949 1.974
pressure   3D Wendland  7.9e-2 5.4e-2 3.6e-2     5.83e-2 3.32e-2 1.49e-2      1.958 1.978
(2D down to N = 128 and 3D to N = 32: corrected slopes 1.999 and 1.987, the error against the
exact 0.99 % / 2.7 % / 1.6 % / 2.9 %, the floor. ``python tests/fluid/test_convergence.py
[--long]`` prints every case.)
"""
import math
import sys

import numpy as np
import pytest

from fluid.geometry import lattice
from fluid.particles import Kind, Particles
from fluid.solver import FluidConfig, FluidSolver

L = 1.0                  # period along every axis [m]
K = 2.0 * math.pi / L    # one wavelength per period
PHASE = (0.3, 1.1, 2.0)  # a phase per axis: no row sits on a node of every field
HF = 1.3                 # h / dx, the solver's default
RHO0, C0 = 1000.0, 20.0
LEVELS = {2: (16, 32, 64), 3: (12, 16, 24)}


class FullListSolver(FluidSolver):
    symmetric = False  # forces.py: every row sums its own full list


def dw_dq(kernel, q):
    """dW/dq of the kernels on their 2h support (the kernels' formulas, written out here so
    that eps does not come from the code under test)."""
    if kernel == "cubic":
        return np.where(q < 1.0, -3.0 * q + 2.25 * q * q, np.where(q < 2.0, -0.75 * (2.0 - q) ** 2, 0.0))
    return np.where(q < 2.0, -5.0 * q * (1.0 - 0.5 * q) ** 3, 0.0)


def norm(kernel, dim):
    if kernel == "cubic":
        return 10.0 / (7.0 * math.pi) if dim == 2 else 1.0 / math.pi
    return 7.0 / (4.0 * math.pi) if dim == 2 else 21.0 / (16.0 * math.pi)


def lattice_eps(kernel, dim, hf=HF):
    """eps = (1/d) sum_j dx^d r_ij (-dW/dr) - 1 on the lattice of spacing 1, h = hf."""
    R = int(math.ceil(2.0 * hf)) + 1
    ax = np.arange(-R, R + 1, dtype=float)
    g = np.stack(np.meshgrid(*([ax] * dim), indexing="ij"), -1).reshape(-1, dim)
    r = np.linalg.norm(g, axis=1)
    r = r[r > 0]
    return float(np.sum(-r * norm(kernel, dim) * dw_dq(kernel, r / hf)) / hf ** (dim + 1) / dim - 1.0)


def periodic_solver(cls, dim, N, kernel, rho=None, velocity=None, eos="tait"):
    """A solver on the N^dim cell-centred lattice of the periodic box [0, L]^dim (every axis
    periodic), no viscosity, no delta-SPH, no gravity; its constructor computes D rho/Dt and Dv/Dt."""
    dx = L / N
    x = lattice((0.0,) * dim, (L,) * dim, dx, dim)
    n = len(x)
    P = Particles(n)
    P.x[:n] = x
    P.x0[:n] = x
    P.kind[:n] = Kind.FLUID
    P.gid[:n] = np.arange(n)
    P.rho[:n] = RHO0 if rho is None else rho(x)
    P.m[:n] = P.rho[:n] * dx**dim  # the lattice's volume dx^d per row
    if velocity is not None:
        P.v[:n] = velocity(x)
    cfg = FluidConfig(dim=dim, dx=dx, h_factor=HF, kernel=kernel, rho0=RHO0, c0=C0, eos=eos,
                      alpha=0.0, beta=0.0, delta=0.0, xsph=0.0, g=0.0,
                      periodic=[(d, 0.0, L) for d in range(dim)])
    return cls(cfg, P)


def continuity_errors(cls, dim, N, kernel):
    """L2 error of D rho/Dt for v_d = U sin(k x_d + phase_d) against -rho0 U k sum_d cos(...),
    relative to the exact's L2 norm: (against the exact, against (1 + eps) x the exact)."""
    U = 0.1

    def velocity(x):
        v = np.zeros_like(x)
        for d in range(dim):
            v[:, d] = U * np.sin(K * x[:, d] + PHASE[d])
        return v
    S = periodic_solver(cls, dim, N, kernel, velocity=velocity)
    n = S.P.n_local
    x = S.P.x[:n]  # rows as the solver keeps them (sorted, wrapped)
    exact = -RHO0 * U * K * sum(np.cos(K * x[:, d] + PHASE[d]) for d in range(dim))
    scale = np.sqrt(np.mean(exact**2))
    eps = lattice_eps(kernel, dim)
    got = S.P.drho[:n]
    return (np.sqrt(np.mean((got - exact) ** 2)) / scale,
            np.sqrt(np.mean((got - (1.0 + eps) * exact) ** 2)) / scale,
            np.sum(got * exact) / np.sum(exact * exact))


def pressure_errors(cls, dim, N, kernel, eos="tait", amp=0.01):
    """L2 error of Dv/Dt for rho = rho0 (1 + amp sum_d sin(k x_d + phase_d)) and p from the EOS
    against -grad p / rho = -c^2(rho) grad rho / rho, relative to the exact's L2 norm:
    (against the exact, against (1 + eps) x the exact)."""
    def rho(x):
        return RHO0 * (1.0 + amp * sum(np.sin(K * x[:, d] + PHASE[d]) for d in range(dim)))
    S = periodic_solver(cls, dim, N, kernel, rho=rho, eos=eos)
    n = S.P.n_local
    x, r = S.P.x[:n], S.P.rho[:n]
    c2 = C0**2 * (r / RHO0) ** 6 if eos == "tait" else C0**2  # dp/drho, gamma = 7
    exact = np.zeros((n, 3))
    for d in range(dim):
        exact[:, d] = -c2 * RHO0 * amp * K * np.cos(K * x[:, d] + PHASE[d]) / r
    scale = np.sqrt(np.mean(np.sum(exact**2, axis=1)))
    eps = lattice_eps(kernel, dim)
    got = S.P.a[:n]
    return (np.sqrt(np.mean(np.sum((got - exact) ** 2, axis=1))) / scale,
            np.sqrt(np.mean(np.sum((got - (1.0 + eps) * exact) ** 2, axis=1))) / scale,
            np.sum(got * exact) / np.sum(exact * exact))


def slopes(Ns, errors):
    return -np.diff(np.log(errors)) / np.diff(np.log(np.asarray(Ns, dtype=float)))


def limit(Ns, ratios):
    """Richardson extrapolation of the two finest levels' ratios <got, exact>/<exact, exact>
    (order 2) to dx -> 0 at fixed h/dx: 1 + eps for a consistent operator."""
    f = (Ns[-1] / Ns[-2]) ** 2
    return ratios[-1] + (ratios[-1] - ratios[-2]) / (f - 1.0)


def test_lattice_normalisation_at_the_default_h():
    """The zeroth-order floor the tests below take out: eps at h = 1.3 dx, and at h = 2 dx within
    test_kernels.test_moments' bound."""
    assert lattice_eps("cubic", 2) == pytest.approx(0.010543, abs=2e-6)
    assert lattice_eps("cubic", 3) == pytest.approx(-0.006516, abs=2e-6)
    assert lattice_eps("wendland", 2) == pytest.approx(-0.026079, abs=2e-6)
    assert lattice_eps("wendland", 3) == pytest.approx(-0.021104, abs=2e-6)
    for kernel in ("cubic", "wendland"):
        for dim in (2, 3):
            assert abs(lattice_eps(kernel, dim, 2.0)) < 1e-3


def check_order(dim, kernel, errs):
    """The bounds, from the measurement (module docstring; min/max over both kernels, both
    loops, continuity and pressure): slopes of the corrected error > 1.9 (measured 1.949 to
    1.995: a first-order operator gives 1, an inconsistent one 0); the finest level's corrected
    error < 0.2 (k h)^2 (measured 0.128 to 0.165 (k h)^2); the Richardson limit of the ratio
    within 1e-3 of 1 + eps (measured 1.4e-5 in 2D, 3.3e-4 in 3D: a gradient off by 1 % misses by
    1e-2; without it the slope alone can pass, the 1 % floor cancelling part of the (k h)^2 error
    where they have opposite signs)."""
    Ns = LEVELS[dim]
    errs = np.array(errs)
    s = slopes(Ns, errs[:, 1])
    assert np.all(s > 1.9), (errs, s)
    kh = K * HF * L / Ns[-1]
    assert errs[-1, 1] < 0.2 * kh**2, errs
    eps = lattice_eps(kernel, dim)
    assert abs(limit(Ns, errs[:, 2]) - (1.0 + eps)) < 1e-3, (errs, eps)
    # against the exact itself: within the floor |eps| and the smoothing error
    assert errs[-1, 0] <= abs(eps) + errs[-1, 1] + 1e-12, errs


@pytest.mark.parametrize("cls", [FluidSolver, FullListSolver], ids=["symmetric", "full"])
@pytest.mark.parametrize("kernel", ["cubic", "wendland"])
@pytest.mark.parametrize("dim", [2, 3])
def test_continuity_rate_converges_at_second_order(dim, kernel, cls):
    """D rho/Dt of v_d = U sin(k x_d + phase_d) (every component, every axis): the
    (1 + eps)-corrected error falls like (k h)^2, and its limit is 1 + eps."""
    check_order(dim, kernel, [continuity_errors(cls, dim, N, kernel) for N in LEVELS[dim]])


@pytest.mark.parametrize("cls", [FluidSolver, FullListSolver], ids=["symmetric", "full"])
@pytest.mark.parametrize("kernel", ["cubic", "wendland"])
@pytest.mark.parametrize("dim", [2, 3])
def test_pressure_gradient_converges_at_second_order(dim, kernel, cls):
    """Dv/Dt (no viscosity, no gravity) of a smooth periodic density, Tait pressure: the
    (1 + eps)-corrected error against -grad p / rho falls like (k h)^2, and its limit is 1 + eps."""
    check_order(dim, kernel, [pressure_errors(cls, dim, N, kernel) for N in LEVELS[dim]])


if __name__ == "__main__":  # the measurement behind the bounds
    levels = {2: (8, 16, 32, 64, 128), 3: (8, 12, 16, 24, 32)} if "--long" in sys.argv else LEVELS
    for what, f in (("continuity", continuity_errors), ("pressure", pressure_errors)):
        for dim in (2, 3):
            for kernel in ("cubic", "wendland"):
                for cls in (FluidSolver, FullListSolver):
                    Ns = levels[dim]
                    e = np.array([f(cls, dim, N, kernel) for N in Ns])
                    print(f"{what:10s} {dim}D {kernel:8s} {cls.__name__:14s} eps {lattice_eps(kernel, dim):+.4e}")
                    print("   N            ", " ".join(f"{N:9d}" for N in Ns))
                    print("   kh           ", " ".join(f"{K * HF * L / N:9.4f}" for N in Ns))
                    print("   err vs exact ", " ".join(f"{v:9.3e}" for v in e[:, 0]),
                          " slopes", np.round(slopes(Ns, e[:, 0]), 3))
                    print("   err vs (1+e) ", " ".join(f"{v:9.3e}" for v in e[:, 1]),
                          " slopes", np.round(slopes(Ns, e[:, 1]), 3),
                          " finest / (kh)^2", round(e[-1, 1] / (K * HF * L / Ns[-1]) ** 2, 4))
                    print("   ratio        ", " ".join(f"{v:9.6f}" for v in e[:, 2]),
                          f" limit - (1+eps) {limit(Ns, e[:, 2]) - 1 - lattice_eps(kernel, dim):+.3e}")
