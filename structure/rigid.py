"""Rigid bodies: 6 DOF in 3D (position, unit quaternion, velocity, body-frame angular
velocity), 3 DOF in 2D (position, angle, velocity, angular velocity).

Time integration (leap-frog splitting, the same pattern as the central difference of the
nodes): with the force F and torque tau about the centre of gravity at t(n),

1. kick:   v(n+1/2) = v(n-1/2) + dt F / m;   L(n+1/2) = L(n-1/2) + dt tau   (L spatial)
2. drift:  x(n+1) = x(n) + dt v(n+1/2);  orientation: the free rigid-body rotation over dt
           with L fixed, integrated by the symmetric splitting of the kinetic energy
           T = sum pi_k^2 / (2 I_k) into rotations about the principal axes (Dullweber,
           Leimkuhler & McLachlan 1997, J. Chem. Phys. 107, "Symplectic splitting methods for
           rigid body molecular dynamics": R1(h/2) R2(h/2) R3(h) R2(h/2) R1(h/2)), composed to
           4th order (Yoshida 1990, Phys. Lett. A 150) and sub-stepped so that |omega| h <= a
           small angle. Each sub-rotation is exact, keeps the quaternion unit and the spatial
           angular momentum exactly; the energy error is bounded (symplectic) and O((omega h)^4).

Mass-proportional damping alpha (if any) is applied time-centred, as for the nodes: force
-alpha m (v(n-1/2) + v(n+1/2)) / 2, torque -alpha (L(n-1/2) + L(n+1/2)) / 2; its power at
t(n), P = -alpha (m |v_m|^2 + L_m . omega(L_m)), is ``p_damp`` (the structure integrates it
into the dissipated work by the trapezoidal rule).
"""
from __future__ import annotations

import numpy as np
from numba import njit

from .sections import StabilityError

_Y1 = 1.0 / (2.0 - 2.0 ** (1.0 / 3.0))
_Y0 = -(2.0 ** (1.0 / 3.0)) * _Y1


