"""Structural meshes: node coordinates, element connectivity blocks, named node sets and
face sets (the wetted surface is a face set). Read through meshio or made in code.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .sections import StructureInputError, check_range

_DIM_OF_CELL = {"line": 1, "triangle": 2}


def _indices(what: str, a, owner: str = "StructureMesh") -> np.ndarray:
    """``a`` as int64 node indices; a float that is not a whole number is refused (it used to be
    cut to an integer without a word)."""
    arr = np.asarray(a)
    if arr.size and arr.dtype.kind == "f":
        bad = ~np.isfinite(arr) | (arr != np.round(arr))
        if bad.any():
            raise StructureInputError(f"{owner}: {what} has the index {float(arr[bad].ravel()[0])!r}; "
                                      f"allowed: whole node numbers")
    elif arr.size and arr.dtype.kind not in "iub":
        raise StructureInputError(f"{owner}: {what} is of type {arr.dtype}; allowed: whole node numbers")
    return np.ascontiguousarray(arr, dtype=np.int64)


def _whole(owner: str, name: str, value, lo: int) -> int:
    """A whole number >= lo (a bool, a float with a fraction or a string refused by name)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) or value < lo:
        raise StructureInputError(f"{owner}: field '{name}' = {value!r}; allowed: a whole number >= {lo}")
    return int(value)


def _length(owner: str, name: str, value) -> float:
    """A finite length > 0 [m] (a negative radius turned the generated faces inward)."""
    return check_range(owner, name, value, 0.0, None, lo_open=True)


def _dim(owner: str, value) -> int:
    if isinstance(value, (bool, np.bool_)) or value not in (2, 3):
        raise StructureInputError(f"{owner}: field 'dim' = {value!r}; allowed: 2 or 3")
    return int(value)


def _point(owner: str, name: str, value, n: int) -> np.ndarray:
    try:
        c = np.asarray(value, dtype=float).ravel()
    except (TypeError, ValueError):
        c = np.full(0, np.nan)
    if c.shape != (n,) or not np.isfinite(c).all():
        raise StructureInputError(f"{owner}: field '{name}' = {value!r}; allowed: {n} finite coordinates [m]")
    return c


