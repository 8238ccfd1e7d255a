"""Control-volume airbag: one uniform pressure in a closed membrane surface.

Gas model (uniform pressure and temperature, e.g. Wang & Nefske 1988, "A new CAL3D airbag
inflation model", SAE 880654; here with a prescribed mass flow):

- ideal gas  p V = m R T                      (R specific gas constant [J/(kg K)])
- mass       dm/dt = mdot_in(t) - mdot_leak,   mdot_leak = rho_gas k A (p - p_amb)+
             (fabric porosity: Darcy outflow velocity k (p - p_amb) [m/s], k in m/(s Pa),
             through the bag area A; rho_gas = m / V)
- temperature: ``isothermal`` (T fixed) or ``adiabatic``: the gas energy equation
             d(m cv T)/dt = mdot_in cp T_in - mdot_leak cp T - p dV/dt,
             split: the volume change exactly isentropic, T V^(gamma - 1) constant, when the
             load is computed (the pressure that acts is that of the volume it acts at: taken
             with the temperature of the step before, the gas stiffened one step late and fed
             energy into a breathing bag, +5.2e3 J where it held 15 J; review helper), the
             mass flows over the step after it
- volume     V = sum_faces x0 . (x1 x x2) / 6 (divergence theorem, outward faces)
- load       (p - p_amb) n dA on each face, a third to each node.
- stiffness  dF_i/dx_j = gamma_eff (p / V) a_i a_j^T with a_i = dV/dx_i (the unit-pressure
             nodal forces; gamma_eff = gamma adiabatic, 1 isothermal): rank one, so its largest
             mass-scaled eigenvalue is gamma_eff (p / V) sum_i |a_i|^2 / m_i, which
             :meth:`Airbag.omega2` gives to the stable step (the follower part, (p - p_amb)
             da_i/dx_j, is left out).

Outputs each step: pressure, volume, gas mass, temperature.
"""
from __future__ import annotations

import math
from typing import Callable

import numpy as np

from . import kernels
from .sections import StructureInputError, check_range


