"""The structure model: nodes, element groups, boundary conditions, damping, rigid bodies,
airbags, the explicit central-difference step and the energy account.

One step (``advance(dt)``), from x(n), v(n-1/2):

1. internal forces f_int(x(n)) of every element group (corotational kernels);
2. external forces f_ext(n) = coupling forces (``set_external_forces``) + gravity + nodal
   loads + airbag pressure (volume of x(n), gas law);
3. stiffness-proportional (Rayleigh beta) damping force -beta K (d(n) - d(n-1)) / dt of each
   element's local (corotated) deformation d, rotated like its internal force, i.e.
   -beta K v(n-1/2) in the corotated frames: a rigid motion is not damped (the rate of the
   global f_int(n) - f_int(n-1) that it replaces also holds the rotation of a stressed
   element and braked a free spinning beam: at beta 1e-3, 30 rad/s it lost 40 % of its
   angular momentum in 1 s);
4. rigid bodies: resultant force and torque of their nodes plus the body's gravity
   mass * g at its CG (its nodes' lumped masses feel none), kick and drift
   (``rigid.RigidBody``; its mass-proportional damping dissipates into W_damp); their
   nodes get the secant velocity to their new positions;
5. prescribed motion sets v(n+1/2) of its DOFs;
6. central difference (``kernels.central_difference``) with the mass-proportional damping
   (Rayleigh alpha and nodal damping) time-centred; the velocity kick spans
   t(n+1/2) - t(n-1/2) = (dt(n-1) + dt(n)) / 2, so the step size may change between steps;
7. energy account at t(n) (``EnergyAccount``), gas update of airbags, t += dt.

The energy balance is   KE + IE - KE0 - IE0 - W_ext + W_damp = 0   (to O(dt^2)), with KE the
central-difference kinetic energy m v(n-1/2) v(n+1/2) / 2, IE the strain energy of the
elements, W_ext the work of external forces and reactions of prescribed DOFs (trapezoidal
rule) and W_damp the work dissipated by damping.
"""
from __future__ import annotations

import csv
import math
import warnings
from dataclasses import dataclass
from typing import Callable

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from . import kernels
from .airbag import Airbag
from .groups import Beam2DGroup, Beam3DGroup, MembraneGroup, ShellGroup
from .mesh import StructureMesh, _indices
from .rigid import RigidBody
from .sections import BeamSection, MembraneSection, ShellSection, StabilityError, StructureInputError, check_range

_DOF_NAMES = {2: ("ux", "uy", "rz"), 3: ("ux", "uy", "uz", "rx", "ry", "rz")}


@dataclass
class DampingWindow:
    """Damping term active for t_start <= t < t_end.

    kind 'mass': alpha [1/s] on the DOFs of ``nodes`` (None: all), force -alpha m v;
    kind 'stiffness': beta [s], force -beta K v."""

    kind: str
    coef: float
    t_start: float = 0.0
    t_end: float = math.inf
    nodes: np.ndarray | None = None

    def active(self, t: float) -> bool:
        return self.t_start <= t < self.t_end