@dataclass
class StructureMesh:
    """points (n, dim) with dim 2 or 3; ``cells`` {meshio cell type: (ne, k) int};
    ``node_sets`` {name: node indices}; ``face_sets`` {name: (nf, 2) segments in 2D or
    (nf, 3) triangles in 3D}; ``cell_sets`` {name: {cell type: element indices}}."""

    points: np.ndarray
    cells: dict = field(default_factory=dict)
    node_sets: dict = field(default_factory=dict)
    face_sets: dict = field(default_factory=dict)
    cell_sets: dict = field(default_factory=dict)

    def __post_init__(self):
        self.points = np.ascontiguousarray(self.points, dtype=float)
        if self.points.ndim != 2 or self.points.shape[1] not in (2, 3):
            raise StructureInputError(f"StructureMesh: field 'points' has shape {self.points.shape}; "
                                      f"allowed: (n, 2) or (n, 3)")
        if not np.isfinite(self.points).all():
            bad = int(np.flatnonzero(~np.isfinite(self.points).all(axis=1))[0])
            raise StructureInputError(f"StructureMesh: field 'points' has node {bad} at "
                                      f"{self.points[bad].tolist()}; allowed: finite coordinates [m]")
        n = self.points.shape[0]
        for kind, c in list(self.cells.items()):
            c = _indices(f"cells '{kind}'", c)
            self.cells[kind] = c
            if c.size and (c.min() < 0 or c.max() >= n):
                raise StructureInputError(f"StructureMesh: cells '{kind}' reference node {int(c.max())}; "
                                          f"allowed: 0..{n - 1}")
        for name, s in list(self.node_sets.items()):
            self.node_sets[name] = self._check_nodes(f"node set '{name}'", s)
        k = 2 if self.dim == 2 else 3
        for name, f in list(self.face_sets.items()):
            f = _indices(f"face set '{name}'", f)
            if (f.ndim == 2 and f.shape[1] != k) or f.ndim > 2 or f.size % k:
                raise StructureInputError(
                    f"StructureMesh: face set '{name}' has shape {f.shape}; allowed: (nf, {k}) "
                    f"({'segments of 2 nodes in 2D' if k == 2 else 'triangles of 3 nodes in 3D'})")
            f = np.ascontiguousarray(f.reshape(-1, k))
            self._check_nodes(f"face set '{name}'", f.ravel())
            self.face_sets[name] = f

    def _check_nodes(self, what, s):
        s = _indices(what, s).ravel()
        n = self.points.shape[0]
        if s.size and (s.min() < 0 or s.max() >= n):
            bad = s[(s < 0) | (s >= n)][0]
            raise StructureInputError(f"StructureMesh: {what} has node {int(bad)}; allowed: 0..{n - 1}")
        return s

    @property
    def dim(self) -> int:
        return self.points.shape[1]

    @property
    def n_nodes(self) -> int:
        return self.points.shape[0]

    def nodes(self, sel) -> np.ndarray:
        """Node indices from a node-set name, a face-set name or an index array."""
        if isinstance(sel, str):
            if sel in self.node_sets:
                return self.node_sets[sel]
            if sel in self.face_sets:
                return np.unique(self.face_sets[sel])
            raise StructureInputError(f"StructureMesh: no node or face set '{sel}'; known: "
                                      f"{', '.join(sorted(set(self.node_sets) | set(self.face_sets)))}")
        return self._check_nodes("node selection", sel)

    # --- meshio
    @staticmethod
    def from_meshio(m, dim: int | None = None) -> "StructureMesh":
        """From a meshio.Mesh: line and triangle cells; ``point_sets`` become node sets,
        ``cell_sets`` of line (2D) / triangle (3D) cells become face sets (and cell sets);
        Gmsh physical groups arrive as cell_sets through ``meshio.read``."""
        pts = np.asarray(m.points, dtype=float)
        if dim is None:
            dim = 3 if pts.shape[1] == 3 and np.abs(pts[:, 2]).max() > 0 else 2
        pts = pts[:, :dim]
        cells: dict = {}
        offsets = []
        for block in m.cells:
            kind = block.type
            if kind not in _DIM_OF_CELL:
                offsets.append((kind, None))
                continue
            prev = cells.get(kind)
            offsets.append((kind, 0 if prev is None else prev.shape[0]))
            cells[kind] = block.data if prev is None else np.vstack([prev, block.data])
        node_sets = {k: np.asarray(v, dtype=np.int64) for k, v in getattr(m, "point_sets", {}).items()}
        face_sets, cell_sets = {}, {}
        face_kind = "line" if dim == 2 else "triangle"
        for name, per_block in getattr(m, "cell_sets", {}).items():
            if name.startswith("gmsh:"):
                continue
            sel: dict = {}
            for (kind, off), idx in zip(offsets, per_block):
                if off is None or idx is None or len(idx) == 0:
                    continue
                sel.setdefault(kind, []).append(np.asarray(idx, dtype=np.int64) + off)
            sel = {k: np.concatenate(v) for k, v in sel.items()}
            cell_sets[name] = sel
            if face_kind in sel:
                face_sets[name] = cells[face_kind][sel[face_kind]]
        return StructureMesh(pts, cells, node_sets, face_sets, cell_sets)

    @staticmethod
    def read(path: str, dim: int | None = None) -> "StructureMesh":
        import meshio
        return StructureMesh.from_meshio(meshio.read(path), dim)

    # --- generators
    @staticmethod
    def line(n: int, L: float, dim: int = 2, direction=None) -> "StructureMesh":
        """n straight elements from the origin along ``direction`` (default x), length L.
        Node sets 'start', 'end', 'all'."""
        own = "StructureMesh.line"
        n, dim, L = _whole(own, "n", n, 1), _dim(own, dim), _length(own, "L", L)
        d = np.zeros(dim)
        d[0] = 1.0
        if direction is not None:
            d = np.asarray(direction, dtype=float)
            norm = np.linalg.norm(d) if d.shape == (dim,) else 0.0
            if d.shape != (dim,) or not (np.isfinite(norm) and norm > 0):
                raise StructureInputError(f"StructureMesh.line: field 'direction' = {np.asarray(direction).tolist()}; "
                                          f"allowed: {dim} finite components, not all zero")
            d = d / norm
        s = np.linspace(0.0, L, n + 1)
        pts = s[:, None] * d[None, :]
        conn = np.column_stack([np.arange(n), np.arange(1, n + 1)])
        return StructureMesh(pts, {"line": conn}, {"start": [0], "end": [n], "all": np.arange(n + 1)},
                             {"all": conn} if dim == 2 else {})

    @staticmethod
    def ring(n: int, R: float, center=(0.0, 0.0)) -> "StructureMesh":
        """2D closed ring of n straight elements on radius R; node 0 at the bottom (angle -pi/2),
        counter-clockwise. Face set 'outer': segments (a, b) whose right-hand normal
        (t_y, -t_x), t = x_b - x_a, points outward; node sets 'bottom' (node 0), 'top', 'all'."""
        own = "StructureMesh.ring"
        n, R = _whole(own, "n", n, 3), _length(own, "R", R)
        center = _point(own, "center", center, 2)
        a = -0.5 * np.pi + 2.0 * np.pi * np.arange(n) / n
        pts = np.column_stack([center[0] + R * np.cos(a), center[1] + R * np.sin(a)])
        conn = np.column_stack([np.arange(n), (np.arange(n) + 1) % n])
        return StructureMesh(pts, {"line": conn}, {"bottom": [0], "top": [n // 2], "all": np.arange(n)},
                             {"outer": conn.copy()})

    @staticmethod
    def rectangle(nx: int, ny: int, a: float, b: float, dim: int = 3) -> "StructureMesh":
        """Triangulated rectangle [0,a] x [0,b] (z = 0), nx x ny squares, each cut into 2
        triangles with alternating diagonals (union-jack free, unbiased). Node sets 'edge'
        (whole boundary), 'x0', 'x1', 'y0', 'y1', 'all'; face set 'surface'."""
        own = "StructureMesh.rectangle"
        nx, ny = _whole(own, "nx", nx, 1), _whole(own, "ny", ny, 1)
        a, b, dim = _length(own, "a", a), _length(own, "b", b), _dim(own, dim)
        xs, ys = np.linspace(0, a, nx + 1), np.linspace(0, b, ny + 1)
        X, Y = np.meshgrid(xs, ys, indexing="ij")
        pts = np.column_stack([X.ravel(), Y.ravel()] + ([np.zeros(X.size)] if dim == 3 else []))
        idx = lambda i, j: i * (ny + 1) + j
        tris = []
        for i in range(nx):
            for j in range(ny):
                p0, p1, p2, p3 = idx(i, j), idx(i + 1, j), idx(i + 1, j + 1), idx(i, j + 1)
                if (i + j) % 2 == 0:
                    tris += [(p0, p1, p2), (p0, p2, p3)]
                else:
                    tris += [(p0, p1, p3), (p1, p2, p3)]
        tris = np.array(tris)
        xa, ya = pts[:, 0], pts[:, 1]
        tol = 1e-12 * max(a, b)
        ns = {"x0": np.where(xa < tol)[0], "x1": np.where(xa > a - tol)[0],
              "y0": np.where(ya < tol)[0], "y1": np.where(ya > b - tol)[0], "all": np.arange(len(pts))}
        ns["edge"] = np.unique(np.concatenate([ns["x0"], ns["x1"], ns["y0"], ns["y1"]]))
        return StructureMesh(pts, {"triangle": tris}, ns, {"surface": tris} if dim == 3 else {})

    @staticmethod
    def sphere(R: float, refine: int = 2, center=(0.0, 0.0, 0.0)) -> "StructureMesh":
        """Icosphere of radius R (20 * 4^refine triangles, outward orientation). Face set
        'surface', node set 'all'."""
        own = "StructureMesh.sphere"
        if not isinstance(refine, (int, np.integer)) or isinstance(refine, bool) or not 0 <= refine <= 7:
            raise StructureInputError(f"{own}: field 'refine' = {refine!r}; allowed: a whole "
                                      f"number in 0..7 (20 x 4^refine triangles)")
        R, center = _length(own, "R", R), _point(own, "center", center, 3)
        t = (1.0 + 5 ** 0.5) / 2.0
        v = np.array([[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t],
                      [0, -1, -t], [0, 1, -t], [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]], float)
        f = np.array([[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4],
                      [11, 10, 2], [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8],
                      [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]])
        v /= np.linalg.norm(v, axis=1)[:, None]
        for _ in range(int(refine)):
            mid = {}
            verts = list(v)

            def midpoint(i, j):
                key = (min(i, j), max(i, j))
                if key not in mid:
                    m = verts[i] + verts[j]
                    verts.append(m / np.linalg.norm(m))
                    mid[key] = len(verts) - 1
                return mid[key]

            nf = []
            for a, b, c in f:
                ab, bc, ca = midpoint(a, b), midpoint(b, c), midpoint(c, a)
                nf += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
            v, f = np.array(verts), np.array(nf)
        pts = R * v + center
        return StructureMesh(pts, {"triangle": f}, {"all": np.arange(len(pts))}, {"surface": f})
