"""The neighbour search against brute force: same pairs, symmetric, no self pair, periodic."""
import numpy as np
import pytest

from fluid.neighbours import NeighbourSearch, brute_force_pairs
from fluid.particles import Kind, Particles


def cloud(n, dim, L, seed=0):
    rng = np.random.default_rng(seed)
    P = Particles(n)
    P.x[:n, :dim] = rng.uniform(0.0, L, size=(n, dim))
    P.gid[:n] = np.arange(n)
    return P


def pairs_by_gid(P, S):
    out = set()
    for i in range(P.n_local):
        for k in range(S.nbr_start[i], S.nbr_start[i + 1]):
            j = S.nbr[k]
            out.add((int(P.gid[i]), int(P.gid[j]), tuple(np.round(P.x[j] - P.x[i], 9))))
    return out


@pytest.mark.parametrize("dim", [2, 3])
def test_same_pairs_as_brute_force(dim):
    P = cloud(600 if dim == 2 else 1500, dim, 1.0)
    S = NeighbourSearch(0.1, 0.02)
    S.build(P)
    got = sorted((i, S.nbr[k]) for i in range(P.n_local) for k in range(S.nbr_start[i], S.nbr_start[i + 1]))
    want = brute_force_pairs(P.x[:P.n], P.n_local, S.rc)
    assert got == want
    pairs = set(got)
    assert all((j, i) in pairs for i, j in pairs)  # symmetric
    assert all(i != j for i, j in pairs)           # no self pair


@pytest.mark.parametrize("dim", [2, 3])
def test_wall_rows_list_fluid_only(dim):
    """A fluid row lists every row within reach; a wall (or gauge) row its fluid rows only
    (forces.py sums nothing over two walls), and the query points still find every kind."""
    P = cloud(600 if dim == 2 else 1500, dim, 1.0, seed=3)
    P.kind[: P.n] = np.random.default_rng(4).choice([Kind.FLUID, Kind.BOUNDARY, Kind.GAUGE], P.n,
                                                     p=[0.5, 0.4, 0.1])
    S = NeighbourSearch(0.1, 0.02)
    S.build(P)
    got = sorted((i, S.nbr[k]) for i in range(P.n_local) for k in range(S.nbr_start[i], S.nbr_start[i + 1]))
    fluid = P.kind[: P.n] == Kind.FLUID
    want = [(i, j) for i, j in brute_force_pairs(P.x[:P.n], P.n_local, S.rc) if fluid[i] or fluid[j]]
    assert got == want
    assert any(not fluid[i] for i, _ in got) and any(not fluid[j] for _, j in got)
    start, rows = S.query_points(P.x[:20], S.rc, P.x)
    assert sum(np.count_nonzero(~fluid[rows[start[k]:start[k + 1]]]) for k in range(20)) > 0


def test_rebuild_equals_fresh_build():
    P = cloud(800, 2, 1.0, seed=1)
    S = NeighbourSearch(0.1, 0.02)
    S.build(P)
    P.x[: P.n_local, :2] += 0.004  # less than skin / 2
    assert not S.needs_rebuild(P)
    P.x[int(np.nonzero(P.gid[: P.n_local] == 3)[0][0]), 0] += 0.02  # rows were sorted: find gid 3
    assert S.needs_rebuild(P)
    S.build(P)
    fresh = NeighbourSearch(0.1, 0.02)
    Q = cloud(800, 2, 1.0, seed=1)
    Q.x[: Q.n_local, :2] += 0.004
    Q.x[3, 0] += 0.02
    fresh.build(Q)
    assert pairs_by_gid(P, S) == pairs_by_gid(Q, fresh)


