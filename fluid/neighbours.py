"""The one neighbour search: cell-linked lists, particles sorted by cell, Verlet lists with a skin.

Particles interact when closer than the kernel support r_s = 2h. Lists are built with the
radius r_c = r_s + skin and kept while no particle has moved more than skin/2 since the build
(then no pair can have come closer than r_s unseen; the paper: the search "does not need to be
repeated at each computational cycle"). Periodic images are ghost rows (Particles docstring)
made at each build for the particles within r_c of a periodic face, so the lists span the faces.
A wall (non-fluid) row lists its fluid neighbours only: no sum pairs two walls (forces.py).
Half lists (:func:`half_lists`, on request) keep one entry of each pair of local rows for the
symmetric pair loops (symmetric.py).

The first build counts each row's entries (:func:`_count`, a branch-free scan), then fills
them (:func:`_fill_counted`). A later build fills in one scan (:func:`_fill_once`) into
segments sized from the last build's entries plus 20 %; the scan counts every row's entries
as it goes, so when a segment was too short the lists are filled again from those counts (no
count pass): the same lists, a third less time (3D bench: 420 -> 270-290 ms a build).

The cell grid also answers point queries (gauges) through :func:`query_points`.
"""
from __future__ import annotations

import numba
import numpy as np
from numba import njit, prange

from .particles import Kind

FLUID = int(Kind.FLUID)


@njit(cache=True)
def _bounds(x, n):
    """(lo, hi): the per-axis minimum and maximum of x[:n] (NaN where a coordinate is NaN, as
    numpy's min/max; zeros for no rows). One pass: numpy's reduction along the rows of an
    (n, 3) array took 3.5 ms per call at 10^5 rows (14 ms of a 39 ms 2D list build)."""
    if n == 0:
        return np.zeros(3), np.zeros(3)
    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    for i in range(n):
        for a in range(3):
            v = x[i, a]
            if v < lo[a]:
                lo[a] = v
            if v > hi[a]:
                hi[a] = v
            if v != v:  # NaN: no later comparison replaces it
                lo[a] = v
                hi[a] = v
    return lo, hi


@njit(cache=True)
def _cell_coords(x, n, lo, inv_cell, ncell):
    cid = np.empty(n, dtype=np.int64)
    for i in range(n):
        ix = int((x[i, 0] - lo[0]) * inv_cell)
        iy = int((x[i, 1] - lo[1]) * inv_cell)
        iz = int((x[i, 2] - lo[2]) * inv_cell)
        ix = min(max(ix, 0), ncell[0] - 1)
        iy = min(max(iy, 0), ncell[1] - 1)
        iz = min(max(iz, 0), ncell[2] - 1)
        cid[i] = (iz * ncell[1] + iy) * ncell[0] + ix
    return cid


@njit(cache=True)
def _bin(cid, ncells_total):
    """Counting sort of rows by cell: returns (cell_start, rows in cell order)."""
    n = cid.shape[0]
    start = np.zeros(ncells_total + 1, dtype=np.int64)
    for i in range(n):
        start[cid[i] + 1] += 1
    for c in range(ncells_total):
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    order = np.empty(n, dtype=np.int64)
    for i in range(n):
        c = cid[i]
        order[fill[c]] = i
        fill[c] += 1
    return start, order


#: the count loop is branch-free (LLVM vectorises it over the contiguous, cell-ordered
#: positions; an if per candidate mispredicts about one time in four)
SCAN_OPTS = dict(cache=True, parallel=True, fastmath={"nsz", "arcp", "contract", "reassoc"},
                 error_model="numpy")


