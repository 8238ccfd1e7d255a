"""Material and cross-section data of the structural elements, checked on construction.

Every field is SI: E, G [Pa], rho [kg/m^3], A [m^2], I, Iy, Iz, J [m^4], t [m].
A bad value raises :class:`StructureInputError` naming the field, the value and the range.
"""
from __future__ import annotations

import math
from dataclasses import dataclass


class StructureInputError(ValueError):
    """A structural input has a value outside its allowed range."""


class StabilityError(RuntimeError):
    """The structure's solution blew up; the message names step, time, node or body and
    quantity (the runner records the run as unstable)."""


def check_range(owner: str, name: str, value, lo=None, hi=None, lo_open=False, hi_open=False):
    """Raise StructureInputError unless lo (<|<=) value (<|<=) hi and value is finite."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise StructureInputError(f"{owner}: field '{name}' = {value!r} is not a number") from None
    lo_s = "-inf" if lo is None else repr(lo)
    hi_s = "inf" if hi is None else repr(hi)
    rng = f"{'(' if lo_open else '['}{lo_s}, {hi_s}{')' if hi_open or hi is None else ']'}"
    bad = not math.isfinite(v)
    if lo is not None:
        bad |= v <= lo if lo_open else v < lo
    if hi is not None:
        bad |= v >= hi if hi_open else v > hi
    if bad:
        raise StructureInputError(f"{owner}: field '{name}' = {value!r} is outside the allowed range {rng}")
    return v


@dataclass(frozen=True)
class Material:
    """Linear elastic isotropic material: Young's modulus E, Poisson ratio nu, density rho."""

    E: float
    nu: float
    rho: float

    def __post_init__(self):
        check_range("Material", "E", self.E, 0.0, None, lo_open=True)
        check_range("Material", "nu", self.nu, -1.0, 0.5, lo_open=True, hi_open=True)
        check_range("Material", "rho", self.rho, 0.0, None, lo_open=True)

    @property
    def G(self) -> float:
        """Shear modulus G = E / (2 (1 + nu))."""
        return self.E / (2.0 * (1.0 + self.nu))


@dataclass(frozen=True)
class BeamSection:
    """Euler-Bernoulli beam section.

    2D: A and I (bending about the out-of-plane axis). 3D: A, Iy, Iz (bending about local y
    and z) and J (torsion constant). ``plane_strain=True`` uses E / (1 - nu^2) for a unit-depth
    strip of a plate or cylinder wall in 2D (the ring of the water-entry scene).
    ``c`` is the distance of the outer fibre from the neutral axis for the stress output:
    in 2D for I, in 3D along local z for bending about y (Iy) (default sqrt(3 I / A), the
    rectangle's half height); ``c_y`` the same along local y for bending about z (Iz) in
    3D (default ``c`` if given, else sqrt(3 Iz / A)). ``rotary_scale`` multiplies the
    lumped nodal rotary inertia (mass scaling of the rotations, as explicit codes offer):
    with HRZ rotary inertia rho A l^3 / 78 the bending-rotation frequency limits dt for
    l < ~ 2 h; a scale of about 10 lets the axial frequency govern instead, at an O((l/L)^2)
    change of the bending frequencies.
    """

    material: Material
    A: float
    I: float = 0.0
    Iy: float = 0.0
    Iz: float = 0.0
    J: float = 0.0
    plane_strain: bool = False
    c: float = 0.0
    rotary_scale: float = 1.0
    c_y: float = 0.0

    def __post_init__(self):
        if not isinstance(self.material, Material):
            raise StructureInputError(f"BeamSection: field 'material' = {self.material!r}; allowed: a "
                                      f"Material(E, nu, rho)")
        check_range("BeamSection", "A", self.A, 0.0, None, lo_open=True)
        check_range("BeamSection", "rotary_scale", self.rotary_scale, 1.0, 1e6)
        for name in ("I", "Iy", "Iz", "J", "c", "c_y"):
            check_range("BeamSection", name, getattr(self, name), 0.0, None)

    @property
    def E_eff(self) -> float:
        m = self.material
        return m.E / (1.0 - m.nu ** 2) if self.plane_strain else m.E

    def check_2d(self):
        check_range("BeamSection (2D)", "I", self.I, 0.0, None, lo_open=True)

    def check_3d(self):
        for name in ("Iy", "Iz", "J"):
            check_range("BeamSection (3D)", name, getattr(self, name), 0.0, None, lo_open=True)

    def fibre(self, I: float) -> float:
        """Outer-fibre distance for bending about the axis of I (2D: I; 3D: Iy)."""
        return self.c if self.c > 0.0 else math.sqrt(3.0 * I / self.A)

    def fibre_y(self) -> float:
        """Outer-fibre distance along local y, for bending about z (Iz) in 3D."""
        return self.c_y if self.c_y > 0.0 else self.fibre(self.Iz)

    @staticmethod
    def rectangle(material: Material, b: float, h: float, plane_strain: bool = False,
                  rotary_scale: float = 1.0) -> "BeamSection":
        """Solid rectangle b (local y) x h (local z): A = b h, Iz = h b^3/12, Iy = b h^3/12,
        I = b h^3/12 (2D: h is the height in the bending plane), J = beta b h^3 (Roark);
        outer fibres c = h/2 (along z) and c_y = b/2 (along y)."""
        check_range("BeamSection.rectangle", "b", b, 0.0, None, lo_open=True)
        check_range("BeamSection.rectangle", "h", h, 0.0, None, lo_open=True)
        a, s = max(b, h), min(b, h)
        J = a * s ** 3 * (1.0 / 3.0 - 0.21 * s / a * (1.0 - s ** 4 / (12.0 * a ** 4)))
        return BeamSection(material, A=b * h, I=b * h ** 3 / 12.0, Iy=b * h ** 3 / 12.0,
                           Iz=h * b ** 3 / 12.0, J=J, plane_strain=plane_strain, c=h / 2.0,
                           rotary_scale=rotary_scale, c_y=b / 2.0)


@dataclass(frozen=True)
class ShellSection:
    """Flat-facet Kirchhoff shell of thickness t: membrane plane stress, bending D = E t^3 / (12 (1 - nu^2)).

    ``drill`` scales the drilling-rotation stabilisation (fraction of G t A); it has no
    effect on in-plane rigid rotation. ``kirchhoff`` scales the discrete-Kirchhoff penalty
    of the bending part (assembly.plate_local); 1 is calibrated on the simply supported plate.
    """

    material: Material
    t: float
    drill: float = 1.0e-3
    kirchhoff: float = 1.0

    def __post_init__(self):
        check_range("ShellSection", "t", self.t, 0.0, None, lo_open=True)
        check_range("ShellSection", "drill", self.drill, 0.0, 1.0)
        check_range("ShellSection", "kirchhoff", self.kirchhoff, 0.0, 100.0, lo_open=True)


@dataclass(frozen=True)
class MembraneSection:
    """Membrane (no bending) of thickness t, plane stress, e.g. airbag fabric."""

    material: Material
    t: float

    def __post_init__(self):
        check_range("MembraneSection", "t", self.t, 0.0, None, lo_open=True)
