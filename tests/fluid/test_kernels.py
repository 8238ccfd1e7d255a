"""Kernel moments on a lattice: zeroth = 1, first = 0, gradient consistency sum V x_ji grad W = I (h = 2 dx)."""
import math

import numpy as np
import pytest

from fluid.geometry import lattice
from fluid.kernels import CUBIC, WENDLAND_C2, dw_dq, sigma, w


@pytest.mark.parametrize("kernel_id", [CUBIC, WENDLAND_C2])
@pytest.mark.parametrize("dim", [2, 3])
def test_moments(kernel_id, dim):
    dx = 0.1
    h = 2.0 * dx  # lattice sums converge to the integrals as dx/h falls
    pts = lattice((-1.0,) * dim, (1.0,) * dim, dx, dim)
    xi = np.zeros(3)
    xi[:dim] = 0.0123  # off-lattice point
    d = xi - pts
    r = np.linalg.norm(d, axis=1)
    s = sigma(kernel_id, dim, h)
    W = np.array([w(kernel_id, q, s) for q in r / h])
    dW = np.array([dw_dq(kernel_id, q, s) for q in r / h]) / h
    V = dx**dim
    assert abs(np.sum(W) * V - 1.0) < 2e-3
    first = (W[:, None] * (-d)).sum(axis=0) * V
    assert np.all(np.abs(first) < 1e-3 * h)
    grad = np.where(r[:, None] > 0, dW[:, None] * d / np.maximum(r, 1e-300)[:, None], 0.0)
    M = np.einsum("ja,jb->ab", -d, grad) * V  # sum_j V_j x_ji (x) grad_i W_ij = I
    assert np.allclose(M[:dim, :dim], np.eye(dim), atol=5e-3)


@pytest.mark.parametrize("kernel_id", [CUBIC, WENDLAND_C2])
def test_integral_and_support(kernel_id):
    # radial quadrature of the 2D and 3D normalisation, and compact support at q = 2
    q = np.linspace(0, 2, 20001)
    for dim, shell in ((2, 2 * np.pi * q), (3, 4 * np.pi * q**2)):
        Wq = np.array([w(kernel_id, qq, sigma(kernel_id, dim, 1.0)) for qq in q])
        assert abs(np.trapezoid(Wq * shell, q) - 1.0) < 1e-6
    assert w(kernel_id, 2.0, 1.0) == 0.0 and dw_dq(kernel_id, 2.0, 1.0) == 0.0
    # dW/dq is the derivative of W
    s = 1.0
    for qq in (0.3, 0.99, 1.01, 1.7):
        num = (w(kernel_id, qq + 1e-6, s) - w(kernel_id, qq - 1e-6, s)) / 2e-6
        assert abs(num - dw_dq(kernel_id, qq, s)) < 1e-6


def test_bad_kernel_id():
    with pytest.raises(ValueError, match="kernel_id"):
        sigma(7, 2, 1.0)


@pytest.mark.parametrize("kernel_id", [CUBIC, WENDLAND_C2])
def test_pair_loop_gradients_are_the_kernels_derivative(kernel_id):
    """The continuity loops' gradient of each kernel (forces.kernel_gradient_cubic / _wendland)
    gives F = (dW/dq)/(h r), r and D = 1/(r (r^2 + eta^2)) on 0 < q < 2, both sides of the
    cubic spline's joint at q = 1, and not the other kernel's; the branch-free cubic dW/dq is
    the kernel's."""
    from fluid.forces import kernel_gradient_cubic, kernel_gradient_wendland
    from fluid.kernels import dw_dq_cubic

    grads = {CUBIC: kernel_gradient_cubic, WENDLAND_C2: kernel_gradient_wendland}
    h = 0.013
    s = sigma(kernel_id, 3, h)
    eta2 = 0.01 * h * h
    rng = np.random.default_rng(2)
    for q in np.concatenate([np.linspace(0.001, 1.999, 401), rng.uniform(0.001, 2.0, 2000)]):
        r2 = (q * h) ** 2
        F, r, D = grads[kernel_id](r2, 1.0 / h, s, eta2)
        r_ref = math.sqrt(r2)
        assert r == pytest.approx(r_ref, rel=1e-15)
        assert D == pytest.approx(1.0 / (r_ref * (r2 + eta2)), rel=1e-14)
        assert F == pytest.approx(dw_dq(kernel_id, q, s) / (h * r_ref), rel=1e-12, abs=1e-14 * s / h**2)
        if kernel_id == CUBIC:
            assert dw_dq_cubic(q, s) == pytest.approx(dw_dq(CUBIC, q, s), rel=1e-12, abs=1e-14 * s)
    other = grads[WENDLAND_C2 if kernel_id == CUBIC else CUBIC]
    q = 0.7
    assert other((q * h) ** 2, 1.0 / h, s, eta2)[0] != pytest.approx(dw_dq(kernel_id, q, s) / (h * q * h), rel=1e-3)


@pytest.mark.parametrize("h", [1e-2, 5e-4, 1e-6])
def test_pair_gradient_of_coincident_rows_is_finite_at_any_h(h):
    """Two rows at one point (r = 0): the pair factor F stays finite and the delta-SPH factor
    r^2 F r D is 0 (found by a review helper: with r = sqrt(r2) + 1e-300, D = 1/(r (r^2 +
    eta^2)) overflowed once h < 0.75 mm, F became NaN for the cubic spline and r^2 F r D NaN
    for both kernels, and the stability guard stopped the run); for r > 0 the same bits."""
    from fluid.forces import kernel_gradient_cubic, kernel_gradient_wendland
    eta2 = 0.01 * h * h
    for grad in (kernel_gradient_cubic, kernel_gradient_wendland):
        F, r, D = grad(0.0, 1.0 / h, 1.0, eta2)
        assert math.isfinite(F) and math.isfinite(D) and r > 0.0
        assert (-0.0 * F) * r * D == 0.0
        r2 = (0.3 * h) ** 2
        F1, r1, _ = grad(r2, 1.0 / h, 1.0, eta2)
        assert r1 == math.sqrt(r2)
