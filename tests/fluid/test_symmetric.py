"""Half lists and the symmetric pair loops (fluid/symmetric.py) against the full lists of
forces.py: each pair once, the same rates to round-off on one and two threads, with walls,
periodic images, XSPH, delta-SPH and both viscosity terms."""
import numba
import numpy as np
import pytest

from cases.fluid_model import new_particles
from fluid.geometry import lattice
from fluid.neighbours import NeighbourSearch
from fluid.particles import Kind
from fluid.solver import FluidConfig, FluidSolver


class FullListSolver(FluidSolver):
    symmetric = False


def periodic_box_with_floor(dim, seed=0):
    """Jittered water over a 3-row floor, periodic along x; random v, rho, m."""
    dx = 0.01
    n_side = 16 if dim == 2 else 8
    L = n_side * dx
    hi = (L, L, L)[:dim]
    rng = np.random.default_rng(seed)
    water = lattice((0,) * dim, hi, dx, dim)
    water[:, :dim] += 0.2 * dx * rng.uniform(-1, 1, size=(len(water), dim))
    lo_f = [0.0] * dim
    lo_f[dim - 1] = -3 * dx
    hi_f = list(hi)
    hi_f[dim - 1] = 0.0
    floor = lattice(tuple(lo_f), tuple(hi_f), dx, dim)
    P = new_particles(water, floor, xsph=True)
    n = P.n_local
    P.rho[:n] = 1000.0 * (1 + 0.01 * rng.uniform(-1, 1, n))
    P.m[:n] = 1000.0 * dx**dim * (1 + 0.1 * rng.uniform(-1, 1, n))
    P.v[: len(water), :dim] = 0.1 * rng.standard_normal((len(water), dim))
    cfg = FluidConfig(dim=dim, dx=dx, c0=20.0, alpha=0.1, beta=0.2, xsph=0.5, delta=0.1,
                      periodic=[(0, 0.0, L)])
    return cfg, P


def by_gid(S):
    P = S.P
    n = P.n_local
    o = np.argsort(P.gid[:n])
    return {"drho": P.drho[:n][o], "a": P.a[:n][o], "dx_xsph": P.dx_xsph[:n][o],
            "limits": S._limits[:n][o], "x": P.x[:n][o], "v": P.v[:n][o], "rho": P.rho[:n][o]}


@pytest.mark.parametrize("dim", [2, 3])
def test_half_lists_hold_each_pair_of_local_rows_once(dim):
    cfg, P = periodic_box_with_floor(dim)
    S = NeighbourSearch(2 * cfg.h, cfg.skin * cfg.h, cfg.periodic)
    S.half = True
    S.build(P)
    n = P.n_local
    full = [(i, int(S.nbr[k])) for i in range(n) for k in range(S.nbr_start[i], S.nbr_start[i + 1])]
    half = [(i, int(S.half_nbr[k])) for i in range(n) for k in range(S.half_start[i], S.half_start[i + 1])]
    assert len(set(half)) == len(half)
    local_full = {frozenset(p) for p in full if p[1] < n}
    local_half = [frozenset(p) for p in half if p[1] < n]
    assert len(local_half) == len(set(local_half)) and set(local_half) == local_full
    ghost = [p for p in full if p[1] >= n]
    assert ghost and set(ghost) <= set(half)  # periodic images: each side keeps its own
    fluid = P.kind[:n] == Kind.FLUID
    # a pair of a wall and a fluid row lies in the fluid row's list
    assert all(fluid[i] for i, j in half if j < n)


@pytest.mark.parametrize("threads", [1, 2])
@pytest.mark.parametrize("dim", [2, 3])
def test_symmetric_loops_match_the_full_lists(dim, threads):
    if threads > numba.config.NUMBA_NUM_THREADS:
        pytest.skip("one numba thread only")
    before = numba.get_num_threads()
    numba.set_num_threads(threads)
    try:
        runs = []
        for cls in (FluidSolver, FullListSolver):
            cfg, P = periodic_box_with_floor(dim)
            S = cls(cfg, P)
            first = by_gid(S)  # the rates of the initial state
            for _ in range(10):
                S.step()
            runs.append((first, by_gid(S), S))
    finally:
        numba.set_num_threads(before)
    (f_sym, s_sym, S_sym), (f_full, s_full, _) = runs
    assert S_sym.symmetric and S_sym.search.half_nbr.shape[0] < 0.6 * S_sym.search.nbr.shape[0]
    for key in ("drho", "a", "dx_xsph"):
        scale = np.abs(f_full[key]).max()
        assert scale > 0
        assert np.abs(f_sym[key] - f_full[key]).max() < 1e-12 * scale, key
    # (c + |v|, |a|, max |phi|): beta > 0, so the symmetric loops track phi too
    assert np.allclose(f_sym["limits"], f_full["limits"], rtol=1e-12, atol=0)
    for key in ("x", "v", "rho"):
        assert np.abs(s_sym[key] - s_full[key]).max() < 1e-10 * max(1.0, np.abs(s_full[key]).max()), key
    assert not np.array_equal(f_sym["drho"], f_full["drho"])  # the sums ran in another order


