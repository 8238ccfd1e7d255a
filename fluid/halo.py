"""Halo exchange and migration of particles between MPI ranks.

Ghost rows (Particles docstring) come in two sorts, kept in this order after the local rows:

1. self images: periodic images of this rank's own rows (``P.ghost_src``/``P.ghost_shift``,
   exactly as the serial NeighbourSearch makes them);
2. halo copies: rows of other ranks, received in rank order, each with the periodic shift
   (0 when the two subdomains touch directly) added by the sender.

A row x of rank s is copied to rank r with shift S when x + S lies in the box of r widened by
the interaction radius r_c = 2h + skin (Decomposition.boxes), for every combination S of
{-L, 0, +L} over the periodic axes (S = 0 and r = s excluded). After migration every local row
lies inside its own box, so every pair closer than r_c is in some rank's lists, and the lists
stay valid until a row has moved skin/2, as in the serial search. A box widened by r_c holds
the corner regions too (a superset of the r_c ball around the box; the extra rows are never
within r_c of a local row and so never enter a list).

The plan (send rows, shifts, receive counts) is made at each list build; between builds
:meth:`Halo.refresh` resends the current values of the requested arrays along the same plan,
one message per neighbour rank with non-blocking Isend/Irecv (all posted before any wait,
while the self images are refreshed). :meth:`Halo.start` / :meth:`Halo.finish` split a
refresh in two so that the solver computes the rows that read no halo row in between.

Migration (:func:`migrate`) moves every row whose owner changed, with every array of the
Particles object (its whole state, gid included), to the owner in one all-to-all.
"""
from __future__ import annotations

import itertools

import numpy as np
from numba import njit, prange

from .neighbours import refresh_ghosts, refresh_ghosts_1d

TAG_HALO = 61
TAG_MIGRATE = 62


@njit(cache=True)
def _in_box(x, n, shift, lo, hi, dim, out):
    """out[i] = x[i] + shift inside [lo, hi] in the first dim axes; returns the count."""
    k = 0
    for i in range(n):
        ok = True
        for d in range(dim):
            y = x[i, d] + shift[d]
            if y < lo[d] or y > hi[d]:
                ok = False
                break
        if ok:
            out[k] = i
            k += 1
    return k


@njit(cache=True, parallel=True)
def _pack(buf, col, a, idx, shift, with_shift):
    for k in prange(idx.shape[0]):
        i = idx[k]
        for d in range(a.shape[1]):
            buf[k, col + d] = a[i, d] + (shift[k, d] if with_shift else 0.0)


@njit(cache=True, parallel=True)
def _unpack(buf, col, a, row0):
    for k in prange(buf.shape[0]):
        for d in range(a.shape[1]):
            a[row0 + k, d] = buf[k, col + d]


def _columns(arrays):
    cols, c = [], 0
    for a in arrays:
        w = 1 if a.ndim == 1 else a.shape[1]
        cols.append(c)
        c += w
    return cols, c


def pack_rows(arrays, idx, shift=None, shift_first=False, out=None):
    """Rows idx of each array side by side in one float64 buffer (len(idx), total width),
    ``out`` when given (of that shape).

    With shift_first, the first array (positions) gets ``shift`` (len(idx), 3) added."""
    cols, width = _columns(arrays)
    buf = np.empty((idx.shape[0], width)) if out is None else out
    sh = shift if shift is not None else np.zeros((idx.shape[0], 3))
    for j, (a, c) in enumerate(zip(arrays, cols)):
        a2 = a.reshape(a.shape[0], -1)
        if a2.dtype != np.float64:
            buf[:, c:c + a2.shape[1]] = a2[idx]
        else:
            _pack(buf, c, a2, idx, sh, shift_first and j == 0)
    return buf


def unpack_rows(buf, arrays, row0):
    cols, _ = _columns(arrays)
    for a, c in zip(arrays, cols):
        a2 = a.reshape(a.shape[0], -1)
        if a2.dtype != np.float64:
            a2[row0:row0 + buf.shape[0]] = buf[:, c:c + a2.shape[1]].astype(a2.dtype)
        else:
            _unpack(buf, c, a2, row0)