class Airbag:
    """A chamber: faces (nf, 3) of a closed, outward-oriented triangle surface."""

    def __init__(self, faces, R_gas: float = 287.0, T: float = 293.15, p_ambient: float = 101325.0,
                 mass_flow: Callable[[float], float] | None = None, porosity: float = 0.0,
                 mode: str = "isothermal", gamma: float = 1.4, T_inflow: float | None = None,
                 m0: float | None = None, name: str = "airbag"):
        own = f"Airbag '{name}'"
        self.name = name
        self.faces = np.ascontiguousarray(faces, dtype=np.int64)
        if self.faces.ndim != 2 or self.faces.shape[1] != 3 or self.faces.shape[0] < 4:
            raise StructureInputError(f"{own}: field 'faces' has shape {self.faces.shape}; allowed: (nf >= 4, 3)")
        # a bag's volume is the divergence sum over its faces: it is the enclosed volume only if
        # the surface is closed (every edge on two faces); an open one's depends on the origin
        directed = self.faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
        e = np.sort(directed, axis=1)
        _, counts = np.unique(e, axis=0, return_counts=True)
        if (counts != 2).any():
            raise StructureInputError(f"{own}: field 'faces' is not a closed surface ({int((counts == 1).sum())} "
                                      f"edge(s) on one face only, {int((counts > 2).sum())} on more than two); "
                                      f"allowed: a closed surface, every edge shared by two faces")
        # consistently oriented: the two faces on an edge run along it in opposite directions
        # (a flipped face made the volume depend on the origin: a 2 m cube read 21.3 m^3)
        _, first, dcount = np.unique(directed, axis=0, return_index=True, return_counts=True)
        if (dcount > 1).any():
            f = int(first[np.argmax(dcount > 1)] // 3)
            raise StructureInputError(f"{own}: field 'faces' is not consistently oriented (face {f}, nodes "
                                      f"{self.faces[f].tolist()}, runs along an edge in the same direction "
                                      f"as its neighbour); allowed: every face oriented outward (right-hand "
                                      f"rule), so that each edge is run once each way")
        # the bag's nodes and its faces in their local numbering (refresh: one face loop)
        self.nodes, inv = np.unique(self.faces, return_inverse=True)
        self._faces_local = np.ascontiguousarray(inv.reshape(self.faces.shape), dtype=np.int64)
        self._f_unit = np.zeros(3 * self.nodes.size)
        self._x_local = np.zeros((self.nodes.size, 3))  # the bag's node positions (refresh)
        self.R_gas = check_range(own, "R_gas", R_gas, 0.0, None, lo_open=True)
        self.T = check_range(own, "T", T, 0.0, None, lo_open=True)
        self.p_ambient = check_range(own, "p_ambient", p_ambient, 0.0, None)
        self.porosity = check_range(own, "porosity", porosity, 0.0, None)
        self.gamma = check_range(own, "gamma", gamma, 1.0, None, lo_open=True)
        if mode not in ("isothermal", "adiabatic"):
            raise StructureInputError(f"{own}: field 'mode' = {mode!r}; allowed: 'isothermal', 'adiabatic'")
        self.mode = mode
        self.T_inflow = self.T if T_inflow is None else check_range(own, "T_inflow", T_inflow, 0.0, None, lo_open=True)
        if mass_flow is not None and not callable(mass_flow):
            raise StructureInputError(f"{own}: field 'mass_flow' = {mass_flow!r}; allowed: None or a function "
                                      f"of the time t [s] giving kg/s")
        self.mass_flow = mass_flow if mass_flow is not None else (lambda t: 0.0)
        self._m0 = None if m0 is None else check_range(own, "m0", m0, 0.0, None, lo_open=True)
        self.m = math.nan
        self.V = math.nan
        self.area = math.nan
        self.p = p_ambient
        self.cv = self.R_gas / (self.gamma - 1.0)
        self.cp = self.gamma * self.cv

    def start(self, x):
        """Initial volume from the mesh; gas at ambient pressure unless m0 was given."""
        V, A = self._unit_load(x)
        if V <= 0.0:
            raise StructureInputError(f"Airbag '{self.name}': enclosed volume {V:g} m^3 <= 0; the faces must "
                                      f"be closed and oriented outward")
        self.V, self.area = V, A
        self.m = self.p_ambient * V / (self.R_gas * self.T) if self._m0 is None else float(self._m0)
        self.p = self.m * self.R_gas * self.T / V
        self.mdot_out = 0.0

    def _unit_load(self, x):
        """The nodal forces of a unit pressure at x into ``_f_unit`` (a_i = dV/dx_i); returns
        the volume and the area (one pass over the faces)."""
        fu = self._f_unit
        fu[:] = 0.0
        np.take(x, self.nodes, axis=0, out=self._x_local, mode="clip")  # unbuffered: no allocation
        return kernels.pressure_forces(self._faces_local, self._x_local, 1.0, fu, 3)

    def refresh(self, x, f, ndn: int):
        """Volume at x, pressure from the gas law (adiabatic: the temperature brought to that
        volume along the isentrope first), then the pressure load into f (the unit-pressure
        forces scaled by p - p_ambient)."""
        V, A = self._unit_load(x)
        if self.mode == "adiabatic" and math.isfinite(self.V) and V != self.V:
            self.T *= (self.V / V) ** (self.gamma - 1.0)
        self.V, self.area = V, A
        self.p = self.m * self.R_gas * self.T / V
        kernels.scatter_add_scaled(self.nodes, self._f_unit, self.p - self.p_ambient, f, ndn)

    def omega2(self, m, free, ndn: int, bodies=()) -> float:
        """Largest squared frequency of the gas stiffness alone, gamma_eff (p / V) |M^(-1/2) a|^2
        (module docstring) at the last refresh: sum_i |a_i|^2 / m_i over the free DOFs, and for
        each rigid body on the bag (``bodies``: (its nodes' indices in ``nodes``, the body))
        |sum a_i|^2 / M + |sum r_i x a_i|^2 / I_min (a light body on a bag took the nodal masses
        and ran at an unstable step, review helper)."""
        g = self.gamma if self.mode == "adiabatic" else 1.0
        s = kernels.mass_scaled_norm2(self.nodes, self._f_unit, m, free, ndn)
        for idx, b in bodies:
            s += kernels.body_scaled_norm2(idx, self._f_unit, self._x_local, b.x, b.mass, b.I_min)
        return g * self.p / self.V * s

    def update_gas(self, t: float, dt: float):
        """Gas mass (and temperature) over dt: the mass flows (the volume change was taken
        in :meth:`refresh`)."""
        mdot_in = float(self.mass_flow(t + 0.5 * dt))
        rho = self.m / self.V
        mdot_out = rho * self.porosity * self.area * max(self.p - self.p_ambient, 0.0)
        if self.mode == "adiabatic":
            # d(m cv T) = mdot_in cp T_in dt - mdot_out cp T dt (- p dV: in refresh)
            U = self.m * self.cv * self.T
            U += dt * (mdot_in * self.cp * self.T_inflow - mdot_out * self.cp * self.T)
            self.m = max(self.m + dt * (mdot_in - mdot_out), 1e-300)
            self.T = max(U / (self.m * self.cv), 1e-6)
        else:
            self.m = max(self.m + dt * (mdot_in - mdot_out), 1e-300)
        self.mdot_out = mdot_out
        self.p = self.m * self.R_gas * self.T / self.V

    def sample(self) -> dict:
        return {f"{self.name}_p": self.p, f"{self.name}_V": self.V, f"{self.name}_m": self.m,
                f"{self.name}_T": self.T}