@njit(**SCAN_OPTS)
def _count(q, xs, n_query, lo, inv_cell, ncell, start, order, rc2, reach, exclude_self,
           any_q, fluid_s):
    """Number of rows within sqrt(rc2) of each of the first n_query points of q.

    ``xs`` holds the rows' positions in cell order (xs[s] = x[order[s]]), so the candidates of
    a run of cells are read from contiguous memory. With ``exclude_self`` the query points are
    the rows themselves (q = x): row i, always within reach of itself, is not counted.
    A point with ``any_q[i]`` false counts only the rows with ``fluid_s[s]`` true (cell order):
    a wall row lists its fluid neighbours only (forces.py: wall rows sum over fluid only).
    For lists (exclude_self) any_q[i] is true exactly for the fluid rows.
    """
    counts = np.zeros(n_query + 1, dtype=np.int64)
    for i in prange(n_query):
        q0 = q[i, 0]
        q1 = q[i, 1]
        q2 = q[i, 2]
        ix = min(max(int((q0 - lo[0]) * inv_cell), 0), ncell[0] - 1)
        iy = min(max(int((q1 - lo[1]) * inv_cell), 0), ncell[1] - 1)
        iz = min(max(int((q2 - lo[2]) * inv_cell), 0), ncell[2] - 1)
        k = 0
        anyq = any_q[i]
        for cz in range(max(iz - reach, 0), min(iz + reach + 1, ncell[2])):
            for cy in range(max(iy - reach, 0), min(iy + reach + 1, ncell[1])):
                row = (cz * ncell[1] + cy) * ncell[0]
                for s in range(np.uint64(start[row + max(ix - reach, 0)]),
                               np.uint64(start[row + min(ix + reach + 1, ncell[0])])):
                    d0 = q0 - xs[s, 0]
                    d1 = q1 - xs[s, 1]
                    d2 = q2 - xs[s, 2]
                    k += (d0 * d0 + d1 * d1 + d2 * d2 < rc2) & (anyq | fluid_s[s])
        # the row itself is within reach and counted if it is fluid (then any_q[i] is true)
        counts[i + 1] = k - anyq if exclude_self else k
    return counts