def periodic_shifts(periodic):
    """All shift vectors over the periodic axes (the zero shift first)."""
    per = [(a, hi - lo) for a, lo, hi in periodic]
    out = []
    for signs in itertools.product((0.0, 1.0, -1.0), repeat=len(per)):
        s = np.zeros(3)
        for (a, L), sg in zip(per, signs):
            s[a] = sg * L
        out.append(s)
    return out


def exchange(comm, send: dict, recv_counts: dict, width: int, tag: int, buffer=None):
    """Non-blocking point-to-point exchange of float64 row buffers: send {rank: (n, width)},
    receive recv_counts {rank: n}; returns {rank: buffer}. ``buffer(key, n, width)``, when
    given, supplies the receive buffers (kept between calls)."""
    reqs, out = [], {}
    for r, n in recv_counts.items():
        if n:
            out[r] = np.empty((n, width)) if buffer is None else buffer(("recv", r), n, width)
            reqs.append(comm.Irecv(out[r], source=r, tag=tag))
    for r, buf in send.items():
        if buf.shape[0]:
            reqs.append(comm.Isend(np.ascontiguousarray(buf), dest=r, tag=tag))
    return reqs, out


def migrate(comm, P, decomp, owner=None) -> int:
    """Send every local row that decomp assigns to another rank to that rank (collective).

    All arrays of P travel (gid included); ghosts are dropped. ``owner`` (optional) is the
    owner of each local row (from wrapped positions). Returns the number of rows sent away."""
    from mpi4py import MPI
    n = P.n_local
    P.n_ghost = 0
    if owner is None:
        owner = decomp.owner(P.x, n)
    me, size = comm.rank, comm.size
    leave = owner != me
    n_out = int(leave.sum())
    counts = np.bincount(owner[leave], minlength=size).astype(np.int64) if n_out else np.zeros(size, np.int64)
    recv = np.empty(size, dtype=np.int64)
    comm.Alltoall(counts, recv)
    arrays = [getattr(P, name) for name in P.names]
    send = {}
    if n_out:
        rows = np.nonzero(leave)[0]
        dest = owner[rows]
        for r in np.unique(dest):
            send[int(r)] = pack_rows(arrays, rows[dest == r])
    _, width = _columns(arrays)
    reqs, got = exchange(comm, send, {r: int(recv[r]) for r in range(size) if r != me}, width, TAG_MIGRATE)
    MPI.Request.Waitall(reqs)
    if n_out:
        keep = np.nonzero(~leave)[0]
        for a in arrays:
            a[: keep.shape[0]] = a[keep]
        n = keep.shape[0]
    n_in = int(recv.sum() - recv[me])
    P.reserve(n + n_in)
    arrays = [getattr(P, name) for name in P.names]
    row = n
    for r in sorted(got):
        unpack_rows(got[r], arrays, row)
        row += got[r].shape[0]
    P.n_local = row
    if n_out or n_in:
        P.layout += 1
    return n_out