class EnergyAccount:
    """Energies per recorded step: t, kinetic, internal, external_work, damping_work,
    balance = KE + IE - KE0 - IE0 - W_ext + W_damp, and balance_rel = |balance| / max(KE + IE,
    |W_ext|, W_damp, KE0 + IE0).

    Every ``every``-th step is kept, in a buffer of at most ``max_rows`` rows: when it is
    full, every other row is dropped and ``every`` doubles (the rows kept are those of the
    steps that are multiples of the new ``every``), so a long run's history stays bounded.
    ``last`` is always the latest step's row."""

    columns = ("t", "kinetic", "internal", "external_work", "damping_work", "balance", "balance_rel")

    def __init__(self, every: int = 1, max_rows: int = 20000):
        self.every = int(check_range("EnergyAccount", "every", every, 1, None))
        self.max_rows = int(check_range("EnergyAccount", "max_rows", max_rows, 2, None))
        self._buf = np.empty((min(1024, self.max_rows), len(self.columns)))
        self._steps = np.empty(self._buf.shape[0], dtype=np.int64)
        self.n = 0
        self.E0 = None
        self.last = None

    @property
    def rows(self) -> np.ndarray:
        """The recorded rows (n, 7), oldest first (a view)."""
        return self._buf[:self.n]

    def record(self, step, t, ke, ie, wext, wdamp):
        if self.E0 is None:
            self.E0 = ke + ie
        bal = ke + ie - self.E0 - wext + wdamp
        scale = max(abs(ke + ie), abs(wext), abs(wdamp), abs(self.E0), 1e-300)
        self.last = (t, ke, ie, wext, wdamp, bal, abs(bal) / scale)
        if step % self.every:
            return
        if self.n == self._buf.shape[0]:
            if self.n < self.max_rows:  # grow up to max_rows
                k = min(2 * self.n, self.max_rows)
                self._buf = np.resize(self._buf, (k, len(self.columns)))
                self._steps = np.resize(self._steps, k)
            else:  # full: decimate
                self.every *= 2
                keep = np.where(self._steps[:self.n] % self.every == 0)[0]
                self.n = keep.size
                self._buf[:self.n] = self._buf[keep]
                self._steps[:self.n] = self._steps[keep]
                if step % self.every:
                    return
        self._buf[self.n] = self.last
        self._steps[self.n] = step
        self.n += 1

    def state(self) -> np.ndarray:
        """E0, every and the last row (restart: the balance goes on from the same E0)."""
        if self.E0 is None:
            return np.full(2 + len(self.columns), np.nan)
        return np.array([self.E0, self.every, *self.last], dtype=float)

    def load_state(self, a):
        a = np.asarray(a, dtype=float)
        if np.isnan(a[0]):
            self.E0, self.last = None, None
        else:
            self.E0 = float(a[0])
            self.every = int(a[1])
            self.last = tuple(float(v) for v in a[2:])

    def array(self) -> dict[str, np.ndarray]:
        a = self.rows
        return {c: a[:, i].copy() for i, c in enumerate(self.columns)}

    def write_csv(self, path):
        with open(path, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(self.columns)
            for r in self.rows:
                w.writerow([f"{v:.10g}" for v in r])


def _prescribed(fn, t: float, nodes: np.ndarray) -> np.ndarray:
    """fn(t) of a prescription: a scalar or one value per node (StructureInputError naming the
    time and the shape otherwise: a broadcast error deep in advance() before). A NaN is left to
    the stability guard, which names the node and keeps the last good state."""
    out = fn(t)  # an error inside the user's function is theirs, with its own traceback
    try:
        val = np.asarray(out, dtype=float)
    except (TypeError, ValueError) as exc:
        raise StructureInputError(f"Structure.prescribe: fn({t!r}) = {out!r} is no number ({exc})") from None
    if val.shape not in ((), (1,), (len(nodes),)):
        raise StructureInputError(f"Structure.prescribe: fn({t!r}) = {val.tolist()!r}; allowed: a scalar "
                                  f"or {len(nodes)} values (one per node)")
    return val


class Structure:
    """Explicit finite-element structure on a :class:`StructureMesh` (2D or 3D).

    Build: ``add_beams``, ``add_shells``, ``add_membranes``, ``add_point_mass``, ``fix``,
    ``prescribe``, ``add_load``, ``set_gravity``, ``add_damping``, ``add_rigid_body``,
    ``add_airbag``; then ``finalize(safety)``. Run: ``advance(dt)`` (or ``step()`` with the
    stable dt). See the package docstring for the coupling interface.
    """

    def __init__(self, mesh: StructureMesh, name: str = "structure"):
        self.mesh = mesh
        self.name = name
        self.dim = mesh.dim
        self.ndn = 3 if self.dim == 2 else 6
        n = mesh.n_nodes
        self.n_nodes = n
        self.X0 = mesh.points.copy()
        self.x = mesh.points.copy()
        self.th = np.zeros(n if self.dim == 2 else 1)
        self.R = np.tile(np.eye(3), (n if self.dim == 3 else 1, 1, 1))
        nd = n * self.ndn
        self.v = np.zeros(nd)
        self.m = np.zeros(nd)
        self.point_mass = np.zeros(nd)
        self.free = np.ones(nd)
        self.f_int = np.zeros(nd)
        self.f_ext = np.zeros(nd)
        self.f_coupling = np.zeros(nd)
        self.f_loads = np.zeros(nd)
        self.f_damp = np.zeros(nd)
        self.f_react = np.zeros(nd)
        self.a_force = np.zeros(nd)
        self.du = np.zeros(nd)
        self.alpha = np.zeros(nd)
        self.gravity = np.zeros(self.dim)
        self.groups: list = []
        self.loads: list = []
        self.prescribed: list = []
        self.damping: list[DampingWindow] = []
        self.rigid_bodies: list[RigidBody] = []
        self.airbags: list[Airbag] = []
        self.t = 0.0
        self.steps = 0
        self.finalized = False
        self.energy = EnergyAccount()
        self.safety = 0.9

    # ------------------------------------------------------------------ building
    def _sel(self, nodes) -> np.ndarray:
        return self.mesh.nodes(nodes)

    def _elements(self, conn, kind: str):
        if isinstance(conn, str):
            if conn in self.mesh.cell_sets and kind in self.mesh.cell_sets[conn]:
                return self.mesh.cells[kind][self.mesh.cell_sets[conn][kind]]
            if conn in self.mesh.face_sets and self.mesh.face_sets[conn].shape[1] == (2 if kind == "line" else 3):
                return self.mesh.face_sets[conn]
            if conn == "all" and kind in self.mesh.cells:
                return self.mesh.cells[kind]
            raise StructureInputError(f"Structure: no {kind} cells named '{conn}'")
        if conn is None:
            if kind not in self.mesh.cells:
                raise StructureInputError(f"Structure: the mesh has no '{kind}' cells")
            return self.mesh.cells[kind]
        return np.asarray(conn)

    def _check_open(self):
        if self.finalized:
            raise StructureInputError("Structure: already finalized; add elements and conditions before finalize()")

    def add_beams(self, section: BeamSection, conn=None, orientation=None, name: str = "beams"):
        """Euler-Bernoulli beams on line cells ``conn`` (None: all line cells of the mesh, or
        a cell/face set name). 3D: ``orientation`` is a vector in the local x-y plane."""
        self._check_open()
        c = self._elements(conn, "line")
        g = Beam2DGroup(c, self.X0, section, name) if self.dim == 2 else \
            Beam3DGroup(c, self.X0, section, orientation, name)
        self.groups.append(g)
        return g

    def add_shells(self, section: ShellSection, conn=None, name: str = "shells"):
        self._check_open()
        if self.dim != 3:
            raise StructureInputError("Structure.add_shells: shells need a 3D mesh (a flat plate read from "
                                      "a file at z = 0 is read as 2D: StructureMesh.read(path, dim=3)); "
                                      "use beams with plane_strain=True for a 2D wall")
        g = ShellGroup(self._elements(conn, "triangle"), self.X0, section, name)
        self.groups.append(g)
        return g

    def add_membranes(self, section: MembraneSection, conn=None, name: str = "membranes"):
        self._check_open()
        if self.dim != 3:
            raise StructureInputError("Structure.add_membranes: membranes need a 3D mesh")
        g = MembraneGroup(self._elements(conn, "triangle"), self.X0, section, self.ndn, name)
        self.groups.append(g)
        return g

    def add_point_mass(self, nodes, mass: float, rotary: float = 0.0):
        """Lumped mass [kg] (and isotropic rotary inertia [kg m^2]) added at each node."""
        self._check_open()
        check_range("Structure.add_point_mass", "mass", mass, 0.0, None)
        check_range("Structure.add_point_mass", "rotary", rotary, 0.0, None)
        for k in self._sel(nodes):
            self.point_mass[self.ndn * k:self.ndn * k + self.dim] += mass
            self.point_mass[self.ndn * k + self.dim:self.ndn * (k + 1)] += rotary

    def _dof_index(self, dofs) -> list[int]:
        names = _DOF_NAMES[self.dim]
        if dofs is None or dofs == "all":
            return list(range(self.ndn))
        if dofs == "translations":
            return list(range(self.dim))
        if dofs == "rotations":
            return list(range(self.dim, self.ndn))
        out = []
        for d in ([dofs] if isinstance(dofs, (str, int)) else dofs):
            if isinstance(d, str):
                if d not in names:
                    raise StructureInputError(f"Structure: DOF {d!r} unknown; allowed: {', '.join(names)}")
                out.append(names.index(d))
            else:
                if not 0 <= int(d) < self.ndn:
                    raise StructureInputError(f"Structure: DOF {d!r} out of range; allowed: 0..{self.ndn - 1}")
                out.append(int(d))
        return out

    def fix(self, nodes, dofs=None):
        """Fix DOFs ('all', 'translations', 'rotations', or names ux uy uz rx ry rz) of nodes."""
        self._check_open()
        for k in self._sel(nodes):
            for d in self._dof_index(dofs):
                if self.free[self.ndn * k + d] < 0.0:  # fixing would silently drop the prescription
                    raise StructureInputError(f"Structure.fix: node {int(k)} DOF {_DOF_NAMES[self.dim][d]} is "
                                              f"prescribed; allowed: DOFs not prescribed (a prescription "
                                              f"given after fix() overrides it)")
                self.free[self.ndn * k + d] = 0.0

    def prescribe(self, nodes, dofs, fn: Callable[[float], float], kind: str = "displacement"):
        """Prescribed motion of DOFs of nodes: ``kind`` 'displacement' (u(t) from the initial
        position; in 3D translations only) or 'velocity' (v(t)); fn(t) returns a scalar or one
        value per node."""
        self._check_open()
        if kind not in ("displacement", "velocity"):
            raise StructureInputError(f"Structure.prescribe: field 'kind' = {kind!r}; allowed: "
                                      f"'displacement', 'velocity'")
        if not callable(fn):
            raise StructureInputError(f"Structure.prescribe: field 'fn' = {fn!r}; allowed: a function of "
                                      f"the time t [s] (e.g. lambda t: 0.01 * t)")
        d = self._dof_index(dofs)
        if kind == "displacement" and self.dim == 3 and any(i >= 3 for i in d):
            raise StructureInputError("Structure.prescribe: 3D rotations can be prescribed as 'velocity' only")
        nodes = self._sel(nodes)
        for i in d:
            idx = self.ndn * nodes + i
            self.free[idx] = -1.0
            self.prescribed.append((nodes, i, idx, fn, kind))

    def add_load(self, nodes, force, fn: Callable[[float], float] | None = None):
        """Nodal load: ``force`` (ndn components per node, or dim for forces only) times
        fn(t) (default 1), added to the external forces."""
        if fn is not None and not callable(fn):
            raise StructureInputError(f"Structure.add_load: field 'fn' = {fn!r}; allowed: None or a function "
                                      f"of the time t [s] scaling the force")
        f = np.zeros(self.ndn)
        force = np.asarray(force, dtype=float).ravel()
        if force.size not in (self.dim, self.ndn):
            raise StructureInputError(f"Structure.add_load: field 'force' has {force.size} components; "
                                      f"allowed: {self.dim} or {self.ndn}")
        if not np.all(np.isfinite(force)):
            raise StructureInputError(f"Structure.add_load: field 'force' = {force.tolist()}; allowed: finite values")
        f[:force.size] = force
        nodes = self._sel(nodes)
        if fn is None and self.finalized:
            self.f_const.reshape(-1, self.ndn)[nodes] += f
        else:
            self.loads.append((nodes, f, fn))

    def set_gravity(self, g):
        """Gravitational acceleration vector (dim,) [m/s^2] acting on the lumped masses of
        the nodes and on each rigid body (its mass, at its centre of gravity)."""
        g = np.asarray(g, dtype=float).ravel()
        if g.size != self.dim:
            raise StructureInputError(f"Structure.set_gravity: field 'g' has {g.size} components; allowed: {self.dim}")
        if not np.all(np.isfinite(g)):
            raise StructureInputError(f"Structure.set_gravity: field 'g' = {g.tolist()}; allowed: finite values")
        if self.finalized:  # change the gravity part of the constant loads (bodies: _body_step)
            mn = np.where(self.slave[:, None], 0.0, self.m_nodal.reshape(-1, self.ndn)[:, :self.dim])
            self.f_const.reshape(-1, self.ndn)[:, :self.dim] += mn * (g - self.gravity)
        self.gravity = g

    def add_damping(self, kind: str, coef: float, t_start: float = 0.0, t_end: float = math.inf, nodes=None):
        """Damping window: kind 'mass' (alpha [1/s], nodal mass-proportional, optional node
        set) or 'stiffness' (beta [s]); active for t_start <= t < t_end. Rayleigh damping
        C = alpha M + beta K is one window of each kind."""
        if kind not in ("mass", "stiffness"):
            raise StructureInputError(f"Structure.add_damping: field 'kind' = {kind!r}; allowed: 'mass', 'stiffness'")
        check_range("Structure.add_damping", "coef", coef, 0.0, None)
        check_range("Structure.add_damping", "t_start", t_start, 0.0, None)
        if not t_end > t_start:
            raise StructureInputError(f"Structure.add_damping: field 't_end' = {t_end!r}; allowed: > t_start = {t_start!r}")
        if kind == "stiffness" and nodes is not None:
            raise StructureInputError("Structure.add_damping: stiffness damping acts on all elements; field 'nodes' must be None")
        sel = None if nodes is None else self._sel(nodes)
        self.damping.append(DampingWindow(kind, float(coef), float(t_start), float(t_end), sel))
        self._stable = None

    def add_rayleigh_damping(self, alpha: float, beta: float, t_start: float = 0.0, t_end: float = math.inf):
        """Rayleigh damping C = alpha M + beta K (alpha [1/s], beta [s], both >= 0; a zero
        coefficient adds no window) for t_start <= t < t_end."""
        check_range("Structure.add_rayleigh_damping", "alpha", alpha, 0.0, None)
        check_range("Structure.add_rayleigh_damping", "beta", beta, 0.0, None)
        if alpha > 0:
            self.add_damping("mass", alpha, t_start, t_end)
        if beta > 0:
            self.add_damping("stiffness", beta, t_start, t_end)

    def add_rigid_body(self, nodes, mass: float | None = None, inertia=None, cg=None, ref_node=None,
                       velocity=None, omega=None, name: str = "body") -> dict:
        """Make ``nodes`` (and ``ref_node``, a node at the CG to which beams attach) one rigid
        body. Mass, CG and inertia default to the lumped masses of those nodes (computed at
        finalize); a given mass replaces theirs (gravity acts on the body as mass * g at
        the CG; with no nodal mass, give ``cg`` or ``ref_node``, and ``inertia``), and the
        inertia from the nodes is then scaled by mass / (their mass). The CG: ``cg``; else
        ``ref_node`` where mass and inertia are both given or the nodes carry no mass; else the
        centre of the nodes' masses, where a ``ref_node`` given must lie. Nodes of a body may not
        be fixed or prescribed. ``omega``: initial angular velocity (space axes; scalar in
        2D). Returns the body's specification; the :class:`RigidBody` objects are ``rigid_bodies`` after
        ``finalize()``, in the order added. Elements with all nodes in one body are dropped
        (they do no work and do not limit dt); their mass stays with the body."""
        self._check_open()
        nodes = self._sel(nodes)
        if ref_node is not None:
            n = self.mesh.n_nodes
            if (not isinstance(ref_node, (int, np.integer)) or isinstance(ref_node, bool)
                    or not 0 <= ref_node < n):
                raise StructureInputError(f"Structure.add_rigid_body: field 'ref_node' = {ref_node!r}; "
                                          f"allowed: a node number in 0..{n - 1}")
            nodes = np.unique(np.append(nodes, int(ref_node)))
        for b in self.rigid_bodies:
            if np.intersect1d(b.nodes, nodes).size:
                raise StructureInputError(f"Structure.add_rigid_body: body '{name}' shares nodes with '{b.name}'")
        spec = dict(nodes=nodes, mass=mass, inertia=inertia, cg=cg, ref_node=ref_node, velocity=velocity,
                    omega=omega, name=name)
        self._rb_specs = getattr(self, "_rb_specs", []) + [spec]
        return spec

    def add_airbag(self, faces, name: str = "airbag", **gas) -> Airbag:
        """Control-volume airbag on a closed outward face set (name or (nf, 3) array); keyword
        arguments as :class:`structure.airbag.Airbag`."""
        self._check_open()  # finalize() starts the gas (initial volume and mass)
        if self.dim != 3:
            raise StructureInputError("Structure.add_airbag: airbags need a 3D mesh")
        if isinstance(faces, str):
            if faces not in self.mesh.face_sets:
                raise StructureInputError(f"Structure.add_airbag: field 'faces' = {faces!r} is no face set; known: "
                                          f"{', '.join(sorted(self.mesh.face_sets)) or 'none'}")
            f = self.mesh.face_sets[faces]
        else:
            f = _indices("field 'faces'", faces, f"Structure.add_airbag '{name}'")  # 0.4 was node 0
        fi = np.asarray(f, dtype=np.int64)
        if fi.size and (fi.min() < 0 or fi.max() >= self.n_nodes):
            bad = fi[(fi < 0) | (fi >= self.n_nodes)][0]
            raise StructureInputError(f"Structure.add_airbag '{name}': field 'faces' references node {int(bad)}; "
                                      f"allowed: 0..{self.n_nodes - 1}")
        bag = Airbag(f, name=name, **gas)
        self.airbags.append(bag)
        return bag

    # ------------------------------------------------------------------ finalize
    def finalize(self, safety: float = 0.9):
        """Lumped masses, rigid bodies, stable time step. ``safety`` in (0, 1]."""
        self.safety = check_range("Structure.finalize", "safety", safety, 0.0, 1.0, lo_open=True)
        self._check_open()
        m = self.point_mass.copy()
        for g in self.groups:
            np.add.at(m, g.dofs.ravel(), g.lumped_mass().ravel())
        self.m_nodal = m.copy()
        slave = np.zeros(self.n_nodes, dtype=bool)
        self.rigid_bodies = []
        for spec in getattr(self, "_rb_specs", []):
            self.rigid_bodies.append(self._make_body(spec, m))
            slave[spec["nodes"]] = True
        self.slave = slave
        # elements entirely inside one rigid body do no work: drop them
        for b in self.rigid_bodies:
            inside = np.zeros(self.n_nodes, dtype=bool)
            inside[b.nodes] = True
            for g in self.groups:
                keep = ~inside[g.conn].all(axis=1)
                if not keep.all():
                    g.conn = g.conn[keep]
                    if g.conn.shape[0] > 0:  # a group wholly inside the body is dropped below
                        g.set_geometry(self.X0)
        self.groups = [g for g in self.groups if g.conn.shape[0] > 0]
        sl = np.repeat(slave, self.ndn)
        if np.any(self.free[sl] != 1.0):
            k = int(np.where(sl & (self.free != 1.0))[0][0])
            b = next(b for b in self.rigid_bodies if k // self.ndn in b.nodes)
            raise StructureInputError(f"Structure.finalize: node {k // self.ndn} DOF {_DOF_NAMES[self.dim][k % self.ndn]} "
                                      f"is fixed or prescribed but carried by rigid body '{b.name}'; allowed: "
                                      f"rigid-body nodes free (fix or prescribe nodes outside the body)")
        self.free[sl] = -1.0
        # rotations carried by no element (membrane-only or bare nodes) are not integrated
        rot = np.zeros(self.ndn, dtype=bool)
        rot[self.dim:] = True
        norot = np.tile(rot, self.n_nodes) & (m <= 0) & ~sl
        self.free[norot] = 0.0
        if np.any((m <= 0) & (self.free != 0) & ~sl):
            k = int(np.where((m <= 0) & (self.free != 0) & ~sl)[0][0])
            raise StructureInputError(f"Structure.finalize: node {k // self.ndn} DOF "
                                      f"{_DOF_NAMES[self.dim][k % self.ndn]} has no mass and is not fixed; "
                                      f"add elements, a point mass, or fix it")
        self.m = np.where(m > 0, m, 1.0)
        self.m_ke = np.where(sl, 0.0, m)  # KE of slave DOFs is the bodies'
        z = lambda: np.zeros_like(self.f_int)
        self.f_ext_prev, self.f_react_prev = z(), z()
        self.f_dmp, self.f_dmp_prev, self.du_prev, self.v_old = z(), z(), z(), z()
        # gravity on the lumped masses (translations) of the nodes not carried by a rigid
        # body; a body gets mass * g at its centre of gravity (_body_step)
        self.f_const = z()
        mg = self.m_nodal.reshape(-1, self.ndn)[:, :self.dim] * self.gravity
        mg[slave] = 0.0
        self.f_const.reshape(-1, self.ndn)[:, :self.dim] = mg
        for nodes, force, fn in [ld for ld in self.loads if ld[2] is None]:
            self.f_const.reshape(-1, self.ndn)[nodes] += force
        self.loads = [ld for ld in self.loads if ld[2] is not None]
        self._alpha_key = None
        self._beta = 0.0
        self.W_ext = 0.0
        self.W_damp = 0.0
        for bag in self.airbags:
            bag.start(self._x3())
        # each bag's rigid bodies: (the body's nodes in the bag's gathered numbering, the body)
        self._bag_bodies = [[(np.ascontiguousarray(np.nonzero(np.isin(bag.nodes, b.nodes))[0]), b)
                             for b in self.rigid_bodies if np.isin(bag.nodes, b.nodes).any()]
                            for bag in self.airbags]
        self._omega_e = np.concatenate([g.omega_max() for g in self.groups]) if self.groups else np.zeros(0)
        self._bodies_on_elements()
        self._stable = None
        self.finalized = True
        self._first = True
        return self

    def _bodies_on_elements(self) -> None:
        """Raise the frequency bound of the elements that end on a rigid body lighter than
        their own lumped mass there. The element bound assumes each node at least as heavy
        as the element's share; a body node moves as the body does, with the translational
        mass 1 / (1/m + r^2 / I_min) at its distance r from the CG and the rotary mass I_min,
        and where that is a fraction 1/q of the elements' nodal mass the element's
        frequencies grow by at most sqrt(q). (A 0.01 kg body at the tip of a beam whose
        node carries 0.157 kg went unstable at the stable step, found by a review helper.)"""
        if not self.rigid_bodies or not self.groups:
            return
        ndn, d = self.ndn, self.dim
        mn = self.m_nodal.reshape(-1, ndn)
        q = np.ones(self.n_nodes)
        for b in self.rigid_bodies:
            qt = mn[b.nodes, 0] / b.point_masses(b.r0)
            qr = mn[b.nodes, d:].max(axis=1) / b.I_min if ndn > d \
                else np.zeros(len(b.nodes))
            q[b.nodes] = np.maximum(q[b.nodes], np.maximum(qt, qr))
        if not (q > 1.0).any():
            return
        k = 0
        for g in self.groups:
            ne = g.conn.shape[0]
            self._omega_e[k:k + ne] *= np.sqrt(q[g.conn].max(axis=1))
            k += ne

    @staticmethod
    def _vector(owner: str, name: str, value, n: int) -> np.ndarray:
        """value as n finite floats, or StructureInputError naming the field."""
        try:
            a = np.asarray(value, dtype=float).ravel()
        except (TypeError, ValueError):
            raise StructureInputError(f"{owner}: field '{name}' = {value!r} is not a number or vector") from None
        if a.size != n:
            raise StructureInputError(f"{owner}: field '{name}' has {a.size} components; allowed: {n}")
        if not np.all(np.isfinite(a)):
            raise StructureInputError(f"{owner}: field '{name}' = {a.tolist()}; allowed: finite values")
        return a

    def _make_body(self, spec, m) -> RigidBody:
        nodes = spec["nodes"]
        d = self.dim
        mi = m.reshape(-1, self.ndn)[nodes, 0]
        own = f"Structure.add_rigid_body '{spec['name']}'"
        if spec["mass"] is not None:
            mass = check_range(own, "mass", spec["mass"], 0.0, None, lo_open=True)
        else:
            mass = float(mi.sum())
            if not mass > 0.0:
                raise StructureInputError(f"{own}: field 'mass' = None and its nodes carry no mass; give "
                                          f"'mass' (> 0) or add elements / point masses to the nodes")
        X = self.X0[nodes]
        explicit = spec["mass"] is not None and spec["inertia"] is not None
        if spec["cg"] is not None:
            cg = self._vector(own, "cg", spec["cg"], d)
        elif spec["ref_node"] is not None and (explicit or not mi.sum() > 0.0):
            cg = self.X0[int(spec["ref_node"])]
        elif mi.sum() > 0.0:
            cg = (mi[:, None] * X).sum(axis=0) / mi.sum()
            r = spec["ref_node"]
            size = float(np.ptp(X, axis=0).max()) if len(X) > 1 else 0.0
            if r is not None and np.linalg.norm(self.X0[int(r)] - cg) > 1e-9 * max(size, 1e-300):
                # the mass distribution (and the inertia taken from it) is about its own centroid:
                # a CG put at ref_node instead made the body turn about the wrong point, silently
                raise StructureInputError(
                    f"{own}: field 'ref_node' = {int(r)} lies at {self.X0[int(r)].tolist()}, not at the centre "
                    f"{cg.tolist()} of the masses of its nodes, which give the body's mass or inertia; allowed: "
                    f"a ref_node at that centre, 'cg' given, or 'mass' and 'inertia' both given (the CG then "
                    f"at ref_node)")
        else:
            raise StructureInputError(f"{own}: field 'cg' = None and its nodes carry no mass to place the "
                                      f"centre of gravity; give 'cg' ({d} coordinates) or 'ref_node'")
        inertia = spec["inertia"]
        if inertia is None and not mi.sum() > 0.0:
            raise StructureInputError(f"{own}: field 'inertia' = None and its nodes carry no mass to "
                                      f"compute it from; give 'inertia' (> 0)")
        if inertia is None:
            # the nodes' mass distribution about the cg, scaled to the body's mass when 'mass'
            # is given (a body heavier than its elements keeps their radius of gyration)
            scale = mass / float(mi.sum())
            r = X - cg
            J = m.reshape(-1, self.ndn)[nodes, self.ndn - 1]
            if d == 3:
                inertia = scale * (np.einsum("k,kij->ij", mi, (r ** 2).sum(1)[:, None, None] * np.eye(3)[None]
                                             - r[:, :, None] * r[:, None, :]) + J.sum() * np.eye(3))
            else:
                inertia = scale * float((mi * (r ** 2).sum(1)).sum() + J.sum())
        b = RigidBody(d, mass, inertia, cg, spec["velocity"], spec["omega"], nodes, name=spec["name"])
        b.r0 = X - cg  # node offsets at t = 0 (space axes)
        b.ref_node = spec["ref_node"]
        # initial nodal velocities from the body motion
        V = self.v.reshape(-1, self.ndn)
        w = b.omega_space
        if d == 3:
            V[nodes, :3] = b.v + np.cross(w, b.r0)
            V[nodes, 3:] = w
        else:
            V[nodes, 0] = b.v[0] - w * b.r0[:, 1]
            V[nodes, 1] = b.v[1] + w * b.r0[:, 0]
            V[nodes, 2] = w
        return b

    # ------------------------------------------------------------------ time step
    def stable_dt(self) -> float:
        """Stable time step: safety * 2 / omega_max (omega_max: the largest element
        frequency, an upper bound of the assembled one, with each airbag's gas stiffness
        added to its square, recomputed every step), reduced for stiffness damping
        beta to (2 / omega)(sqrt(1 + xi^2) - xi), xi = beta omega / 2 (Belytschko et al.,
        eq. 6.2.31), beta the largest sum of the stiffness windows active at one time.
        Rigid bodies alone: inf."""
        if not self.finalized:
            raise StructureInputError("Structure.stable_dt: call finalize() first")
        if self._stable is None or self.airbags:
            w2 = float(self._omega_e.max()) ** 2 if self._omega_e.size else 0.0
            # the gas stiffness of each bag (rank one, airbag.py) at its last refresh; the
            # bound of a sum is at most the sum of the bounds (a soft bag's breathing mode ran
            # at omega dt 6.6 at the elements' stable step, unstable at step 11)
            for bag, bodies in zip(self.airbags, self._bag_bodies):
                w2 += bag.omega2(self.m, self.free, self.ndn, bodies)
            if not w2 > 0.0:
                self._stable = math.inf
            else:
                w = math.sqrt(w2)
                beta = self._beta_max()
                xi = 0.5 * beta * w
                # sqrt(1 + xi^2) - xi without the cancellation at large xi (it gave 0 at beta 1e4)
                self._stable = self.safety * 2.0 / w / (math.hypot(1.0, xi) + xi)
        return self._stable

    def _beta_max(self) -> float:
        """The largest stiffness-proportional beta active at any one time: the windows'
        coefficients add up where they overlap (``_alpha``), and the sum only changes at
        a window's start or end, so its maximum is reached at some window's start."""
        st = [dw for dw in self.damping if dw.kind == "stiffness"]
        return max([sum(w.coef for w in st if w.active(dw.t_start)) for dw in st] + [0.0])

    @property
    def dt(self) -> float:
        return self.stable_dt()

    def _x3(self) -> np.ndarray:
        if self.dim == 3:
            return self.x
        return np.column_stack([self.x, np.zeros(self.n_nodes)])

    def internal_forces(self, cd: float = 0.0, fd: np.ndarray | None = None) -> np.ndarray:
        """f_int at the current configuration (also sets each group's energy and local
        deformation d); with cd = -beta / dt != 0 the stiffness damping force of the local
        deformation rate is added into fd (``advance``)."""
        self.f_int[:] = 0.0
        for g in self.groups:
            try:
                g.forces(self.x, self.th, self.R, self.f_int, cd, fd)
            except ZeroDivisionError:  # numba's division check: an element of zero length or area
                raise StabilityError(
                    f"structure '{self.name}': an element of group '{g.name}' collapsed to zero length "
                    f"or area at step {self.steps}, t = {self.t:.6g} s (unstable, or its nodes driven "
                    f"onto each other); allowed: elements of nonzero size") from None
        return self.f_int

    def _external(self, t: float):
        f = self.f_ext
        np.add(self.f_coupling, self.f_const, out=f)
        for nodes, force, fn in self.loads:
            s = 1.0 if fn is None else float(fn(t))
            f.reshape(-1, self.ndn)[nodes] += s * force
        for bag in self.airbags:
            bag.refresh(self.x, f, self.ndn)

    def _alpha(self, t: float) -> float:
        """Per-DOF mass-proportional coefficient (recomputed when the active set changes)
        and the active stiffness-proportional beta."""
        key = tuple(dw.active(t) for dw in self.damping)
        if key != self._alpha_key:
            self._alpha_key = key
            self.alpha[:] = 0.0
            self._beta = 0.0
            for dw, on in zip(self.damping, key):
                if not on:
                    continue
                if dw.kind == "mass":
                    if dw.nodes is None:
                        self.alpha += dw.coef
                    else:
                        self.alpha.reshape(-1, self.ndn)[dw.nodes] += dw.coef
                else:
                    self._beta += dw.coef
        return self._beta

    def advance(self, dt: float | None = None):
        """One explicit step of size dt (default: the stable dt); dt may not exceed the
        stable step without its safety factor (stable_dt() / safety)."""
        if not self.finalized:
            self.finalize()
        sdt = self.stable_dt()
        if dt is None:
            dt = sdt
        if isinstance(dt, (str, bytes, bool)) or not isinstance(dt, (int, float, np.floating, np.integer)):
            raise StructureInputError(f"Structure.advance: field 'dt' = {dt!r}; allowed: a number of seconds")
        if not math.isfinite(dt):
            rng = f"(0, {sdt / self.safety:g}]" if math.isfinite(sdt) else \
                "finite and > 0 (no elements limit the step: give dt explicitly)"
            raise StructureInputError(f"Structure.advance: field 'dt' = {dt!r}; allowed: {rng}")
        if not (dt > 0.0) or dt > sdt / self.safety * (1.0 + 1e-12):
            raise StructureInputError(f"Structure.advance: field 'dt' = {dt!r}; allowed: (0, {sdt / self.safety:g}] "
                                      f"(stable step {sdt:g} s with safety {self.safety})")
        t = self.t
        first = self._first
        # 1-3: forces at x(n), stiffness damping of the local deformation rate
        beta = self._alpha(t)
        fd = self.f_damp
        fd[:] = 0.0
        self.internal_forces(-beta / self._dt_prev if beta > 0.0 and not first else 0.0, fd)
        self._external(t)
        np.subtract(self.f_ext, self.f_int, out=self.a_force)
        self.a_force += fd
        # velocity kick over t(n+1/2) - t(n-1/2) = (dt(n-1) + dt(n)) / 2 (Belytschko et al.,
        # box 6.1: a changing step, e.g. the sub-steps of a variable fluid step); the first
        # step kicks v(1/2) = v(0) + dt/2 a(0)
        h = 0.5 * dt if first else 0.5 * (self._dt_prev + dt)
        wb = 0.5 if first or dt == self._dt_prev else self._dt_prev / (self._dt_prev + dt)
        if first:  # v(0) of prescribed DOFs consistent with the prescription
            for nodes, i, idx, fn, kind in self.prescribed:
                if kind == "velocity":
                    self.v[idx] = _prescribed(fn, 0.0, nodes)
                else:
                    self.v[idx] = (_prescribed(fn, dt, nodes) - _prescribed(fn, 0.0, nodes)) / dt
        np.copyto(self.v_old, self.v)
        # 4: rigid bodies
        self._wb = wb
        for b in self.rigid_bodies:
            if not first:  # work of the body's gravity over the last step (as the nodes' du_prev)
                self.W_ext += b.mass * float(self.gravity @ (b.x - b._x_prev))
            b._x_prev = b.x.copy()
            p_prev = b.p_damp
            self._body_step(b, h, dt)
            if not first:  # its damping, dissipated over the last step (trapezoidal rule)
                self.W_damp -= 0.5 * self._dt_prev * (p_prev + b.p_damp)
        # 5: prescribed motion
        for nodes, i, idx, fn, kind in self.prescribed:
            if kind == "velocity":
                self.v[idx] = _prescribed(fn, t + 0.5 * dt, nodes)
            elif i < self.dim:
                self.v[idx] = (self.X0[nodes, i] + _prescribed(fn, t + dt, nodes) - self.x[nodes, i]) / dt
            else:
                self.v[idx] = (_prescribed(fn, t + dt, nodes) - self.th[nodes]) / dt
        # 6: central difference (the first step kicks over dt/2 from the given v(0))
        kernels.central_difference(self.v, self.x, self.th, self.R, self.a_force, self.m, self.free,
                                   self.alpha, h, dt, self.dim, self.du)
        # 7: energy at t(n), gas update
        ke, dwe, dwd = kernels.energy_step(self.m_ke, self.v_old, self.v, self.alpha, self.free, first, h,
                                           self.a_force, self.m, fd, self.du_prev, self.f_ext_prev,
                                           self.f_ext, self.f_react_prev, self.f_react,
                                           self.f_dmp_prev, self.f_dmp, wb)
        for b in self.rigid_bodies:
            ke += b._ke
        ie = 0.0
        for g in self.groups:
            ie += g.energy.sum()
        self.W_ext += dwe
        self.W_damp += dwd
        self.energy.record(self.steps, t, ke, ie, self.W_ext, self.W_damp)
        # swap current -> previous
        self.f_ext_prev, self.f_ext = self.f_ext, self.f_ext_prev
        self.f_react_prev, self.f_react = self.f_react, self.f_react_prev
        self.f_dmp_prev, self.f_dmp = self.f_dmp, self.f_dmp_prev
        self.du_prev, self.du = self.du, self.du_prev
        for g in self.groups:  # local deformation at t(n), for the next step's damping
            np.copyto(g.d_prev, g.d)
        for bag in self.airbags:
            bag.update_gas(t, dt)
        self._dt_prev = dt
        self._first = False
        self.t = t + dt
        self.steps += 1
        self._guard()

    def _guard(self) -> None:
        """Stop with StabilityError (naming step, time, node and quantity) at the first
        non-finite position or velocity, before it spreads to the coupled fluid as NaN."""
        for what, a in (("position", self.x.reshape(-1)), ("velocity", self.v)):
            k = kernels.first_non_finite(a)
            if k >= 0:
                if what == "position":
                    node, d = divmod(k, self.x.shape[1])
                    comp = "xyz"[d]
                else:
                    node, d = divmod(k, self.ndn)
                    comp = _DOF_NAMES[self.dim][d]
                raise StabilityError(
                    f"structure unstable at step {self.steps}, t = {self.t:.6g} s: node {node} has a "
                    f"non-finite {what} ({comp}); reduce the step (safety, now {self.safety}) or "
                    f"check the loads and the section data")

    def gravity_energy(self) -> float:
        """-sum m g . x [J] of the gravity as it is applied: the lumped masses of the nodes
        not carried by a rigid body, and each body's mass at its centre of gravity."""
        if not self.finalized:
            self.finalize()
        g = np.asarray(self.gravity, dtype=float)[:self.dim]
        mn = self.m_nodal.reshape(-1, self.ndn)[:, :self.dim]
        free = ~self.slave
        e = -float(np.sum(mn[free] * self.x[free] * g))
        for b in self.rigid_bodies:
            e -= float(b.mass * np.dot(b.x, g))
        return e

    def _body_step(self, b: RigidBody, h: float, dt: float):
        nodes = b.nodes
        A = self.a_force.reshape(-1, self.ndn)
        x = self.x[nodes]
        r = x - b.x
        F = A[nodes, :self.dim].sum(axis=0) + b.mass * self.gravity  # gravity at the CG
        if self.dim == 3:
            tau = np.cross(r, A[nodes, :3]).sum(axis=0) + A[nodes, 3:].sum(axis=0)
        else:
            tau = float((r[:, 0] * A[nodes, 1] - r[:, 1] * A[nodes, 0]).sum() + A[nodes, 2].sum())
        a = self.alpha.reshape(-1, self.ndn)[nodes, 0]
        b.alpha = float(a.max()) if a.size else 0.0
        b.kick(h, F, tau)
        Q_old = b.rotation()
        b._ke = b.kinetic_energy_step(self._first, self._wb)
        b.drift(dt)
        Q_new = b.rotation()
        xn = b.x + b.r0 @ Q_new.T
        V = self.v.reshape(-1, self.ndn)
        V[nodes, :self.dim] = (xn - x) / dt
        if self.dim == 3:
            dR = Q_new @ Q_old.T
            w = np.empty(3)
            kernels.rot_log(dR, w)
            V[nodes, 3:] = w / dt
            b._dR = dR
        else:
            V[nodes, 2] = b.omega

    # ------------------------------------------------------------------ linear analysis
    def stiffness_matrix(self) -> sp.csr_matrix:
        """Global tangent stiffness at the initial (unstressed) configuration: the element
        blocks rotated to global axes and summed (scipy CSR, n * ndn square)."""
        nd = self.n_nodes * self.ndn
        rows, cols, vals = [], [], []
        for g in self.groups:
            Kg = g.global_blocks()
            d = g.dofs
            k = d.shape[1]
            rows.append(np.repeat(d, k, axis=1).ravel())
            cols.append(np.tile(d, (1, k)).ravel())
            vals.append(Kg.ravel())
        if not rows:
            return sp.csr_matrix((nd, nd))
        return sp.coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                             shape=(nd, nd)).tocsr()

    def mass_vector(self) -> np.ndarray:
        """Lumped (diagonal) mass of every DOF."""
        if not self.finalized:
            raise StructureInputError("Structure.mass_vector: call finalize() first")
        return self.m_nodal.copy()

    def free_dofs(self) -> np.ndarray:
        """DOFs that are neither fixed nor prescribed nor carried by a rigid body."""
        return np.where(self.free > 0)[0]

    def static_solve(self, f: np.ndarray) -> np.ndarray:
        """Linear static displacement u (n * ndn) of K u = f on the free DOFs (others 0)."""
        K = self.stiffness_matrix()
        fr = self.free_dofs()
        f = np.asarray(f, dtype=float).ravel()
        if f.size != K.shape[0]:
            raise StructureInputError(f"Structure.static_solve: field 'f' has {f.size} entries; allowed: "
                                      f"{K.shape[0]} (n_nodes x {self.ndn} DOFs)")
        u = np.zeros(K.shape[0])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", spla.MatrixRankWarning)
            u[fr] = spla.spsolve(K[fr][:, fr].tocsc(), f[fr])
        if not np.isfinite(u).all():
            raise StructureInputError("Structure.static_solve: the stiffness is singular on the free DOFs "
                                      "(the structure can move as a rigid body); allowed: enough fixed or "
                                      "prescribed DOFs to hold it")
        return u

    def modes(self, k: int = 6):
        """The k lowest natural angular frequencies omega [rad/s] (ascending) and mode shapes
        (n * ndn, k) of K phi = omega^2 M phi with the lumped M, on the free DOFs.

        Sparse shift-invert Lanczos (ARPACK) on M^-1/2 K M^-1/2 with a small negative shift,
        so rigid-body modes (omega = 0) are found too; no dense LAPACK call. The shift is 1e-9
        of the mean diagonal. The diagonal grows with the stiffest, shortest elements (a ring of
        232 / 4,096 elements: 1.1e13 / 9.0e17), and eigenvalues far below the shift come out of
        the shift-invert only lambda/|sigma| apart: at 1e-6 of the diagonal the 4,096-element
        ring's n = 2 pair (lambda = 3.2e5) sat 3.6e-7 of the shift from the rigid modes, and
        ARPACK took 13,000 iterations (30-90 s) and left the rigid modes at 2 rad/s (now 0.4 s
        and 0). Much smaller shifts make the factorisation near singular (1e-12: the 232-element
        ring's n = 2 pair split by 8e-8); at 232 elements the frequencies move by 3e-10."""
        if not isinstance(k, (int, np.integer)) or isinstance(k, bool) or k < 1:
            raise StructureInputError(f"Structure.modes: field 'k' = {k!r}; allowed: a whole number >= 1")
        K = self.stiffness_matrix()
        M = self.mass_vector()
        fr = self.free_dofs()
        if fr.size < 2:
            raise StructureInputError(f"Structure.modes: {fr.size} free DOF(s) (every other one fixed or "
                                      f"prescribed); allowed: at least 2 free DOFs")
        s = 1.0 / np.sqrt(M[fr])
        A = (sp.diags(s) @ K[fr][:, fr] @ sp.diags(s)).tocsc()
        k = int(min(k, fr.size - 1))
        d = A.diagonal()
        sigma = -1e-9 * float(np.abs(d).mean())
        # a start vector of a fixed seed: ARPACK's own random one made the frequencies differ
        # from run to run by ~1e-8 (ring n = 3 pair), and so the metrics of two identical runs
        v0 = np.random.default_rng(12345).standard_normal(A.shape[0])
        lam, Y = spla.eigsh(A, k=k, sigma=sigma, which="LM", tol=1e-12, v0=v0)
        o = np.argsort(lam)
        lam, Y = lam[o], Y[:, o]
        phi = np.zeros((K.shape[0], lam.size))
        phi[fr] = Y * s[:, None]
        return np.sqrt(np.maximum(lam, 0.0)), phi

    # ------------------------------------------------------------------ coupling interface
    def interface_faces(self, face_set: str) -> np.ndarray:
        """Faces (nf, 2) segments in 2D / (nf, 3) triangles in 3D of a named face set."""
        if face_set not in self.mesh.face_sets:
            raise StructureInputError(f"Structure.interface_faces: no face set '{face_set}'; known: "
                                      f"{', '.join(sorted(self.mesh.face_sets)) or 'none'}")
        return self.mesh.face_sets[face_set]

    def positions(self, nodes=None) -> np.ndarray:
        """Current node positions (n, dim) (a copy)."""
        return self.x.copy() if nodes is None else self.x[self._sel(nodes)]

    def velocities(self, nodes=None) -> np.ndarray:
        """Node velocities (n, dim) at the last half step v(n-1/2) (a copy); the velocity
        at t(n) is not known before the next step's forces."""
        V = self.v.reshape(-1, self.ndn)[:, :self.dim]
        return V.copy() if nodes is None else V[self._sel(nodes)]

    def set_external_forces(self, f, nodes=None, moments=None):
        """Set the coupling forces (n, dim) [N] (or for ``nodes`` only; others keep their
        values) used by the next ``advance``; they stay until set again."""
        F = self.f_coupling.reshape(-1, self.ndn)
        f = np.asarray(f, dtype=float)
        idx = slice(None) if nodes is None else self._sel(nodes)
        n = self.n_nodes if nodes is None else idx.size
        if f.shape != (n, self.dim):
            raise StructureInputError(f"Structure.set_external_forces: field 'f' has shape {f.shape}; "
                                      f"allowed: ({n}, {self.dim})")
        if not np.all(np.isfinite(f)):
            k = int(np.argwhere(~np.isfinite(f))[0][0])
            raise StructureInputError(f"Structure.set_external_forces: field 'f' has a non-finite value "
                                      f"{f[k].tolist()} in row {k}; allowed: finite values")
        F[idx, :self.dim] = f
        if moments is not None:
            mo = np.asarray(moments, dtype=float)
            if mo.size != self.n_nodes * (self.ndn - self.dim):
                raise StructureInputError(f"Structure.set_external_forces: field 'moments' has shape {mo.shape}; "
                                          f"allowed: ({self.n_nodes}, {self.ndn - self.dim})")
            if not np.all(np.isfinite(mo)):
                raise StructureInputError("Structure.set_external_forces: field 'moments' has non-finite values; "
                                          "allowed: finite values")
            F[:, self.dim:] = mo.reshape(self.n_nodes, -1)

    # ------------------------------------------------------------------ output
    def displacement(self) -> np.ndarray:
        return self.x - self.X0

    def frame_data(self) -> dict:
        """Deformed mesh for ParaView: points (n, 3), meshio-style cells, point_data
        (displacement, velocity (n, 3)), cell_data {'stress': one array per cell block}.
        Stresses are those of the last internal-force evaluation."""
        pad = lambda a: a if self.dim == 3 else np.column_stack([a, np.zeros(a.shape[0])])
        if self.steps == 0:
            self.internal_forces()
        cells = [g.cell_block() for g in self.groups]
        stress = [g.stress() for g in self.groups]
        return {"points": pad(self.x.copy()), "cells": cells,
                "point_data": {"displacement": pad(self.displacement()), "velocity": pad(self.velocities())},
                "cell_data": {"stress": stress} if cells else None}

    def sample(self) -> dict[str, float]:
        """Energy terms and airbag/rigid-body values of the last step (for gauges)."""
        out = {}
        if getattr(self.energy, "E0", None) is not None:
            t, ke, ie, we, wd, bal, rel = self.energy.last
            out.update(kinetic=ke, internal=ie, external_work=we, damping_work=wd, energy_balance=bal)
        for bag in self.airbags:
            out.update(bag.sample())
        for b in self.rigid_bodies:
            for i, c in enumerate("xyz"[:self.dim]):
                out[f"{b.name}_{c}"] = float(b.x[i])
        return out

    # ------------------------------------------------------------------ restart
    def state(self) -> dict[str, np.ndarray]:
        s = {"x": self.x.copy(), "v": self.v.copy(), "th": self.th.copy(), "R": self.R.copy(),
             "t": np.array([self.t]), "steps": np.array([self.steps]),
             "W": np.array([self.W_ext, self.W_damp]), "first": np.array([self._first]),
             "f_ext_prev": self.f_ext_prev.copy(),
             "f_dmp_prev": self.f_dmp_prev.copy(), "f_react_prev": self.f_react_prev.copy(),
             "du_prev": self.du_prev.copy(), "f_coupling": self.f_coupling.copy(),
             "dt_prev": np.array([getattr(self, "_dt_prev", 0.0)]), "energy": self.energy.state()}
        for i, g in enumerate(self.groups):
            s[f"group{i}_d_prev"] = g.d_prev.copy()
        for i, b in enumerate(self.rigid_bodies):
            for k, v in b.state().items():
                s[f"body{i}_{k}"] = v
            s[f"body{i}_x_prev"] = getattr(b, "_x_prev", b.x).copy()
        for i, bag in enumerate(self.airbags):
            s[f"bag{i}"] = np.array([bag.m, bag.T, bag.V, bag.p, bag.area])
            # the unit-pressure load and node positions of the last refresh (one drift before x):
            # the gas stiffness of the next stable_dt is taken from them
            s[f"bag{i}_unit"] = bag._f_unit.copy()
            s[f"bag{i}_x"] = bag._x_local.copy()
        return s

    def load_state(self, s: dict[str, np.ndarray]):
        """Restore a ``state()`` on the same model, built and finalized as the saved one."""
        if not self.finalized:
            raise StructureInputError("Structure.load_state: call finalize() first (with the safety of the "
                                      "saved run), then load the state")
        # (a state of before 2026-12-25 also holds f_int_prev, which the stiffness damping no
        # longer reads: it takes the elements' own d_prev)
        arrays = ("x", "v", "th", "R", "f_ext_prev", "f_dmp_prev", "f_react_prev", "du_prev", "f_coupling")
        need = arrays + ("t", "steps", "W", "first", "dt_prev") + tuple(f"bag{i}" for i in range(len(self.airbags)))
        missing = [k for k in need if k not in s]
        if missing:
            raise StructureInputError(f"Structure.load_state: the state lacks {', '.join(missing)}; allowed: "
                                      f"a state() of this model")
        for k in arrays:  # a state of another mesh (a broadcast error deep inside before)
            if np.shape(s[k]) != getattr(self, k).shape:
                raise StructureInputError(f"Structure.load_state: field '{k}' has shape {np.shape(s[k])}, this "
                                          f"model's {getattr(self, k).shape}; allowed: a state() of this model")
        self.x[:] = s["x"]
        self.v[:] = s["v"]
        self.th[:] = s["th"]
        self.R[:] = s["R"]
        self.t = float(s["t"][0])
        self.steps = int(s["steps"][0])
        self.W_ext, self.W_damp = map(float, s["W"])
        self._first = bool(s["first"][0])
        for k in ("f_ext_prev", "f_dmp_prev", "f_react_prev", "du_prev", "f_coupling"):
            getattr(self, k)[:] = s[k]
        self._dt_prev = float(s["dt_prev"][0])
        # the local deformation of the last step (stiffness damping); a state without it: the
        # current one (no stiffness damping force on the first step after the restart)
        if any(np.shape(s.get(f"group{i}_d_prev")) != g.d_prev.shape for i, g in enumerate(self.groups)):
            self.internal_forces()
        for i, g in enumerate(self.groups):
            key = f"group{i}_d_prev"
            if key in s and np.shape(s[key]) == g.d_prev.shape:
                g.d_prev[:] = s[key]
            else:
                np.copyto(g.d_prev, g.d)
        if "energy" in s:
            self.energy.load_state(s["energy"])
        for i, b in enumerate(self.rigid_bodies):
            b.load_state({k[len(f"body{i}_"):]: v for k, v in s.items() if k.startswith(f"body{i}_")})
            # CG at the previous step (gravity work); a restart file without it: the current one
            b._x_prev = np.array(s.get(f"body{i}_x_prev", b.x), dtype=float)
        for i, bag in enumerate(self.airbags):
            vals = np.ravel(s[f"bag{i}"]).astype(float)
            bag.m, bag.T, bag.V, bag.p = map(float, vals[:4])
            unit, xl = s.get(f"bag{i}_unit"), s.get(f"bag{i}_x")
            if unit is not None and xl is not None and np.shape(unit) == bag._f_unit.shape \
                    and np.shape(xl) == bag._x_local.shape:
                # the stiffness of the last refresh, as the uninterrupted run's next stable_dt
                # sees it (recomputed at the loaded x it moved the first dt by 1e-11 s)
                bag._f_unit[:] = unit
                bag._x_local[:] = xl
                if vals.size > 4:
                    bag.area = float(vals[4])
            else:  # a state without them: the stiffness at the loaded x (stable_dt)
                bag._unit_load(self._x3())
