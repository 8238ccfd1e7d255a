"""The explicit staggered coupling of the SPH fluid and the FE structure.

One coupling window [t^n, t^n+1] (structure first, conventional serial staggered):

1. the structure reads the nodal contact forces F^n (computed by the fluid at t^n);
2. every side proposes its limit and all agree dt = min(fluid CFL/force limit, contact
   limit (coupling/contact.py), structure stable dt when not sub-cycling, dt_max);
3. the structure advances over dt in k sub-steps of dt / k (sub-cycling), and sends the
   interface positions x^{n+1} and the secant velocities (x^{n+1} - x^n) / dt, i.e. the
   interface moves linearly in time over the window (the fluid samples that motion at
   t^{n+1}, where its forces are evaluated). Within the window the nodal contact force is
   F_a(x, tau) = F_a^n - K_a^n (x_a - x_a^n) + H_a^n tau (zero where it would reverse,
   F_a . F_a^n < 0), tau the time since t^n: K_a^n (the fluid's "Stiffness") is the lumped
   stiffness of node a's contact springs, sum of w m_i omega_c^2 u u^T, and H_a^n = sum of
   w m_i omega_c^2 u (u . v_i) the rate at which its particles, moving on at their
   velocities v_i, change the force: the springs' far ends move with the particles. (With
   the far ends held where the particles were at t^n, a node that moved with its water lost
   the force the water still pushed with: a blob on a free beam lost a third of the impulse
   it gave, the dam-break gate's tip moved 0.6 x as far, the falling ring received 1.8 x the
   fluid's impulse; tests/coupling/test_coupled.py.) Holding
   F^n fixed instead (impulse sub-cycling) is unstable for a light structure (a membrane
   of 1/100 the water's density: its nodes, 1/250 of a particle's mass, ring on the contact
   springs between the fluid's force updates; tests/cases/test_coupled_scenes.py). The
   sub-step includes the contact springs:
       dt / k <= safety 2 / sqrt(omega_s^2 + max_a lambda_max(K_a) / M_a),
   omega_s = 2 safety / (structure stable dt), M_a the node's translational mass; with
   k = 1 the force is F^n exactly;
4. the fluid steps to t^{n+1}; its force hook computes the contact forces at the particle
   positions x_i^{n+1} against the faces at x^{n+1}, adds them to the particle
   accelerations and the reactions to F^{n+1}, which go to the structure.

With k = 1 the particles and the nodes are at the same time level when the forces are
evaluated, and both kick their velocities with the same force impulse: the scheme is the
leap-frog / central-difference scheme of one explicit code (as in the paper's FE code).

Open: with k > 1 the force the structure integrates over the window is still not exactly
the F^n the fluid's particles were kicked with (the particles' own change of speed within the
window, and the face moving under them, are not in it): the blob on a free beam loses 1.5 %
of the impulse it gave at the scene's step, 0.1 % at a quarter of it (strict xfail in
tests/coupling/test_coupled.py); the falling ring of cylinder-drop receives 1.04 x the
fluid's impulse in its first 10 ms. ``subcycle=False`` (every structure step a coupled step)
exchanges the same impulse exactly.
"""
from __future__ import annotations

import math
import time

import numpy as np
from numba import njit

from fluid.integrator import first_outside, max_speed2

from .contact import Contact, ContactConfig
from .contact import StabilityError as ContactStabilityError
from .participant import Participant
from .transport import InMemoryTransport


def fluid_internal_energy(rho: np.ndarray, cfg) -> np.ndarray:
    """Specific internal energy e(rho) = int_rho0^rho p(r) / r^2 dr [J/kg] of the fluid's EOS
    (fluid/eos.py; the p_min cut-off is not applied):
    linear p = p0 + c0^2 (rho - rho0): e = p0 (1/rho0 - 1/rho) + c0^2 (ln(rho/rho0) + rho0/rho - 1);
    Tait p = p0 + B ((rho/rho0)^gamma - 1), B = rho0 c0^2 / gamma:
    e = B ((rho/rho0)^(gamma-1) - 1) / (rho0 (gamma - 1)) + (p0 - B) (1/rho0 - 1/rho)."""
    rho = np.asarray(rho, dtype=float)
    r0, c0, p0 = cfg.rho0, cfg.c0, cfg.p0
    if cfg.eos == "linear":
        return p0 * (1.0 / r0 - 1.0 / rho) + c0 * c0 * (np.log(rho / r0) + r0 / rho - 1.0)
    g = cfg.gamma
    B = r0 * c0 * c0 / g
    return B * ((rho / r0) ** (g - 1.0) - 1.0) / (r0 * (g - 1.0)) + (p0 - B) * (1.0 / r0 - 1.0 / rho)


