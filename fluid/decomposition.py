"""Domain decomposition of the fluid over MPI ranks: slabs or recursive coordinate bisection.

A decomposition is a binary tree of axis-aligned cuts. Each inner node splits the ranks
[r0, r1) into a left part of nl = (r1 - r0) // 2 ranks and a right part, along one axis, at a
coordinate that splits the node's particles in the ratio nl : (r1 - r0 - nl) (Berger & Bokhari
1987, IEEE Trans. Computers 36, recursive coordinate bisection). A particle with x[axis] < cut
goes left. Leaves are ranks; the box of a rank is the intersection of the half-spaces on the
way down (unbounded outside, except along periodic axes where it ends at the periodic faces).

* ``method="slabs"``: every cut along the longest axis of the whole particle cloud.
* ``method="rcb"``: each cut along the longest axis of the node's own particles.

The cuts are computed on rank 0 from the gathered coordinates (exact quantiles). That is
O(N) data on rank 0, once per (re)decomposition, not per step; docs/parallel.md discusses
the histogram median a much larger run would use instead.

Rebalancing (``needs_rebalance``): imbalance = max_r n_r / mean_r n_r - 1 over the local
loads (particle counts, or weighted counts: parallel.py weighs a wall particle, which has no
momentum stage, less than a fluid particle); when it passes ``threshold`` (default 0.1 = 10 %),
the cuts are recomputed.
"""
from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def _owner(x, n, axis, cut, left, right):
    """Leaf (rank) of each of the first n rows of x: walk the tree from node 0."""
    out = np.empty(n, dtype=np.int64)
    for i in range(n):
        node = 0
        while node >= 0:
            if x[i, axis[node]] < cut[node]:
                node = left[node]
            else:
                node = right[node]
        out[i] = -1 - node
    return out


