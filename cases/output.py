"""The one output writer: ParaView series (VTU + PVD via meshio), CSV series, JSON, restart npz.

Every file is written atomically (a temporary file renamed over the target), so a run that
crashes while writing never leaves a broken file; CSV rows are appended and flushed as they
come, so a stopped run keeps everything recorded up to then.
"""
from __future__ import annotations

import json
import math
import os
from pathlib import Path

import meshio
import numpy as np


def atomic_write_bytes(path: Path, data: bytes) -> None:
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def write_json(path: Path, obj) -> None:
    """Standard JSON (no bare NaN/Infinity tokens): a non-finite number is written as null."""
    text = json.dumps(_finite(obj), indent=2, sort_keys=False, default=_jsonable, allow_nan=False)
    atomic_write_bytes(path, (text + "\n").encode())


def _finite(o):
    """``o`` with numpy values made plain and every NaN/inf float replaced by None."""
    if isinstance(o, (np.generic, np.ndarray)):
        o = o.tolist()
    if isinstance(o, float):
        return o if math.isfinite(o) else None
    if isinstance(o, dict):
        return {k: _finite(v) for k, v in o.items()}
    if isinstance(o, (list, tuple, set)):
        return [_finite(v) for v in o]
    return o


def _jsonable(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (set, tuple)):
        return list(o)
    return str(o)


def save_npz(path: Path, arrays: dict) -> None:
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp.npz")
    with open(tmp, "wb") as f:  # a file object: np.savez appends no suffix; fsync as atomic_write_bytes
        np.savez(f, **arrays)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def load_npz(path: Path) -> dict:
    with np.load(path, allow_pickle=False) as f:
        return {k: f[k] for k in f.files}


class CsvSeries:
    """One CSV file of time series; the header is fixed by the first row."""

    def __init__(self, path: Path, columns=None, rows=None):
        self.path = Path(path)
        self.columns = list(columns) if columns else None
        self.data: dict[str, list] = {c: [] for c in self.columns} if self.columns else {}
        self._f = None
        if rows is not None:  # continuing a run: rewrite what was recorded
            self.columns = list(rows)
            self.data = {c: list(map(float, rows[c])) for c in self.columns}
            self._open()
            for k in range(len(self.data[self.columns[0]])):
                self._f.write(",".join(repr(self.data[c][k]) for c in self.columns) + "\n")
            self._f.flush()

    def _open(self):
        self._f = open(self.path, "w")
        self._f.write(",".join(self.columns) + "\n")

    def append(self, row: dict) -> None:
        if self.columns is None:
            self.columns = list(row)
            self.data = {c: [] for c in self.columns}
        if self._f is None:
            self._open()
        if set(row) != set(self.columns):
            raise ValueError(f"{self.path.name}: row columns {sorted(row)} differ from {self.columns}")
        for c in self.columns:
            self.data[c].append(float(row[c]))
        self._f.write(",".join(repr(float(row[c])) for c in self.columns) + "\n")
        self._f.flush()

    def arrays(self) -> dict[str, np.ndarray]:
        return {c: np.asarray(v) for c, v in self.data.items()}

    def close(self):
        if self._f is not None:
            self._f.close()
            self._f = None


class PvdSeries:
    """A ParaView time series: DIR/NAME/NAME_00000.vtu ... and the index DIR/NAME.pvd.

    ``entries`` (a restart's record of frames written so far) keeps only the frames whose files
    exist in ``out_dir``: a run continued into another folder lists the frames it writes there,
    not those left in the original folder (the CSV series, in contrast, are carried whole).
    """

    def __init__(self, out_dir: Path, name: str, entries=None):
        self.out_dir = Path(out_dir)
        self.name = name
        (self.out_dir / name).mkdir(parents=True, exist_ok=True)
        self.entries: list[tuple[float, str]] = [(float(t), str(f)) for t, f in entries or []
                                                 if (self.out_dir / str(f)).is_file()]

    def write(self, t: float, frame) -> None:
        k = len(self.entries)
        used = {f for _, f in self.entries}
        while (rel := f"{self.name}/{self.name}_{k:05d}.vtu") in used:  # entries dropped on restart
            k += 1
        pts = np.ascontiguousarray(frame.points, dtype=np.float64)
        cells, cell_data = frame.cells, frame.cell_data or {}
        if cells is None or sum(len(block[1]) for block in cells) == 0:
            # points alone (particles; a structure of rigid bodies or point masses): a file of
            # no cells is one ParaView shows nothing of and meshio cannot read back
            cells = [("vertex", np.arange(len(pts), dtype=np.int64).reshape(-1, 1))]
            cell_data = {}
        point_data = {k_: np.ascontiguousarray(v) for k_, v in frame.point_data.items()}
        mesh = meshio.Mesh(pts, cells, point_data=point_data, cell_data=cell_data)
        path = self.out_dir / rel
        tmp = path.with_name(path.stem + ".tmp.vtu")
        mesh.write(tmp, file_format="vtu", binary=True)
        os.replace(tmp, path)
        self.entries.append((float(t), rel))
        self._write_index()

    def _write_index(self) -> None:
        rows = "\n".join(f'    <DataSet timestep="{t:.9g}" group="" part="0" file="{f}"/>'
                         for t, f in self.entries)
        xml = ('<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">\n'
               f"  <Collection>\n{rows}\n  </Collection>\n</VTKFile>\n")
        atomic_write_bytes(self.out_dir / f"{self.name}.pvd", xml.encode())