def interface_masses(s, nodes: np.ndarray) -> np.ndarray:
    """Translational mass [kg] of each interface node for the contact bound: the lumped
    nodal mass; for a rigid body's node the effective mass 1 / (1/m + r^2 / I_min) at its
    distance r from the CG; inf for nodes none of whose translations is free (each fixed or
    prescribed). A node with one free translation (a roller, or only its rotation driven)
    keeps its mass: the contact may push it along that direction. (The structure has no
    interface_masses() of its own; this reads its lumped arrays: free 1, fixed 0,
    prescribed -1.)"""
    ndn, dim = s.ndn, s.dim
    m = s.m_nodal.reshape(-1, ndn)[:, 0].astype(float).copy()
    free = s.free.reshape(-1, ndn)[:, :dim]
    m[~(free > 0).any(axis=1)] = np.inf
    for b in s.rigid_bodies:
        m[b.nodes] = b.point_masses(s.x[b.nodes] - b.x)
    m[m <= 0] = np.inf
    return m[nodes]


@njit(cache=True)
def _fluid_mass_max(m, kind, n) -> float:
    """The largest mass of the fluid rows among the first n (0 if none)."""
    out = 0.0
    for i in range(n):
        if kind[i] == 0 and m[i] > out:
            out = m[i]
    return out


def _check_sides(fluid_solver, structure, contact) -> None:
    """The two solvers and the contact settings agree (ValueError naming the field): a
    structure not finalized, a 3D structure beside a 2D fluid or a contact given as a dict
    failed deep inside with AttributeError or ZeroDivisionError."""
    if not getattr(structure, "finalized", False):
        raise ValueError("Coupled: field 'structure' is not finalized; allowed: a Structure after "
                         "finalize() (its masses and stable step exist only then)")
    fdim = getattr(getattr(fluid_solver, "cfg", None), "dim", None)
    if fdim is not None and fdim != structure.dim:
        raise ValueError(f"Coupled: field 'structure' is {structure.dim}D and the fluid {fdim}D; allowed: "
                         f"both of one dimension")
    if contact is not None and not isinstance(contact, ContactConfig):
        raise ValueError(f"Coupled: field 'contact' = {contact!r}; allowed: None or a ContactConfig "
                         f"(ContactConfig(**settings))")


def _check_inputs(names, two_sided, dt_max) -> None:
    """Coupled's own arguments (ValueError naming the field, its value and the allowed range),
    before any rank exchanges anything (every rank gets the same arguments and stops alike)."""
    if not names or not all(isinstance(nm, str) for nm in names):
        raise ValueError(f"Coupled: field 'face_sets' = {names!r}; allowed: a face set name or a non-empty "
                         f"list of names")
    flags = list(two_sided) if isinstance(two_sided, (list, tuple, np.ndarray)) else [two_sided]
    if not all(isinstance(t, (bool, np.bool_)) for t in flags):
        raise ValueError(f"Coupled: field 'two_sided' = {two_sided!r}; allowed: True, False or one bool per "
                         f"face set")
    if isinstance(two_sided, (list, tuple, np.ndarray)) and len(two_sided) != len(names):
        raise ValueError(f"Coupled: field 'two_sided' = {list(two_sided)!r} ({len(two_sided)} entries for "
                         f"{len(names)} face sets {names!r}); allowed: a bool or one bool per face set")
    try:
        d = float(dt_max)
    except (TypeError, ValueError):
        d = math.nan
    if not d > 0:     # nan too (min() would drop it silently)
        raise ValueError(f"Coupled: field 'dt_max' = {dt_max!r}; allowed: a number > 0 [s] (inf: no cap)")


#: the most structure sub-steps one fluid step may take (StructureSide.solve)
MAX_SUBSTEPS = 10_000
#: windows in a row that need fewer sub-steps before the count comes down (StructureSide.solve)
SUBSTEP_HOLD = 100