def test_thread_chunks_cover_the_rows_in_order_with_equal_list_shares():
    from fluid.symmetric import cut
    rng = np.random.default_rng(3)
    # rows with 0-80 entries, a run of empty rows (walls) in the first half
    counts = rng.integers(0, 80, 1000)
    counts[100:400] = 0
    start = np.concatenate([[0], np.cumsum(counts)])
    for i0, i1 in ((0, 1000), (250, 900), (5, 5)):
        for nchunk in (1, 2, 3, 8):
            b = [cut(start, i0, i1, c, nchunk) for c in range(nchunk + 1)]
            assert b[0] == i0 and b[-1] == i1 and all(x <= y for x, y in zip(b, b[1:]))
            share = np.diff(start[b]) / max(start[i1] - start[i0], 1)
            if i1 > i0:
                # each chunk within one row (at most 79 entries) of an equal share
                assert np.all(np.abs(share - 1 / nchunk) <= 80 / (start[i1] - start[i0]))
    # equal row counts would split this about 29 / 71 (the empty rows are in the first half)
    assert cut(start, 0, 1000, 1, 2) > 500


def test_the_2d_copy_of_the_pair_loops_gives_the_3d_copy_rates_on_a_2d_state():
    """The 2D copies (continuity, momentum, XSPH) leave out the third components, which are
    zero in a 2D scene."""
    from fluid import symmetric
    cfg, P = periodic_box_with_floor(2)
    S = FluidSolver(cfg, P)
    for _ in range(3):
        S.step()
    n, Sr = P.n_local, S.search
    S._volumes(0, P.n)
    S._pressures(0, P.n)
    out = {}
    for dim in (2, 3):
        P.drho[:n] = 0.0
        symmetric.continuity(P.x, P.v, P.rho, P.m, S._tmp, P.kind, 0, n, n, Sr.half_start,
                             Sr.half_nbr, S.kernel_id, S.h, S.s, cfg.delta, cfg.c0, cfg.rho0,
                             S.g, P.drho, S._chunks(P.drho), S._pair_F, S._pair_j, S._n_int, dim)
        P.a[:n] = 1.0  # the 2D copy must leave a[:, 2] as it was, the 3D copy adds zeros
        S._phimax[:n] = 0.0
        symmetric.momentum(P.x, P.v, P.rho, S._tmp, P.c, P.m, P.kind, 0, n, n, Sr.half_start,
                           S._pair_j, S._n_int, S._pair_F, S.h, cfg.alpha, cfg.beta,
                           (cfg.varphi * S.h) ** 2, P.a, S._phimax, S._chunks(P.a),
                           S._chunks(S._phimax), dim)
        symmetric.xsph(P.x, P.v, P.rho, P.m, P.kind, n, Sr.half_start, S._pair_j, S._n_int,
                       S.kernel_id, S.h, S.s, cfg.xsph, P.dx_xsph, S._chunks(P.dx_xsph), dim)
        out[dim] = (P.drho[:n].copy(), P.a[:n].copy(), S._phimax[:n].copy(),
                    P.dx_xsph[:n].copy())
    for k, name in enumerate(("drho", "a", "phimax", "dx_xsph")):
        scale = np.abs(out[3][k]).max()
        assert scale > 0 and np.abs(out[2][k] - out[3][k]).max() <= 1e-13 * scale, name
    assert np.all(out[2][1][:, 2] == 1.0) and np.all(out[3][1][:, 2] == 1.0)


def test_a_2d_state_off_the_plane_is_refused():
    cfg, P = periodic_box_with_floor(2)
    P.v[5, 2] = 1e-3
    with pytest.raises(ValueError, match=rf"particle gid {P.gid[5]} has v\[2\] = 0.001; allowed: 0"):
        FluidSolver(cfg, P)