@njit(**SCAN_OPTS)
def _fill_once(q, xs, n_query, lo, inv_cell, ncell, start, order, rc2, reach, exclude_self,
               any_q, fluid_s, seg, counts, buf):
    """The rows within sqrt(rc2) of each of the first n_query points of q (the candidates of
    :func:`_count`, in the same order; ``exclude_self``: q = x, each row's own entry left out),
    in one pass: chunk c of len(seg) - 1 equal row ranges writes its points' lists one after
    another into buf[seg[c]:seg[c + 1]], and counts[i + 1] = the entries of point i (always
    complete). Returns each chunk's entries; a chunk with more than its segment holds wrote
    only what fitted (nothing past its segment)."""
    nchunk = seg.shape[0] - 1
    used = np.zeros(nchunk, dtype=np.int64)
    for c in prange(nchunk):
        k = seg[c]
        end = seg[c + 1]
        for i in range(n_query * c // nchunk, n_query * (c + 1) // nchunk):
            q0 = q[i, 0]
            q1 = q[i, 1]
            q2 = q[i, 2]
            ix = min(max(int((q0 - lo[0]) * inv_cell), 0), ncell[0] - 1)
            iy = min(max(int((q1 - lo[1]) * inv_cell), 0), ncell[1] - 1)
            iz = min(max(int((q2 - lo[2]) * inv_cell), 0), ncell[2] - 1)
            k0 = k
            anyq = any_q[i]
            self_j = i if exclude_self else -1
            for cz in range(max(iz - reach, 0), min(iz + reach + 1, ncell[2])):
                for cy in range(max(iy - reach, 0), min(iy + reach + 1, ncell[1])):
                    row = (cz * ncell[1] + cy) * ncell[0]
                    for s in range(np.uint64(start[row + max(ix - reach, 0)]),
                                   np.uint64(start[row + min(ix + reach + 1, ncell[0])])):
                        d0 = q0 - xs[s, 0]
                        d1 = q1 - xs[s, 1]
                        d2 = q2 - xs[s, 2]
                        if d0 * d0 + d1 * d1 + d2 * d2 < rc2 and (anyq or fluid_s[s]):
                            j = order[s]
                            if j != self_j:
                                if k < end:
                                    buf[k] = j
                                k += 1
            counts[i + 1] = k - k0
        used[c] = k - seg[c]
    return used


def _fill_counted(grid, exclude_self, any_q, fluid_s, counts, out) -> None:
    """Fill ``out`` with the lists whose offsets ``counts`` (:func:`_count`, summed up) gives:
    :func:`_fill_once` with each thread's segment exactly its rows' entries. ``grid`` = (q, xs,
    n_query, lo, inv_cell, ncell, start, order, rc2, reach). Stops when the fill's own counts
    disagree with ``counts`` (the two loops are compiled differently and could round a
    distance at the radius apart)."""
    n = grid[2]
    seg = counts[NeighbourSearch._chunk_rows(n)]
    got = np.zeros(n + 1, dtype=np.int64)
    _fill_once(*grid, exclude_self, any_q, fluid_s, seg, got, out)
    _check_fill(int(np.count_nonzero(got[1:] != np.diff(counts))))


def _check_fill(bad: int) -> None:
    if bad:
        raise RuntimeError(f"neighbour search: the list fill disagreed with its count on {bad} "
                           "row(s) (a distance rounded differently at the list radius); please "
                           "report this with the scene and its parameters")


@njit(cache=True, parallel=True)
def _gather_rows(x, order, xs):
    for s in prange(order.shape[0]):
        j = order[s]
        xs[s, 0] = x[j, 0]
        xs[s, 1] = x[j, 1]
        xs[s, 2] = x[j, 2]


@njit(cache=True)
def _max_disp2(x, x_build, n):
    m = 0.0
    for i in range(n):
        d0 = x[i, 0] - x_build[i, 0]
        d1 = x[i, 1] - x_build[i, 1]
        d2 = x[i, 2] - x_build[i, 2]
        d = d0 * d0 + d1 * d1 + d2 * d2
        if d > m:
            m = d
    return m


@njit(cache=True)
def _periodic_images(x, n, axis, lo, hi, rc):
    """Indices (and signs) of the rows within rc of the faces lo/hi along axis."""
    L = hi - lo
    sel = np.empty(2 * n, dtype=np.int64)
    sgn = np.empty(2 * n, dtype=np.float64)
    k = 0
    for i in range(n):
        xi = x[i, axis]
        if xi < lo + rc:
            sel[k] = i
            sgn[k] = 1.0
            k += 1
        if xi >= hi - rc:
            sel[k] = i
            sgn[k] = -1.0
            k += 1
    return sel[:k], sgn[:k] * L


@njit(cache=True, parallel=True)
def refresh_ghosts(a, n_local, ghost_src, ghost_shift, with_shift):
    """Copy source rows into ghost rows: a[n_local + g] = a[src[g]] (+ shift for positions)."""
    for g in prange(ghost_src.shape[0]):
        s = ghost_src[g]
        for d in range(a.shape[1]):
            a[n_local + g, d] = a[s, d] + (ghost_shift[g, d] if with_shift else 0.0)


@njit(cache=True, parallel=True)
def refresh_ghosts_1d(a, n_local, ghost_src):
    for g in prange(ghost_src.shape[0]):
        a[n_local + g] = a[ghost_src[g]]


@njit(cache=True, parallel=True)
def half_lists(nbr_start, nbr, kind, n):
    """Half lists for the symmetric pair loops (symmetric.py): of the two entries of a pair of
    local rows, i < n and j < n, keep the one in the fluid row's list when one is a wall, else
    the one in the list of the lower row; keep every entry of a ghost row (j >= n), whose twin
    is in another local row's list. Returns (start, rows), the kept entries in list order."""
    start = np.zeros(n + 1, dtype=np.int64)
    nu = np.uint64(n)
    for i in prange(n):
        fi = kind[i] == FLUID
        iu = np.uint64(i)
        k = 0
        for e in range(np.uint64(nbr_start[i]), np.uint64(nbr_start[i + 1])):
            j = np.uint64(nbr[e])
            k += (j >= nu) | (fi & ((kind[j] != FLUID) | (j > iu)))
        start[i + 1] = k
    for i in range(n):
        start[i + 1] += start[i]
    rows = np.empty(start[n], dtype=nbr.dtype)
    for i in prange(n):
        fi = kind[i] == FLUID
        iu = np.uint64(i)
        k = start[i]
        for e in range(np.uint64(nbr_start[i]), np.uint64(nbr_start[i + 1])):
            j = np.uint64(nbr[e])
            if j >= nu or (fi and (kind[j] != FLUID or j > iu)):
                rows[k] = j
                k += 1
    return start, rows


class NeighbourSearch:
    """Cell-sorted Verlet lists over a Particles object, with periodic images.

    Parameters
    ----------
    support : kernel support radius r_s = 2h [m]
    skin : extra radius of the lists [m]; lists are rebuilt once a particle moved skin/2
    periodic : tuple of (axis, lo, hi) for each periodic axis
    """

    def __init__(self, support: float, skin: float, periodic=()):
        if support <= 0 or skin < 0:
            raise ValueError(f"support {support!r} must be > 0 and skin {skin!r} >= 0")
        self.support = float(support)
        self.skin = float(skin)
        self.rc = self.support + self.skin
        self.periodic = tuple((int(a), float(lo), float(hi)) for a, lo, hi in periodic)
        for a, lo, hi in self.periodic:
            if hi - lo < 2 * self.rc:
                raise ValueError(f"periodic axis {a}: length {hi - lo!r} m is shorter than twice "
                                 f"the interaction radius {self.rc!r} m")
        self.builds = 0
        self.nbr_start = np.zeros(1, dtype=np.int64)
        self.nbr = np.zeros(0, dtype=np.int64)
        #: also build half lists (half_start, half_nbr) for the symmetric pair loops
        self.half = False
        self.half_start = np.zeros(1, dtype=np.int64)
        self.half_nbr = np.zeros(0, dtype=np.int32)
        self.x_build = np.zeros((0, 3))
        #: how the last build filled its lists: "counted" (count, then fill: the first build),
        #: "one pass" (:meth:`_fill_from_last`) or "refilled" (one pass that overflowed, then fill)
        self.last_fill = ""

    # -- grid -----------------------------------------------------------------------------
    def _grid(self, x, n):
        lo, hi = _bounds(x, n)
        lo -= 1e-9
        hi += 1e-9
        cell = 0.5 * self.rc  # half-width cells: 5^d cells of candidates instead of 3^d wider ones
        ncell = np.maximum(((hi - lo) / cell).astype(np.int64), 1)
        # bound the number of cells for very sparse scenes (a falling body far from the water)
        while np.prod(ncell) > max(8 * n, 1000):
            cell *= 1.5
            ncell = np.maximum(((hi - lo) / cell).astype(np.int64), 1)
        inv_cell = 1.0 / cell
        return lo, inv_cell, ncell, cell

    def needs_rebuild(self, P, margin: float = 0.0) -> bool:
        """True when a local row has moved more than skin/2 - margin since the last build."""
        if self.x_build.shape[0] != P.n_local:
            return True
        lim = 0.5 * self.skin - margin
        return lim <= 0 or _max_disp2(P.x, self.x_build, P.n_local) > lim * lim

    def build(self, P, sort: bool = True) -> None:
        """Wrap periodic positions, sort local rows by cell, make ghosts, fill the lists."""
        n = P.n_local
        for a, lo, hi in self.periodic:
            xa = P.x[:n, a]
            np.subtract(xa, lo, out=xa)
            np.mod(xa, hi - lo, out=xa)
            np.add(xa, lo, out=xa)
        if sort and n > 0:
            lo, inv_cell, ncell, _ = self._grid(P.x, n)
            cid = _cell_coords(P.x, n, lo, inv_cell, ncell)
            P.permute_local(np.argsort(cid, kind="stable"))
        self._make_ghosts(P)
        nt = P.n
        lo, inv_cell, ncell, cell = self._grid(P.x, nt)
        cid = _cell_coords(P.x, nt, lo, inv_cell, ncell)
        start, order = _bin(cid, int(np.prod(ncell)))
        reach = int(np.ceil(self.rc / cell - 1e-12))
        rc2 = self.rc * self.rc
        xs = np.empty((nt, 3))
        _gather_rows(P.x, order, xs)
        fluid = P.kind[:nt] == FLUID
        fluid_s = fluid[order]
        grid = (P.x, xs, n, lo, inv_cell, ncell, start, order, rc2, reach)
        counts, nbr = self._fill_from_last(grid, fluid, fluid_s)
        self.last_fill = "one pass" if nbr is not None else "refilled" if counts is not None else "counted"
        if nbr is None:
            if counts is None:
                counts = _count(*grid, True, fluid, fluid_s)
            np.cumsum(counts, out=counts)
            nbr = np.empty(counts[-1], dtype=np.int32)
            _fill_counted(grid, True, fluid, fluid_s, counts, nbr)
        chunks = self._chunk_rows(n)
        self._chunk_entries = (n, np.diff(counts[chunks]))
        self.nbr_start, self.nbr = counts, nbr
        if self.half:
            self.half_start, self.half_nbr = half_lists(counts, nbr, P.kind, n)
        self.grid = (lo, inv_cell, ncell, cell, start, order)
        self.x_build = P.x[:n].copy()
        self.builds += 1

    @staticmethod
    def _chunk_rows(n: int) -> np.ndarray:
        """The row ranges of :func:`_fill_once`'s chunks (one per numba thread)."""
        T = numba.get_num_threads()
        return np.array([n * c // T for c in range(T + 1)], dtype=np.int64)

    def _fill_from_last(self, grid, fluid, fluid_s):
        """(counts, nbr) from one scan (:func:`_fill_once`) into segments sized from the last
        build's entries per chunk plus 20 %: the lists move little between builds, so the count
        pass can be left out. (None, None) on the first build or a changed thread count;
        (counts, None) when a segment was too short (the counts are complete: the caller fills
        from them). nbr may be a view of a longer buffer (20 % and 64 entries a thread more)."""
        last = getattr(self, "_chunk_entries", None)
        n = grid[2]
        T = numba.get_num_threads()
        if last is None or last[1].shape[0] != T:
            return None, None
        seg = np.zeros(T + 1, dtype=np.int64)
        np.cumsum((1.2 * last[1] * max(n, 1) / max(last[0], 1)).astype(np.int64) + 64,
                  out=seg[1:])
        counts = np.zeros(n + 1, dtype=np.int64)
        buf = np.empty(seg[-1], dtype=np.int32)
        used = _fill_once(*grid, True, fluid, fluid_s, seg, counts, buf)
        if np.any(used > np.diff(seg)):
            return counts, None
        np.cumsum(counts, out=counts)
        if T == 1:
            return counts, buf[: used[0]]
        return counts, np.concatenate([buf[seg[c]: seg[c] + used[c]] for c in range(T)])

    def _make_ghosts(self, P) -> None:
        n = P.n_local
        src = np.arange(n, dtype=np.int64)
        shift = np.zeros((n, 3))
        xs = P.x[:n].copy()
        g_src, g_shift = [], []
        for a, lo, hi in self.periodic:
            sel, s = _periodic_images(xs, xs.shape[0], a, lo, hi, self.rc)
            new_shift = shift[sel].copy()
            new_shift[:, a] += s
            g_src.append(src[sel])
            g_shift.append(new_shift)
            # images of images make the corners when several axes are periodic
            src = np.concatenate([src, src[sel]])
            shift = np.concatenate([shift, new_shift])
            xs = P.x[src] + shift
        if g_src:
            gs = np.concatenate(g_src)
            gsh = np.concatenate(g_shift)
        else:
            gs = np.zeros(0, dtype=np.int64)
            gsh = np.zeros((0, 3))
        P.reserve(n + gs.shape[0])
        P.n_ghost = gs.shape[0]
        P.ghost_src, P.ghost_shift = gs, gsh
        self.refresh(P, positions=True)

    def refresh(self, P, positions: bool = True, arrays=None) -> None:
        """Copy source state into the ghost rows (positions shifted by their image offset)."""
        if P.n_ghost == 0:
            return
        if positions:
            refresh_ghosts(P.x, P.n_local, P.ghost_src, P.ghost_shift, True)
        names = ("v", "rho", "m", "kind", "group", "gid", "p", "c") if arrays is None else arrays
        for name in names:
            a = getattr(P, name) if isinstance(name, str) else name
            if a.ndim == 2:
                refresh_ghosts(a, P.n_local, P.ghost_src, P.ghost_shift, False)
            else:
                refresh_ghosts_1d(a, P.n_local, P.ghost_src)

    # -- queries --------------------------------------------------------------------------
    def gather(self, x: np.ndarray) -> np.ndarray:
        """Current positions of the rows in the last build's cell order (for query_points)."""
        order = self.grid[5]
        xs = np.empty((order.shape[0], 3))
        _gather_rows(x, order, xs)
        return xs

    def query_points(self, q: np.ndarray, radius: float, x: np.ndarray, xs=None):
        """CSR (start, rows) of the rows of x within ``radius`` of each point q (n, 3).

        Uses the grid of the last build; rows have moved less than skin/2 since, so the cells
        searched cover radius + skin/2. Pass ``xs = gather(x)`` when querying many times
        between two steps.
        """
        lo, inv_cell, ncell, cell, start, order = self.grid
        reach = int(np.ceil((radius + 0.5 * self.skin) / cell - 1e-12))
        q = np.ascontiguousarray(q, dtype=np.float64).reshape(-1, 3)
        r2 = radius * radius
        if xs is None:
            xs = self.gather(x)
        # a point finds rows of every kind (the count loop reads both masks, branch-free);
        # one all-true mask kept between queries
        m = max(q.shape[0], order.shape[0])
        if getattr(self, "_every", None) is None or self._every.shape[0] < m:
            self._every = np.ones(m, dtype=np.bool_)
        every = self._every
        counts = _count(q, xs, q.shape[0], lo, inv_cell, ncell, start, order, r2, reach, False,
                        every, every)
        np.cumsum(counts, out=counts)
        rows = np.empty(counts[-1], dtype=np.int64)
        _fill_counted((q, xs, q.shape[0], lo, inv_cell, ncell, start, order, r2, reach), False,
                      every, every, counts, rows)
        return counts, rows


def brute_force_pairs(x: np.ndarray, n_query: int, radius: float):
    """Reference oracle for tests: sorted (i, j) pairs, i < n_query, j any row, i != j."""
    d = np.linalg.norm(x[:n_query, None, :] - x[None, :, :], axis=2)
    i, j = np.nonzero(d < radius)
    keep = i != j
    return sorted(zip(i[keep].tolist(), j[keep].tolist()))