@njit(cache=True)
def quat_to_matrix(q, Q):
    """Rotation matrix of the unit quaternion q = (w, x, y, z) (body -> space)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    Q[0, 0] = 1 - 2 * (y * y + z * z)
    Q[0, 1] = 2 * (x * y - z * w)
    Q[0, 2] = 2 * (x * z + y * w)
    Q[1, 0] = 2 * (x * y + z * w)
    Q[1, 1] = 1 - 2 * (x * x + z * z)
    Q[1, 2] = 2 * (y * z - x * w)
    Q[2, 0] = 2 * (x * z - y * w)
    Q[2, 1] = 2 * (y * z + x * w)
    Q[2, 2] = 1 - 2 * (x * x + y * y)


@njit(cache=True)
def _axis_rotation(q, pi, Ib, k, h):
    """Exact flow of T_k = pi_k^2 / (2 I_k) over h: body rotates about body axis k by
    phi = h pi_k / I_k: q <- q (cos phi/2, sin phi/2 e_k), pi <- R_k(-phi) pi."""
    phi = h * pi[k] / Ib[k]
    c = np.cos(0.5 * phi)
    s = np.sin(0.5 * phi)
    w, x, y, z = q[0], q[1], q[2], q[3]
    if k == 0:
        q[0] = w * c - x * s
        q[1] = x * c + w * s
        q[2] = y * c + z * s
        q[3] = z * c - y * s
        i, j = 1, 2
    elif k == 1:
        q[0] = w * c - y * s
        q[1] = x * c - z * s
        q[2] = y * c + w * s
        q[3] = z * c + x * s
        i, j = 2, 0
    else:
        q[0] = w * c - z * s
        q[1] = x * c + y * s
        q[2] = y * c - x * s
        q[3] = z * c + w * s
        i, j = 0, 1
    cp = np.cos(phi)
    sp = np.sin(phi)
    a = pi[i]
    b = pi[j]
    pi[i] = cp * a + sp * b
    pi[j] = -sp * a + cp * b


@njit(cache=True)
def _dlm(q, pi, Ib, h):
    _axis_rotation(q, pi, Ib, 0, 0.5 * h)
    _axis_rotation(q, pi, Ib, 1, 0.5 * h)
    _axis_rotation(q, pi, Ib, 2, h)
    _axis_rotation(q, pi, Ib, 1, 0.5 * h)
    _axis_rotation(q, pi, Ib, 0, 0.5 * h)


#: sub-steps of one free rotation beyond which the body is taken to have blown up
MAX_SUBSTEPS = 10000


@njit(cache=True)
def free_rotation(q, L, Ib, dt, max_angle):
    """Advance the unit quaternion q over dt for the free rigid body with spatial angular
    momentum L and principal moments Ib. Returns the number of sub-steps used, or -1 (q left
    as it is) when more than MAX_SUBSTEPS would be needed: a body spinning that fast has
    blown up, and the sub-step loop would not end in useful time."""
    Q = np.empty((3, 3))
    quat_to_matrix(q, Q)
    pi = np.empty(3)
    for k in range(3):
        pi[k] = Q[0, k] * L[0] + Q[1, k] * L[1] + Q[2, k] * L[2]
    wmax = 0.0
    for k in range(3):
        wk = abs(pi[k] / Ib[k])
        if wk > wmax:
            wmax = wk
    wnorm = np.sqrt((pi[0] / Ib[0]) ** 2 + (pi[1] / Ib[1]) ** 2 + (pi[2] / Ib[2]) ** 2)
    turns = wnorm * dt / max_angle
    if not turns <= MAX_SUBSTEPS:  # NaN too
        return -1
    nsub = int(np.ceil(turns))
    if nsub < 1:
        nsub = 1
    h = dt / nsub
    for s in range(nsub):
        _dlm(q, pi, Ib, _Y1 * h)
        _dlm(q, pi, Ib, _Y0 * h)
        _dlm(q, pi, Ib, _Y1 * h)
    nq = np.sqrt(q[0] ** 2 + q[1] ** 2 + q[2] ** 2 + q[3] ** 2)
    for k in range(4):
        q[k] /= nq
    return nsub


def quat_from_matrix(Q: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a rotation matrix (Shepperd's method)."""
    tr = np.trace(Q)
    if tr > 0:
        s = 2.0 * np.sqrt(tr + 1.0)
        q = np.array([0.25 * s, (Q[2, 1] - Q[1, 2]) / s, (Q[0, 2] - Q[2, 0]) / s, (Q[1, 0] - Q[0, 1]) / s])
    else:
        i = int(np.argmax(np.diag(Q)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + Q[i, i] - Q[j, j] - Q[k, k])
        q = np.empty(4)
        q[0] = (Q[k, j] - Q[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (Q[j, i] + Q[i, j]) / s
        q[1 + k] = (Q[k, i] + Q[i, k]) / s
    return q / np.linalg.norm(q)


class RigidBody:
    """A rigid body: state, mass properties and the leap-frog update (module docstring).

    3D state: ``x`` (3) centre of gravity, ``v`` (3), ``q`` (4) unit quaternion (principal
    body axes -> space), ``L`` (3) spatial angular momentum (at half steps);
    ``omega_body`` = I^-1 Q^T L. 2D: ``x`` (2), ``v`` (2), ``angle``, ``omega`` (scalar).
    ``nodes`` are the structure nodes carried by the body (their positions follow it).
    """

    def __init__(self, dim: int, mass: float, inertia, x, v=None, omega=None, nodes=None,
                 max_angle: float = 0.02, name: str = "body"):
        from .sections import StructureInputError, check_range
        self.dim = dim
        self.name = name
        self.mass = check_range(f"RigidBody '{name}'", "mass", mass, 0.0, None, lo_open=True)
        self.max_angle = check_range(f"RigidBody '{name}'", "max_angle", max_angle, 0.0, 0.5, lo_open=True)
        own = f"RigidBody '{name}'"

        def vec(field, value, n):
            a = np.array(value, dtype=float).ravel()
            if a.size != n:
                raise StructureInputError(f"{own}: field '{field}' has {a.size} components; allowed: {n}")
            if not np.all(np.isfinite(a)):
                raise StructureInputError(f"{own}: field '{field}' = {a.tolist()}; allowed: finite values")
            return a

        self.x = vec("x", x, dim)
        self.v = np.zeros(dim) if v is None else vec("velocity", v, dim)
        if omega is not None:
            omega = vec("omega", omega, 3 if dim == 3 else 1)
        if not np.all(np.isfinite(np.asarray(inertia, dtype=float))):
            raise StructureInputError(f"{own}: field 'inertia' = {np.asarray(inertia).tolist()} has non-finite "
                                      f"entries; allowed: finite, positive definite")
        self.nodes = np.zeros(0, dtype=np.int64) if nodes is None else np.asarray(nodes, dtype=np.int64)
        self.alpha = 0.0  # mass-proportional damping [1/s], set by the structure's windows
        self.p_damp = 0.0  # power of the damping force and torque at the last kick [W] (<= 0)
        if dim == 3:
            I = np.array(inertia, dtype=float)
            if I.shape == (3,):
                I = np.diag(I)
            if I.shape != (3, 3) or not np.allclose(I, I.T, rtol=1e-12, atol=1e-12 * np.abs(I).max()):
                raise StructureInputError(f"RigidBody '{name}': field 'inertia' must be a symmetric 3x3 "
                                          f"tensor or 3 principal moments, got shape {I.shape}")
            Ib, P = np.linalg.eigh(I)
            if Ib.min() <= 0.0:
                raise StructureInputError(f"RigidBody '{name}': field 'inertia' has principal moments "
                                          f"{Ib.tolist()}; allowed: all > 0")
            if np.linalg.det(P) < 0:
                P[:, 2] *= -1.0
            self.Ib = Ib
            self.q = quat_from_matrix(P)
            self.q0 = self.q.copy()
            w = np.zeros(3) if omega is None else np.array(omega, dtype=float).reshape(3)
            self.L = P @ (Ib * (P.T @ w))  # omega given in space axes at t = 0
            self.torque = np.zeros(3)
        else:
            if np.size(inertia) != 1:  # the first of several values was taken without a word
                raise StructureInputError(f"RigidBody '{name}': field 'inertia' = {np.asarray(inertia).tolist()}; "
                                          f"allowed in 2D: one moment about the out-of-plane axis [kg m^2]")
            self.Ib = check_range(f"RigidBody '{name}'", "inertia", float(np.ravel(inertia)[0]), 0.0, None,
                                  lo_open=True)
            self.angle = 0.0
            self.omega = 0.0 if omega is None else float(omega[0])
            self.torque = 0.0
        self.force = np.zeros(dim)
        self._Q = np.empty((3, 3))

    # --- kinematics
    def rotation(self) -> np.ndarray:
        """Rotation (dim x dim) from the initial to the current orientation."""
        if self.dim == 3:
            Q = np.empty((3, 3))
            Q0 = np.empty((3, 3))
            quat_to_matrix(self.q, Q)
            quat_to_matrix(self.q0, Q0)
            return Q @ Q0.T
        c, s = np.cos(self.angle), np.sin(self.angle)
        return np.array([[c, -s], [s, c]])

    @property
    def I_min(self) -> float:
        """The least principal moment of inertia [kg m^2] (2D: the one)."""
        return float(np.min(np.atleast_1d(self.Ib)))

    def point_masses(self, r: np.ndarray) -> np.ndarray:
        """The translational mass the body shows at points r from its CG (n, dim):
        1 / (1/m + |r|^2 / I_min), a bound for any direction of a force there (what a contact
        spring or an element attached at a body node acts on)."""
        return 1.0 / (1.0 / self.mass + (np.asarray(r) ** 2).sum(axis=1) / self.I_min)

    @property
    def omega_space(self):
        if self.dim == 2:
            return self.omega
        quat_to_matrix(self.q, self._Q)
        Q = self._Q
        return Q @ ((Q.T @ self.L) / self.Ib)

    @property
    def omega_body(self) -> np.ndarray:
        """Angular velocity in the principal body axes, I^-1 Q^T L."""
        quat_to_matrix(self.q, self._Q)
        return (self._Q.T @ self.L) / self.Ib

    def angular_momentum(self):
        if self.dim == 2:
            return self.Ib * self.omega
        quat_to_matrix(self.q, self._Q)
        return self._Q @ (self.Ib * self.omega_body)

    def kinetic_energy(self) -> float:
        """m v.v / 2 + L . omega / 2 (at the stored half-step velocities)."""
        if self.dim == 2:
            return 0.5 * self.mass * self.v @ self.v + 0.5 * self.Ib * self.omega ** 2
        wb = self.omega_body
        return 0.5 * self.mass * self.v @ self.v + 0.5 * float(wb @ (self.Ib * wb))

    def kinetic_energy_step(self, first: bool, wb: float = 0.5) -> float:
        """Central-difference kinetic energy at t(n) after a kick: m v(n-1/2).v(n+1/2)/2 +
        L(n-1/2).omega(n+1/2)/2 (first step: the values at t = 0). After a change of step
        size (wb = dt(n-1) / (dt(n-1) + dt(n)) != 1/2) the velocities are interpolated to
        t(n) as in ``kernels.energy_step``: with vb = (1 - wb) v- + wb v+, dv = (v+ - v-)/2,
        m (vb.vb - dv.dv) / 2 and the same with L and omega(L)."""
        if not first and wb != 0.5:
            vb = (1.0 - wb) * self._v_old + wb * self.v
            dv = 0.5 * (self.v - self._v_old)
            ke = 0.5 * self.mass * float(vb @ vb - dv @ dv)
            if self.dim == 2:
                Lb = (1.0 - wb) * self._L_old + wb * self.Ib * self.omega
                dL = 0.5 * (self.Ib * self.omega - self._L_old)
                return ke + 0.5 * (Lb * Lb - dL * dL) / self.Ib
            quat_to_matrix(self.q, self._Q)
            Lb = self._Q.T @ ((1.0 - wb) * self._L_old + wb * self.L)
            dL = self._Q.T @ (0.5 * (self.L - self._L_old))
            return ke + 0.5 * float(Lb @ (Lb / self.Ib) - dL @ (dL / self.Ib))
        if first:
            v, L0 = self._v_old, self._L_old
            if self.dim == 2:
                return 0.5 * self.mass * v @ v + 0.5 * L0 ** 2 / self.Ib
            quat_to_matrix(self.q, self._Q)
            pb = self._Q.T @ L0
            return 0.5 * self.mass * v @ v + 0.5 * float(pb @ (pb / self.Ib))
        if self.dim == 2:
            return 0.5 * self.mass * self._v_old @ self.v + 0.5 * self._L_old * self.omega
        return 0.5 * self.mass * self._v_old @ self.v + 0.5 * float(self._L_old @ self.omega_space)

    # --- integration
    def kick(self, dt: float, F, tau):
        """Step 1: velocities to n+1/2 from force F and torque tau about the CG."""
        c1 = 1.0 - 0.5 * self.alpha * dt
        c2 = 1.0 / (1.0 + 0.5 * self.alpha * dt)
        self._v_old = self.v.copy()
        self._L_old = self.angular_momentum()
        self.force = np.asarray(F, dtype=float)
        self.torque = tau
        self.v = (c1 * self.v + dt * self.force / self.mass) * c2
        if self.dim == 3:
            self.L = (c1 * self.L + dt * np.asarray(tau, dtype=float)) * c2
        else:
            self.omega = (c1 * self.omega + dt * float(tau) / self.Ib) * c2
        if self.alpha > 0.0:  # power of the time-centred damping force and torque at t(n)
            vm = 0.5 * (self._v_old + self.v)
            if self.dim == 3:
                quat_to_matrix(self.q, self._Q)
                pb = self._Q.T @ (0.5 * (self._L_old + self.L))
                rot = float(pb @ (pb / self.Ib))
            else:
                Lm = 0.5 * (self._L_old + self.Ib * self.omega)
                rot = Lm * Lm / self.Ib
            self.p_damp = -self.alpha * (self.mass * float(vm @ vm) + rot)
        else:
            self.p_damp = 0.0

    def drift(self, dt: float):
        """Step 2: position and orientation to n+1."""
        self.x = self.x + dt * self.v
        if self.dim == 3:
            if free_rotation(self.q, self.L, self.Ib, dt, self.max_angle) < 0:
                raise StabilityError(
                    f"rigid body '{self.name}': angular momentum {np.array2string(self.L, precision=4)} "
                    f"turns it more than {MAX_SUBSTEPS} x max_angle = {MAX_SUBSTEPS * self.max_angle:g} rad "
                    f"in one step of {dt:.3e} s (or is not finite): the motion has blown up; reduce the "
                    f"step or check the loads on the body")
        else:
            self.angle += dt * self.omega

    def step(self, dt: float, F=None, tau=None):
        """Kick and drift (a free body alone: used by tests)."""
        F = np.zeros(self.dim) if F is None else F
        tau = (np.zeros(3) if self.dim == 3 else 0.0) if tau is None else tau
        self.kick(dt, F, tau)
        self.drift(dt)

    def state(self) -> dict:
        if self.dim == 3:
            s = {"x": self.x.copy(), "v": self.v.copy(), "q": self.q.copy(), "L": self.L.copy()}
        else:
            s = {"x": self.x.copy(), "v": self.v.copy(), "angle": np.array([self.angle]),
                 "omega": np.array([self.omega])}
        s["p_damp"] = np.array([self.p_damp])
        return s

    def load_state(self, s: dict):
        self.x = s["x"].copy()
        self.v = s["v"].copy()
        self.p_damp = float(s["p_damp"][0]) if "p_damp" in s else 0.0
        if self.dim == 3:
            self.q = s["q"].copy()
            self.L = s["L"].copy()
        else:
            self.angle = float(s["angle"][0])
            self.omega = float(s["omega"][0])