class StructureSide:
    """The structure participant's solver: sub-cycled central difference, interface I/O."""

    def __init__(self, s, faces_global: np.ndarray, subcycle: bool = True, linearize: bool = True):
        self.s = s
        self.linearize = linearize
        self.nodes = np.unique(faces_global)
        self.subcycle = subcycle
        self.substeps = 0
        self.fewer = 0      # windows in a row that needed fewer sub-steps than the last
        self.mass = interface_masses(s, self.nodes)
        self.v_secant = self._pad(s.velocities()[self.nodes])
        self.wall = 0.0

    def _pad(self, a):
        out = np.zeros((a.shape[0], 3))
        out[:, :a.shape[1]] = a
        return out

    def positions(self):
        return self._pad(self.s.x[self.nodes])

    def limit(self) -> float:
        return math.inf if self.subcycle else self.s.stable_dt()

    def substep_limit(self, K: np.ndarray | None) -> float:
        """The sub-step bound of the module docstring [s] (inf: no limit)."""
        s = self.s
        sdt = s.stable_dt()
        w2 = (2.0 * s.safety / sdt) ** 2 if math.isfinite(sdt) else 0.0
        if K is not None and K.size:
            d = s.dim
            Kd = K[:, :9].reshape(-1, 3, 3)[:, :d, :d]
            lam = np.linalg.eigvalsh(0.5 * (Kd + Kd.transpose(0, 2, 1)))[:, -1]
            ok = np.isfinite(self.mass) & (lam > 0)
            if ok.any():
                w2 += float(np.max(lam[ok] / self.mass[ok]))
        return s.safety * 2.0 / math.sqrt(w2) if w2 > 0 else math.inf

    def solve(self, dt: float, F: np.ndarray, K: np.ndarray | None = None):
        t0 = time.perf_counter()
        s = self.s
        d = s.dim
        f = np.zeros((s.n_nodes, d))
        F = F[:, :d]
        f[self.nodes] = F
        s.set_external_forces(f)
        x0 = s.x[self.nodes].copy()
        if not self.linearize:
            K = None          # impulse sub-cycling: F^n held over the window
        hmax = self.substep_limit(K) if self.subcycle else math.inf
        k = 1 if not math.isfinite(hmax) else max(1, math.ceil(dt / hmax * (1.0 - 1e-12)))
        if k > MAX_SUBSTEPS:  # a structure far stiffer or lighter than the fluid step can carry:
            # the loop below would run for hours, or (E = 1e300) for ever
            raise ContactStabilityError(
                f"coupling: the structure's stable step {hmax:.3e} s is {dt / hmax:.3g} times shorter than "
                f"the fluid's {dt:.3e} s at t = {s.t:.6g} s; allowed: at most {MAX_SUBSTEPS} sub-steps per "
                f"fluid step (a softer or heavier structure, longer elements, or a smaller fluid dx)")
        # the count rises at once, and comes down only after SUBSTEP_HOLD windows in a row
        # that needed fewer: a fluid step wandering about a multiple of the stable step made
        # the sub-step jump between 1 x and 1/2 x of it from window to window, and the
        # central difference grows under such jumps (a steel beam: |u| 7e23 m within 8,000
        # windows of a step +-2 % about its stable step, 1.9e-6 m with the hold;
        # tests/coupling/test_coupled.py)
        if k < self.substeps:
            self.fewer += 1
            if self.fewer < SUBSTEP_HOLD:
                k = self.substeps
            else:
                self.fewer = 0
        else:
            self.fewer = 0
        h = dt / k
        Kd = K[:, :9].reshape(-1, 3, 3)[:, :d, :d] if K is not None else None
        Hd = K[:, 9:12][:, :d] if K is not None else None
        live = None if Kd is None else np.abs(Kd).reshape(len(Kd), -1).max(axis=1) > 0
        for j in range(k):
            if j > 0 and live is not None and live.any():
                du = s.x[self.nodes[live]] - x0[live]
                fl = F[live] - np.einsum("aij,aj->ai", Kd[live], du) + (j * h) * Hd[live]
                fl[np.einsum("ai,ai->a", fl, F[live]) < 0.0] = 0.0   # no reversal (no adhesion)
                f[self.nodes[live]] = fl
                s.set_external_forces(f)
            s.advance(h)
        self.substeps = k
        self.v_secant = self._pad((s.x[self.nodes] - x0) / dt)
        self.wall += time.perf_counter() - t0
        return self.positions(), self.v_secant