class Decomposition:
    """The cut tree of ``nranks`` subdomains.

    Parameters
    ----------
    nranks : number of fluid ranks
    dim : 2 or 3 (cuts along x, y or x, y, z)
    method : "slabs" or "rcb"
    periodic : ((axis, lo, hi), ...) of the fluid; boxes end at the periodic faces
    threshold : rebalance when max/mean particle count - 1 exceeds it (default 0.1)
    """

    def __init__(self, nranks: int, dim: int, method: str = "rcb", periodic=(), threshold: float = 0.1):
        if method not in ("slabs", "rcb"):
            raise ValueError(f"decomposition method {method!r}: allowed 'slabs' or 'rcb'")
        if nranks < 1:
            raise ValueError(f"nranks must be >= 1, got {nranks!r}")
        self.nranks, self.dim, self.method = int(nranks), int(dim), method
        self.periodic = tuple((int(a), float(lo), float(hi)) for a, lo, hi in periodic)
        self.threshold = float(threshold)
        # one node when there is one rank: cut +inf, everything goes left to leaf 0
        self.axis = np.zeros(max(nranks - 1, 1), dtype=np.int64)
        self.cut = np.full(max(nranks - 1, 1), np.inf)
        self.left = np.full(max(nranks - 1, 1), -1, dtype=np.int64)
        self.right = np.full(max(nranks - 1, 1), -1, dtype=np.int64)
        self.boxes = np.empty((nranks, 2, 3))
        self._set_boxes()

    # -- construction -----------------------------------------------------------------------
    def compute(self, x: np.ndarray, weights=None) -> "Decomposition":
        """Cuts from all particle positions x (N, 3) (on one process; see :meth:`compute_mpi`),
        splitting the sum of ``weights`` (default 1 per particle: the count)."""
        x = np.asarray(x, dtype=np.float64).reshape(-1, 3)
        wts = np.ones(x.shape[0]) if weights is None else np.asarray(weights, dtype=float)
        if self.nranks == 1:
            self._set_boxes()
            return self
        glob_axis = self._longest(x)
        nodes = []  # (axis, cut, left, right)

        def split(idx, r0, r1):
            me = len(nodes)
            nodes.append(None)
            nr = r1 - r0
            nl = nr // 2
            a = glob_axis if self.method == "slabs" else self._longest(x[idx])
            c = x[idx, a]
            order = np.argsort(c, kind="stable")
            cw = np.cumsum(wts[idx][order])
            k = int(np.searchsorted(cw, cw[-1] * nl / nr)) + 1 if len(idx) else 0
            if len(idx) == 0:
                cut = 0.0
            elif k <= 0:
                cut = float(c[order[0]])
            elif k >= len(idx):
                cut = float(np.nextafter(c[order[-1]], np.inf))
            else:
                lo_c, hi_c = c[order[k - 1]], c[order[k]]
                cut = float(0.5 * (lo_c + hi_c)) if hi_c > lo_c else float(hi_c)
            li = idx[c < cut]
            ri = idx[c >= cut]
            left = -1 - r0 if nl == 1 else split(li, r0, r0 + nl)
            right = -1 - (r0 + nl) if nr - nl == 1 else split(ri, r0 + nl, r1)
            nodes[me] = (a, cut, left, right)
            return me

        split(np.arange(x.shape[0]), 0, self.nranks)
        return self._set_tree(nodes)

    def compute_mpi(self, comm, x_local: np.ndarray, w_local=None) -> "Decomposition":
        """Collective: gather the local positions (and weights) on rank 0, cut there, broadcast."""
        x_local = np.ascontiguousarray(x_local, dtype=np.float64).reshape(-1, 3)
        w_local = np.ones(x_local.shape[0]) if w_local is None else np.ascontiguousarray(w_local, dtype=float)
        counts = np.array(comm.allgather(x_local.shape[0]), dtype=np.int64)
        root = comm.rank == 0
        xs = np.empty((int(counts.sum()), 3)) if root else None
        ws = np.empty(int(counts.sum())) if root else None
        comm.Gatherv(x_local, [xs, counts * 3] if root else None, root=0)
        comm.Gatherv(w_local, [ws, counts] if root else None, root=0)
        if root:
            self.compute(xs, ws)
        tree = comm.bcast((self.axis, self.cut, self.left, self.right) if root else None, root=0)
        self.axis, self.cut, self.left, self.right = tree
        self._set_boxes()
        return self

    def set_cuts(self, cuts, axis: int = 0) -> "Decomposition":
        """Slabs at the given cut coordinates along ``axis`` (len nranks - 1, increasing)."""
        cuts = [float(c) for c in cuts]
        if len(cuts) != self.nranks - 1 or sorted(cuts) != cuts:
            raise ValueError(f"need {self.nranks - 1} increasing cuts, got {cuts}")
        nodes = []

        def split(r0, r1):
            me = len(nodes)
            nodes.append(None)
            nl = (r1 - r0) // 2
            left = -1 - r0 if nl == 1 else split(r0, r0 + nl)
            right = -1 - (r0 + nl) if r1 - r0 - nl == 1 else split(r0 + nl, r1)
            nodes[me] = (axis, cuts[r0 + nl - 1], left, right)
            return me

        if self.nranks > 1:
            split(0, self.nranks)
            return self._set_tree(nodes)
        self._set_boxes()
        return self

    def _set_tree(self, nodes) -> "Decomposition":
        """Store the cut tree [(axis, cut, left, right), ...] and derive the rank boxes."""
        self.axis = np.array([n[0] for n in nodes], dtype=np.int64)
        self.cut = np.array([n[1] for n in nodes], dtype=np.float64)
        self.left = np.array([n[2] for n in nodes], dtype=np.int64)
        self.right = np.array([n[3] for n in nodes], dtype=np.int64)
        self._set_boxes()
        return self

    def _longest(self, x) -> int:
        if x.shape[0] == 0:
            return 0
        ext = x[:, : self.dim].max(axis=0) - x[:, : self.dim].min(axis=0)
        return int(np.argmax(ext))

    def _set_boxes(self) -> None:
        lo = np.full(3, -np.inf)
        hi = np.full(3, np.inf)
        for a, plo, phi in self.periodic:
            lo[a], hi[a] = plo, phi
        self.boxes[:, 0] = lo
        self.boxes[:, 1] = hi
        if self.nranks == 1:
            return

        def walk(node, lo, hi):
            if node < 0:
                self.boxes[-1 - node, 0] = lo
                self.boxes[-1 - node, 1] = hi
                return
            a, c = self.axis[node], self.cut[node]
            hl = hi.copy()
            hl[a] = min(hl[a], c)
            walk(self.left[node], lo.copy(), hl)
            lr = lo.copy()
            lr[a] = max(lr[a], c)
            walk(self.right[node], lr, hi.copy())

        walk(0, lo, hi)

    # -- queries ----------------------------------------------------------------------------
    def owner(self, x: np.ndarray, n: int | None = None) -> np.ndarray:
        """Owning rank of each of the first n rows of x (positions wrapped into periodic axes)."""
        n = x.shape[0] if n is None else n
        if self.nranks == 1:
            return np.zeros(n, dtype=np.int64)
        return _owner(x, n, self.axis, self.cut, self.left, self.right)

    @staticmethod
    def imbalance(counts) -> float:
        """max / mean - 1 of the particle counts per rank (0: perfectly balanced)."""
        counts = np.asarray(counts, dtype=float)
        mean = counts.mean() if counts.size else 0.0
        return float(counts.max() / mean - 1.0) if mean > 0 else 0.0

    def needs_rebalance(self, counts) -> bool:
        return self.nranks > 1 and self.imbalance(counts) > self.threshold

    def box(self, rank: int) -> tuple[np.ndarray, np.ndarray]:
        return self.boxes[rank, 0].copy(), self.boxes[rank, 1].copy()