class Halo:
    """The ghost plan of one rank and its refresh (module docstring)."""

    #: arrays a ghost row needs, sent at each build (positions first)
    BUILD_FIELDS = ("x", "v", "rho", "m", "kind", "group", "gid", "p", "c")

    def __init__(self, comm, dim: int, periodic=()):
        self.comm = comm
        self.dim = dim
        self.periodic = tuple(periodic)
        self.shifts = periodic_shifts(self.periodic)
        self.send_idx: dict[int, np.ndarray] = {}
        self.send_shift: dict[int, np.ndarray] = {}
        self.recv_count: dict[int, int] = {}
        self.recv_row0: dict[int, int] = {}
        self.n_self = 0
        self._bufs: dict = {}
        self.messages = 0        # point-to-point messages sent, all refreshes
        self.bytes_sent = 0
        self.comm_time = 0.0     # seconds in exchange / waits (this rank)

    def build(self, P, decomp, rc: float) -> None:
        """Make the self images and the halo copies of every neighbour (collective)."""
        import time
        t0 = time.perf_counter()
        comm, me, size = self.comm, self.comm.rank, self.comm.size
        n = P.n_local
        idx_buf = np.empty(max(n, 1), dtype=np.int64)
        self_src, self_shift = [], []
        send_idx, send_shift = {}, {}
        for r in range(size):
            lo = decomp.boxes[r, 0] - rc
            hi = decomp.boxes[r, 1] + rc
            rows, shifts = [], []
            for s in self.shifts:
                if r == me and not s.any():
                    continue
                k = _in_box(P.x, n, s, lo, hi, self.dim, idx_buf)
                if k:
                    rows.append(idx_buf[:k].copy())
                    shifts.append(np.broadcast_to(s, (k, 3)).copy())
            if not rows:
                continue
            if r == me:
                self_src, self_shift = rows, shifts
            else:
                send_idx[r] = np.concatenate(rows)
                send_shift[r] = np.concatenate(shifts)
        gs = np.concatenate(self_src) if self_src else np.zeros(0, dtype=np.int64)
        gsh = np.concatenate(self_shift) if self_shift else np.zeros((0, 3))
        counts = np.zeros(size, dtype=np.int64)
        for r, idx in send_idx.items():
            counts[r] = idx.shape[0]
        recv = np.empty(size, dtype=np.int64)
        comm.Alltoall(counts, recv)
        self.send_idx, self.send_shift = send_idx, send_shift
        self.recv_count = {r: int(recv[r]) for r in range(size) if r != me and recv[r]}
        self.n_self = gs.shape[0]
        row = n + self.n_self
        self.recv_row0 = {}
        for r in sorted(self.recv_count):
            self.recv_row0[r] = row
            row += self.recv_count[r]
        P.reserve(row)
        P.n_ghost = row - n
        P.ghost_src, P.ghost_shift = gs, gsh
        self.comm_time += time.perf_counter() - t0
        self.refresh(P, positions=True, arrays=self.BUILD_FIELDS[1:])

    @property
    def n_halo(self) -> int:
        """Halo copies received by this rank (not counting self images)."""
        return int(sum(self.recv_count.values()))

    @property
    def neighbours(self) -> list[int]:
        return sorted(set(self.send_idx) | set(self.recv_count))

    def _buffer(self, key, n: int, width: int) -> np.ndarray:
        """A (n, width) float64 message buffer kept per (direction, rank, width), so that a
        refresh allocates nothing once the sizes have settled (a list build may grow them)."""
        key = key + (width,)
        b = self._bufs.get(key)
        if b is None or b.shape[0] < n:
            b = self._bufs[key] = np.empty((max(n, 1), width))
        return b[:n]

    def refresh(self, P, positions: bool = True, arrays=None) -> None:
        """Copy the current source values into every ghost row (self images and halo)."""
        self.finish(self.start(P, positions, arrays))

    def start(self, P, positions: bool = True, arrays=None):
        """First half of :meth:`refresh`: post every Isend/Irecv and refresh the self images;
        returns the handle :meth:`finish` needs. Between the two the caller may compute the
        rows that read no halo row (ParallelSearch.n_interior)."""
        import time
        names = ("v", "rho", "m", "kind", "group", "gid", "p", "c") if arrays is None else arrays
        arrs = [getattr(P, a) if isinstance(a, str) else a for a in names]
        if positions:
            arrs = [P.x] + arrs
        if not arrs:
            return None
        t0 = time.perf_counter()
        _, width = _columns(arrs)
        send = {r: pack_rows(arrs, idx, self.send_shift[r], shift_first=positions,
                             out=self._buffer(("send", r), idx.shape[0], width))
                for r, idx in self.send_idx.items()}
        reqs, got = exchange(self.comm, send, self.recv_count, width, TAG_HALO, self._buffer)
        self.messages += len(send)
        self.bytes_sent += sum(b.nbytes for b in send.values())
        self.comm_time += time.perf_counter() - t0
        # the self images while the messages travel
        if self.n_self:
            if positions:
                refresh_ghosts(P.x, P.n_local, P.ghost_src, P.ghost_shift, True)
            for a in (arrs[1:] if positions else arrs):
                if a.ndim == 2:
                    refresh_ghosts(a, P.n_local, P.ghost_src, P.ghost_shift, False)
                else:
                    refresh_ghosts_1d(a, P.n_local, P.ghost_src)
        return reqs, got, arrs, send

    def finish(self, handle) -> None:
        """Second half of :meth:`refresh`: wait for the messages, unpack the halo rows."""
        if handle is None:
            return
        import time
        from mpi4py import MPI
        reqs, got, arrs, _send = handle   # the send buffers live until the wait
        t0 = time.perf_counter()
        MPI.Request.Waitall(reqs)
        for r, buf in got.items():
            unpack_rows(buf, arrs, self.recv_row0[r])
        self.comm_time += time.perf_counter() - t0