class FluidSide:
    """The fluid participant's solver: the FluidSolver with the contact force hook.

    Three layouts of the fluid ranks: one rank (the whole fluid); decomposed (a
    ParallelSolver: each rank computes the contact of its owned rows, never of its ghost
    rows, so a particle near a face that spans subdomains is counted once); replicated
    (every rank holds every particle and computes the contact of its block of rows; the
    particle accelerations are summed over the ranks). In both multi-rank layouts the nodal
    forces ``f_part``/``k_part`` are this rank's partial sums; ``f_nodes``/``k_nodes`` hold
    the totals after each exchange (Coupled.step), and the contact counters
    (``contact.stats``, ``contact.crossings``) are reduced over the fluid ranks every call, so
    every fluid rank stops together when a particle gets too deep (no hang)."""

    def __init__(self, solver, contact: Contact, transport, n_if: int, x0: np.ndarray, v0: np.ndarray,
                 tie: bool = True):
        self.solver = solver
        self.contact = contact
        self.tr = transport
        self.decomposed = bool(getattr(solver, "distributed", False))
        self.multi = getattr(transport, "n_fluid", 1) > 1
        self.xn = np.ascontiguousarray(x0, dtype=float).copy()
        self.vn = np.ascontiguousarray(v0, dtype=float).copy()
        self.f_part = np.zeros((n_if, 3))
        self.k_part = np.zeros((n_if, 12))
        self.f_nodes = np.zeros((n_if, 3))
        self.k_nodes = np.zeros((n_if, 12))
        self.a_c = np.zeros((solver.P.capacity, 3))
        self.wall_contact = 0.0
        self._crossings_local = 0
        if tie and contact.cfg.tie_dist > 0:
            contact.tie(solver.P, self.xn)
        solver.add_force_hook(self.hook)

    def rows(self, n: int):
        """The local rows this rank computes the contact of: all owned rows (one rank,
        decomposed), or its block of the replicated rows."""
        if self.decomposed or not self.multi:
            return 0, n
        k, r = self.tr.n_fluid, self.tr.fluid_rank
        return (n * r) // k, (n * (r + 1)) // k

    def hook(self, solver) -> None:
        """Force hook (runs after every momentum stage): contact at the new positions."""
        t0 = time.perf_counter()
        P = solver.P
        n = P.n_local
        if self.a_c.shape[0] < P.capacity:
            self.a_c = np.zeros((P.capacity, 3))
        ac = self.a_c[:n]
        ac[:] = 0.0
        self.f_part[:] = 0.0
        self.k_part[:] = 0.0
        dt_cross = solver.dt if solver.steps > 0 or getattr(self, "_stepping", False) else 0.0
        C = self.contact
        if not self.multi:
            C.compute(P, self.xn, self.vn, ac, self.f_part, self.rows(n), dt_cross, k_nodes=self.k_part)
        else:
            total = C.crossings
            C.crossings = self._crossings_local
            C.compute(P, self.xn, self.vn, ac, self.f_part, self.rows(n), dt_cross, check=False,
                      k_nodes=self.k_part)
            new = C.crossings - self._crossings_local
            self._crossings_local = C.crossings
            self._reduce_counters(total, new)
            if not self.decomposed:
                self.tr.fluid_sum(ac)
        P.a[:n] += ac
        self.wall_contact += time.perf_counter() - t0

    def _reduce_counters(self, crossings_before: int, new_local: int) -> None:
        """contact.stats and contact.crossings over every fluid rank (one Allgather, summed
        in rank order); the penetration check of Contact.compute on the global maximum."""
        C = self.contact
        st = C.stats
        vals = [st[0], st[1], st[2], st[3], st[4], float(new_local)]
        two = bool(C.two_sided.any())     # the same faces on every rank: the same vector length
        if two:
            vals.append(float(C.through[0]))
        g = self.tr.fluid_gather(vals)
        st[0], st[2], st[3], st[4] = g[:, 0].sum(), g[:, 2].sum(), g[:, 3].sum(), g[:, 4].sum()
        st[1] = g[:, 1].max()
        C.crossings = int(crossings_before + g[:, 5].sum())
        if two:
            C.through[0] = g[:, 6].max()
        C.check_penetration(st[1], C.through[0] if two else 0.0)

    def set_totals(self, total: np.ndarray | None) -> None:
        """Nodal totals (n_if, 15) of the exchange: Force and Stiffness summed over the ranks."""
        if total is None:
            self.f_nodes[:] = self.f_part
            self.k_nodes[:] = self.k_part
        else:
            self.f_nodes[:] = total[:, :3]
            self.k_nodes[:] = total[:, 3:15]

    def limit(self) -> float:
        """This side's proposal: the fluid's dt and the contact bound (no per-step arrays)."""
        S = self.solver
        P = S.P
        m_max = _fluid_mass_max(P.m, P.kind, P.n_local)
        v = math.sqrt(S._max_v2()) + math.sqrt(max_speed2(self.vn, self.vn.shape[0]))
        return min(S.dt, self.contact.dt_limit(m_max, v))

    def step(self, dt: float, xn, vn) -> None:
        S = self.solver
        j = first_outside(xn, xn.shape[0], S.lo, S.hi)
        if j >= 0:
            # a structure that leaves the water's domain is not held by anything the model has
            # (a gate of E = 1 Pa fell 18.5 m through the tank's floor and the run 'completed';
            # review helper)
            raise ContactStabilityError(
                f"coupling: interface node {j} of the structure at {np.asarray(xn[j]).tolist()} m left the "
                f"fluid's domain [{S.lo.tolist()}, {S.hi.tolist()}] m at t = {S.t:.6g} s; a structure too "
                f"soft or too light for its load (its E, thickness or density) or unsupported")
        self.xn[:] = xn
        self.vn[:] = vn
        self.solver.dt = dt
        self._stepping = True
        self.solver.step()