@pytest.mark.parametrize("dim", [2, 3])
def test_one_pass_fill_equals_count_and_fill(dim):
    """A rebuild fills its lists in one pass into segments sized from the last build; the
    lists are the same arrays as counting first, also when a segment was too short."""
    P = cloud(800 if dim == 2 else 1500, dim, 1.0, seed=5)
    P.kind[: P.n] = np.random.default_rng(6).choice([Kind.FLUID, Kind.BOUNDARY], P.n, p=[0.7, 0.3])
    S = NeighbourSearch(0.1, 0.02)
    S.half = True
    S.build(P)
    assert S.last_fill == "counted"
    for shrink, how in ((1.0, "one pass"), (0.5, "refilled")):
        P.x[: P.n_local, :dim] += np.random.default_rng(7).uniform(-0.008, 0.008, (P.n_local, dim))
        n, entries = S._chunk_entries
        S._chunk_entries = (n, (entries * shrink).astype(np.int64))
        S.build(P)
        assert S.last_fill == how
        fresh = NeighbourSearch(0.1, 0.02)
        fresh.half = True
        fresh.build(P, sort=False)  # P is sorted already: the same rows, counted first
        assert fresh.last_fill == "counted"
        for name in ("nbr_start", "nbr", "half_start", "half_nbr"):
            assert np.array_equal(getattr(S, name), getattr(fresh, name)), name


@pytest.mark.parametrize("axes", [(0,), (0, 1)])
def test_periodic_images(axes):
    L = 1.0
    P = cloud(500, 2, L, seed=2)
    S = NeighbourSearch(0.1, 0.02, periodic=[(a, 0.0, L) for a in axes])
    S.build(P)
    # brute force with minimum-image distances
    x = P.x[: P.n_local].copy()
    gid = P.gid[: P.n_local]
    want = set()
    for i in range(len(x)):
        d = x - x[i]
        for a in axes:
            d[:, a] -= L * np.round(d[:, a] / L)
        r = np.linalg.norm(d, axis=1)
        for j in np.nonzero(r < S.rc)[0]:
            if j != i:
                want.add((int(gid[i]), int(gid[j])))
    got = {(g_i, g_j) for g_i, g_j, _ in pairs_by_gid(P, S)}
    assert got == want
    # ghost rows are exact shifted copies of their sources
    g = np.arange(P.n_ghost)
    assert np.allclose(P.x[P.n_local + g], P.x[P.ghost_src] + P.ghost_shift, atol=1e-15)
    if axes == (0, 1):  # corner images exist
        assert np.any(np.all(P.ghost_shift[:, :2] != 0.0, axis=1))


def test_point_query():
    P = cloud(700, 3, 1.0, seed=3)
    S = NeighbourSearch(0.1, 0.02)
    S.build(P)
    q = np.array([[0.5, 0.5, 0.5], [0.0, 0.0, 0.0], [1.3, 0.5, 0.5]])
    start, rows = S.query_points(q, 0.15, P.x)
    for k in range(3):
        want = set(np.nonzero(np.linalg.norm(P.x[: P.n] - q[k], axis=1) < 0.15)[0])
        assert set(rows[start[k]:start[k + 1]].tolist()) == want


def test_bad_periodic_length():
    with pytest.raises(ValueError, match="shorter than twice"):
        NeighbourSearch(0.1, 0.02, periodic=[(0, 0.0, 0.2)])


def test_grid_bounds_as_numpy_min_max():
    """The list build's one-pass bounds (neighbours._bounds) are numpy's min/max of the rows,
    NaN where a coordinate is NaN, and zeros for no rows."""
    from fluid.neighbours import _bounds
    rng = np.random.default_rng(5)
    x = rng.uniform(-3.0, 7.0, (500, 3))
    lo, hi = _bounds(x, 300)
    assert np.array_equal(lo, x[:300].min(axis=0)) and np.array_equal(hi, x[:300].max(axis=0))
    x[10, 1] = np.nan  # before smaller and larger values of that column
    lo, hi = _bounds(x, 300)
    assert np.isnan(lo[1]) and np.isnan(hi[1])
    assert np.array_equal(lo[[0, 2]], x[:300, [0, 2]].min(axis=0))
    lo, hi = _bounds(x, 0)
    assert np.array_equal(lo, np.zeros(3)) and np.array_equal(hi, np.zeros(3))