class Coupled:
    """Fluid and structure coupled through a transport (one process: InMemoryTransport;
    mpiexec: MpiTransport, each rank holding only its side).

    fluid_solver: a FluidSolver (used on fluid ranks); structure: a finalized Structure
    (used on the structure rank); face_sets: names of the structure's wetted face sets;
    two_sided: bool per face set; contact: ContactConfig; subcycle: sub-cycle the structure
    (else the structure's stable dt limits the agreed dt); dt_max: cap of the agreed dt [s];
    linearize: update the contact force within the sub-cycles with the nodes' contact
    stiffness (module docstring; False: hold F^n, unstable for light structures).

    Several fluid ranks (``mpiexec -n N``, N >= 3): with ``decompose`` (default) the serial
    fluid_solver, built alike on every rank, is replaced by its distributed twin over the
    fluid ranks (fluid/parallel.py ParallelSolver; ``parallel`` = its keyword options, e.g.
    method, decomposition); ``self.fluid_solver`` is then that twin. ``decompose=False``
    replicates the whole fluid on every fluid rank (each computes the contact of a block of
    rows); None takes the class default ``Coupled.decompose_default`` (True). Scene code that reads the whole fluid uses :meth:`gathered_fluid`,
    :attr:`n_particles`, :meth:`energies` (global on every fluid rank). Under mpiexec the
    structure moves on the structure rank only (``self.S`` is None elsewhere, and
    ``self.structure`` there stays as built): scene code reads it through
    :meth:`structure_values` (collective over every rank) or :meth:`interface_positions`.
    """

    #: decompose the fluid over several fluid ranks unless a scene says otherwise
    decompose_default = True

    def __init__(self, fluid_solver, structure, face_sets, transport=None, contact: ContactConfig | None = None,
                 two_sided=False, subcycle: bool = True, dt_max: float = math.inf, linearize: bool = True,
                 decompose: bool | None = None, parallel: dict | None = None):
        names = [face_sets] if isinstance(face_sets, str) else list(face_sets)
        _check_inputs(names, two_sided, dt_max)
        _check_sides(fluid_solver, structure, contact)
        self.tr = transport or InMemoryTransport()
        decompose = self.decompose_default if decompose is None else decompose
        tr = self.tr
        ts = list(two_sided) if isinstance(two_sided, (list, tuple, np.ndarray)) else [two_sided] * len(names)
        fg = [structure.interface_faces(nm) for nm in names]
        faces_global = np.concatenate(fg)
        flags = np.concatenate([np.full(len(f), bool(t)) for f, t in zip(fg, ts)])
        self.nodes = np.unique(faces_global)
        self.faces = np.searchsorted(self.nodes, faces_global)
        self.n_if = len(self.nodes)
        self.dim = structure.dim
        self.dt_max = float(dt_max)
        self.structure = structure
        self.fluid_solver = fluid_solver
        self.t = 0.0
        self.steps = 0
        self.wall = {"structure": 0.0, "fluid": 0.0, "contact": 0.0, "exchange": 0.0}
        self.ps = self.pf = None
        self.S = self.F = None
        x0 = np.zeros((self.n_if, 3))
        x0[:, :self.dim] = structure.x[self.nodes]
        if tr.is_structure:
            self.S = StructureSide(structure, faces_global, subcycle, linearize)
            self.ps = Participant("Structure", tr, self.n_if)
            self.ps.write_data("Position", self.S.positions())
            self.ps.write_data("Velocity", self.S.v_secant)
            self.ps.write_limit(min(self.S.limit(), self.dt_max))
            self.ps.initialize(self.S.mass)
        if tr.is_fluid:
            self.pf = Participant("Fluid", tr, self.n_if)
            self.pf.initialize()
            cfg = fluid_solver.cfg
            self.contact = Contact(self.faces, self.dim, cfg.dx, cfg.h, cfg.c0, contact, flags,
                                   self.pf.initial_data("Mass"))
            xn0 = self.pf.initial_data("Position")
            # faces oriented away from their water push it through (Contact.check_orientation);
            # on every fluid rank alike (a replicated or not yet decomposed fluid: all rows)
            self.contact.check_orientation(fluid_solver.P, xn0, f"faces of {names!r}",
                                           tr.fluid_gather if getattr(fluid_solver, "distributed", False) else None)
            if self.contact.cfg.tie_dist > 0:   # ties by gid, made on the whole fluid
                self.contact.tie(fluid_solver.P, xn0)
            if decompose and tr.n_fluid > 1 and not getattr(fluid_solver, "distributed", False):
                from fluid.parallel import ParallelSolver
                fluid_solver = ParallelSolver.from_serial(fluid_solver, tr.fluid_comm, **(parallel or {}))
                self.fluid_solver = fluid_solver
            self.F = FluidSide(fluid_solver, self.contact, tr, self.n_if, xn0,
                               self.pf.initial_data("Velocity"), tie=False)
            self.pf.write_data("Force", self.F.f_part)
            self.pf.write_data("Stiffness", self.F.k_part)
            self.F.set_totals(self.pf.initial_forces())
        else:
            self.contact = None
        if tr.is_structure:
            self.ps.initial_forces()
        self.dt = self._estimate_dt()

    def _estimate_dt(self) -> float:
        """The next window's step as both sides will agree it: on a fluid rank without the
        structure, with the limit the structure sent (the progress line and the runner read
        it)."""
        d = math.inf
        if self.F is not None:
            d = min(d, self.F.limit())
        if self.S is not None:
            d = min(d, self.S.limit())
        elif self.pf is not None:
            d = min(d, self.pf.partner_limit())
        return min(d, self.dt_max)

    def step(self) -> None:
        """One coupling window (module docstring, steps 1-4)."""
        t0 = time.perf_counter()
        F_in = None
        if self.ps is not None:
            F_in = self.ps.read_data("Force").copy()
            K_in = self.ps.read_data("Stiffness").copy()
            self.ps.propose_time_step(min(self.S.limit(), self.dt_max))
        if self.pf is not None:
            self.pf.propose_time_step(min(self.F.limit(), self.dt_max))
        if self.ps is not None and self.ps.partner_failed:
            raise ContactStabilityError("coupling: the fluid ranks stopped (their message is in the summary "
                                        "and on their stderr); the structure stops with them")
        dt = (self.ps or self.pf).get_max_time_step_size()
        if not (dt > 0 and math.isfinite(dt)):
            raise RuntimeError(f"coupling: agreed time step {dt!r} s is not finite and positive "
                               f"(no fluid, structure or contact limit); set dt_max")
        t1 = time.perf_counter()
        if self.S is not None:
            try:
                x, v = self.S.solve(dt, F_in, K_in)
            except Exception as exc:
                self._stop_together(exc, self.ps, dt)
                raise
            self.ps.write_data("Position", x)
            self.ps.write_data("Velocity", v)
            self.ps.write_limit(min(self.S.limit(), self.dt_max))
            t2 = time.perf_counter()
            self.ps.advance(dt)
            if self.F is None:
                # the structure on its own rank takes this window's forces now, not at the
                # start of the next window: every rank leaves step() with the window's
                # exchanges done, so a collective between two windows (structure_values, the
                # runner's) matches on every rank, and a fluid failure in this window stops
                # the structure in this window
                self.ps.read_data("Force")
                if self.ps.partner_failed:
                    raise ContactStabilityError("coupling: the fluid ranks stopped (their message is in the "
                                                "summary and on their stderr); the structure stops with them")
            t3 = time.perf_counter()
            self.wall["structure"] += t2 - t1
            self.wall["exchange"] += t3 - t2
            t1 = t3
        if self.F is not None:
            xn = self.pf.read_data("Position")
            vn = self.pf.read_data("Velocity")
            if self.pf.partner_failed:
                raise ContactStabilityError("coupling: the structure rank stopped (its message is on its "
                                            "stderr); the fluid stops with it")
            t2 = time.perf_counter()
            c0 = self.F.wall_contact
            try:
                self.F.step(dt, xn, vn)
            except Exception as exc:
                self._stop_together(exc, self.pf, dt)
                raise
            self.pf.write_data("Force", self.F.f_part)
            self.pf.write_data("Stiffness", self.F.k_part)
            t3 = time.perf_counter()
            self.F.set_totals(self.pf.advance(dt))
            t4 = time.perf_counter()
            dc = self.F.wall_contact - c0
            self.wall["exchange"] += (t2 - t1) + (t4 - t3)
            self.wall["contact"] += dc
            self.wall["fluid"] += (t3 - t2) - dc
        self.wall["exchange"] += t1 - t0 if self.S is None else 0.0
        self.t += dt
        self.steps += 1
        self.last_dt = dt  # the window's agreed step (a caller's time weights)
        self.dt = self._estimate_dt()

    @staticmethod
    def _stop_together(exc, participant, dt) -> None:
        """A StabilityError on this side: send the failure flag with the message the partner
        waits for, so it stops too instead of waiting (other errors abort every rank)."""
        if type(exc).__name__ == "StabilityError" and participant.tr.ranks > 1:
            participant.signal_failure()
            participant.advance(dt)

    # -- restart ----------------------------------------------------------------------------
    #: (owner, attribute) pairs of the coupling's own state between two windows, besides the
    #: fluid's and the structure's: the mailboxes, the interface motion and forces the sides
    #: hold, the contact counters (one process only)
    _STATE = (("", "t"), ("", "steps"), ("", "dt"),
              ("tr", "_motion"), ("tr", "_forces"), ("tr", "_agreed"),
              ("ps", "_motion"), ("ps", "_force"), ("ps", "_force_in"), ("ps", "_fresh_motion"),
              ("ps", "_fresh_force"), ("ps", "windows"),
              ("pf", "_motion"), ("pf", "_force"), ("pf", "_force_in"), ("pf", "_fresh_motion"),
              ("pf", "_fresh_force"), ("pf", "windows"),
              ("S", "v_secant"), ("S", "substeps"), ("S", "fewer"),
              ("F", "xn"), ("F", "vn"), ("F", "f_part"), ("F", "k_part"), ("F", "f_nodes"),
              ("F", "k_nodes"), ("F", "_crossings_local"), ("F", "_stepping"),
              ("contact", "stats"), ("contact", "crossings"))

    def state(self) -> dict[str, np.ndarray]:
        """The full state of a one-process coupled run between two windows: the fluid's
        (FluidSolver.state, 'f_' keys), the structure's ('s_') and the coupling's ('c_')."""
        if self.tr.ranks > 1:
            raise NotImplementedError("restart of a coupled run under mpiexec is not implemented")
        st = {"f_" + k: v for k, v in self.fluid_solver.state().items()}
        st.update({"s_" + k: v for k, v in self.structure.state().items()})
        for owner, name in self._STATE:
            obj = getattr(self, owner) if owner else self
            if hasattr(obj, name):
                st[f"c_{owner}.{name}"] = np.array(getattr(obj, name), copy=True)
        return st

    def load_state(self, st: dict[str, np.ndarray]) -> None:
        if self.tr.ranks > 1:
            raise NotImplementedError("restart of a coupled run under mpiexec is not implemented")
        self.fluid_solver.load_state({k[2:]: v for k, v in st.items() if k.startswith("f_")})
        self.structure.load_state({k[2:]: v for k, v in st.items() if k.startswith("s_")})
        for owner, name in self._STATE:
            key = f"c_{owner}.{name}"
            if key not in st:
                continue
            obj = getattr(self, owner) if owner else self
            cur, a = getattr(obj, name, None), np.asarray(st[key])
            if isinstance(cur, np.ndarray) and cur.shape == a.shape:
                cur[...] = a
            elif isinstance(cur, np.ndarray) and cur.ndim == a.ndim and cur.ndim > 0:
                # an older layout (the contact message grew from 12 to 15 columns, 2026-12-25)
                raise ValueError(f"coupling state {key!r} has shape {a.shape}, this code's {cur.shape}: "
                                 f"a restart file of an older version")
            elif a.dtype == np.bool_:
                setattr(obj, name, bool(a))
            elif np.issubdtype(a.dtype, np.integer):
                setattr(obj, name, int(a))
            elif a.ndim == 0:
                setattr(obj, name, float(a))
            else:
                setattr(obj, name, a.copy())

    def finalize(self) -> None:
        """End of the run on every rank (after the last step): closes both participants."""
        for part in (self.ps, self.pf):
            if part is not None:
                part.finalize()

    # -- monitors -------------------------------------------------------------------------
    @property
    def n_particles(self) -> int:
        """Fluid particles over every fluid rank (collective over them; 0 on the structure rank)."""
        if self.F is None:
            return 0
        return int(self.fluid_solver.n_particles)

    def gathered_fluid(self):
        """Every fluid particle in one serial Particles object on the first fluid rank (global-id
        order when decomposed; the solver's own P on one rank or replicated), None on the other
        ranks. Collective over the fluid ranks."""
        if self.F is None:
            return None
        S = self.fluid_solver
        if getattr(S, "distributed", False):
            return S.gathered_particles()
        return S.P if self.tr.fluid_rank == 0 else None

    def interface_positions(self) -> np.ndarray:
        """Interface node positions (n_if, 3) as the fluid last saw them (x^{n+1})."""
        if self.F is not None:
            return self.F.xn
        return self.S.positions()

    def coupling_share(self) -> float:
        w = self.wall
        tot = sum(w.values())
        return (w["contact"] + w["exchange"]) / tot if tot > 0 else 0.0

    def energies(self, structure: dict | None = None) -> dict:
        """Mechanical energies [J] (per unit width in 2D) of this process's sides (the fluid's
        over every fluid rank, collective over them when decomposed):
        fluid kinetic sum m v^2 / 2, gravity sum m g y (y: the 'up' axis), internal sum m e(rho)
        with e = int_rho0^rho p / rho'^2 drho' of the EOS (fluid_internal_energy); structure
        kinetic and strain energy of its last step (structure energy account) and gravity
        (Structure.gravity_energy: nodes and rigid bodies as the gravity is applied). 'total' sums them; the contact springs' energy is
        not in it (it is held only while particles are inside the contact layer).
        ``structure``: on a process without the structure (a fluid rank under mpiexec), the
        structure's part as the structure rank computed it (structure_values()["energies"]),
        so that every side is in the result as in one process."""
        out = {}
        if self.F is not None:
            S = self.fluid_solver
            P, cfg = S.P, S.cfg
            n = P.n_local
            f = P.kind[:n] == 0
            m, v, rho = P.m[:n][f], P.v[:n][f], P.rho[:n][f]
            e = [float(0.5 * np.sum(m * np.einsum("ij,ij->i", v, v))),
                 float(cfg.g * np.sum(m * P.x[:n][f][:, cfg.up])),
                 float(np.sum(m * fluid_internal_energy(rho, cfg)))]
            if self.F.decomposed:   # partial sums of the owned rows (collective)
                e = self.tr.fluid_gather(e).sum(axis=0).tolist()
            out["fluid_kinetic"], out["fluid_gravity"], out["fluid_internal"] = e
        if self.S is not None:
            out.update(self.structure_energies())
        elif structure is not None:
            out.update({k: float(structure[k]) for k in ("structure_kinetic", "structure_internal",
                                                         "structure_gravity")})
        out["total"] = float(sum(out.values()))
        return out

    def structure_energies(self) -> dict:
        """The structure's kinetic and strain energy of its last step and its gravity energy
        [J] (energies()); {} on a process without the structure."""
        if self.S is None:
            return {}
        s = self.structure
        ke = ie = 0.0
        if getattr(s.energy, "E0", None) is not None:
            _, ke, ie = s.energy.last[:3]
        return {"structure_kinetic": float(ke), "structure_internal": float(ie),
                "structure_gravity": s.gravity_energy()}

    def structure_values(self, extra=None) -> dict:
        """What the structure knows now, on every rank (collective over every rank under
        mpiexec, between two windows: the structure rank sends, coupling/transport.py
        from_structure): 'energies' (structure_energies), 'substeps' (of the last window) and
        the scene's own values ``extra(self)`` (a dict of floats, evaluated on the structure
        rank only, where ``self.structure`` is the one that moves; on the fluid ranks it is
        the structure as built)."""
        vals = None
        if self.S is not None:
            vals = {"energies": self.structure_energies(), "substeps": int(self.S.substeps)}
            if extra is not None:
                vals.update({k: float(v) for k, v in extra(self).items()})
        return self.tr.from_structure(vals)

    def net_force_error(self) -> float:
        """|sum of particle contact forces + sum of nodal reactions| / sum |F| of the last
        contact evaluation, over every fluid rank (collective over them when decomposed):
        conservation at the interface."""
        if self.F is None:
            return 0.0
        P = self.fluid_solver.P
        n = P.n_local
        fp = (P.m[:n, None] * self.F.a_c[:n]).sum(axis=0)
        if self.F.decomposed:
            fp = self.tr.fluid_gather(fp).sum(axis=0)
        fn = self.F.f_nodes.sum(axis=0)   # the totals of the last exchange
        scale = max(float(self.contact.stats[3]), 1e-300)
        return float(np.abs(fp + fn).max() / scale)
