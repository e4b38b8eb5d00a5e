"""The ``iab inflate`` workflows: one IAB, pressure <-> deformation (the paper's SOFT IK).

- :func:`inflate_sphere` -- a thick (hemi)spherical shell (:class:`~.sphere.SphereShell`);
- :func:`inflate_membrane` -- the clamped ring-reinforced disc (:class:`~.membrane.ClampedMembrane`),
  free, or pressed against a plane at a standoff (force, stiffness, gain, patch radius).

Each returns a frozen result with ``as_record()`` (the JSON of the command, SI units). Errors
name the request quantity (``MechanicsError.quantity``), never an option.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .energies import StrainEnergy
from .errors import InflationDomainError
from .membrane import ClampedMembrane, ContactState, MembraneState
from .sphere import LimitPoint, SphereShell, SphereState

__all__ = [
    "MembraneContact",
    "MembraneInflation",
    "SphereInflation",
    "inflate_membrane",
    "inflate_sphere",
]

#: Relative step of the central differences for the contact stiffness and force gain.
DIFF_STEP = 1e-4


@dataclass(frozen=True)
class SphereInflation:
    """One state of a thick sphere and its limit point (see :func:`inflate_sphere`)."""

    shell: SphereShell = field(repr=False)
    state: SphereState
    limit: LimitPoint | None

    def as_record(self) -> dict[str, object]:
        st, lim = self.state, self.limit
        return {
            "model": "sphere",
            "material": self.shell.energy.describe(),
            "inner_radius_m": self.shell.inner_radius_m,
            "outer_radius_m": self.shell.outer_radius_m,
            "pressure_pa": float(st.pressure_pa),
            "inner_stretch": float(st.inner_stretch),
            "outer_stretch": float(st.outer_stretch),
            "apex_rise_m": float(st.apex_rise_m),
            "limit_pressure_pa": lim.pressure_pa if lim else None,
            "limit_inner_stretch": lim.stretch if lim else None,
        }


def inflate_sphere(
    energy: StrainEnergy,
    inner_radius_m: float,
    outer_radius_m: float,
    *,
    inner_stretch: float | None = None,
    pressure_pa: float | None = None,
) -> SphereInflation:
    """The sphere state at an inner stretch or a pressure (exactly one), with the limit point.

    Raises
    ------
    InflationDomainError
        Bad radii (``quantity`` ``"inner_radius"``/``"outer_radius"``), a stretch below 1 or a
        pressure above the limit point (``quantity`` ``"inner_stretch"``/``"pressure"``).
    """
    which = "inner_stretch" if inner_stretch is not None else "pressure"
    try:
        shell = SphereShell(energy, inner_radius_m, outer_radius_m)
        st = (
            shell.state(inner_stretch=inner_stretch)
            if inner_stretch is not None
            else shell.state(pressure_pa=pressure_pa)
        )
    except InflationDomainError as exc:
        raise InflationDomainError(str(exc), quantity=exc.quantity or which) from None
    return SphereInflation(shell, st, shell.limit_point)


@dataclass(frozen=True)
class MembraneContact:
    """The contact of an inflated membrane with a plane at a standoff.

    Attributes
    ----------
    standoff_m
        Plane distance from the base along the axis (m).
    state
        The solved contact (:class:`~.membrane.ContactState`, shape ``(5,)``: the request, then
        ``P +- dP`` and ``s +- ds`` for the derivatives).
    normal_stiffness_n_per_m, force_gain_n_per_pa
        ``-dF/ds`` and ``dF/dP`` by central differences (0 where any point is out of contact).
    touch_pressure_pa
        Pressure at which the free apex reaches the standoff, ``None`` beyond the stable branch.
    """

    standoff_m: float
    state: ContactState
    normal_stiffness_n_per_m: float
    force_gain_n_per_pa: float
    touch_pressure_pa: float | None


@dataclass(frozen=True)
class MembraneInflation:
    """One free state of a clamped membrane, its limit point, and optionally a contact."""

    membrane: ClampedMembrane = field(repr=False)
    state: MembraneState
    limit: LimitPoint | None
    contact: MembraneContact | None

    def as_record(self) -> dict[str, object]:
        m, st, lim = self.membrane, self.state, self.limit
        rec: dict[str, object] = {
            "model": "membrane",
            "material": m.energy.describe(),
            "radius_m": m.radius_m,
            "thickness_m": m.thickness_m,
            "ring_c4_pa": m.energy.c4_pa,
            "pressure_pa": float(st.pressure_pa[0]),
            "pole_stretch": float(st.pole_stretch[0]),
            "apex_height_m": float(st.apex_height_m[0]),
            "volume_m3": float(st.volume_m3[0]),
            "limit_pressure_pa": lim.pressure_pa if lim else None,
        }
        c = self.contact
        if c is not None:
            cs = c.state
            rec.update(
                {
                    "standoff_m": c.standoff_m,
                    "in_contact": bool(cs.in_contact[0]),
                    "contact_radius_m": float(cs.contact_radius_m[0]),
                    "normal_force_n": float(cs.normal_force_n[0]),
                    "normal_stiffness_n_per_m": c.normal_stiffness_n_per_m,
                    "force_gain_n_per_pa": c.force_gain_n_per_pa,
                    "touch_pressure_pa": c.touch_pressure_pa,
                }
            )
        return rec


def _touch_pressure(mem: ClampedMembrane, s: float) -> float | None:
    try:
        return float(mem.free_state(apex_height_m=np.array([s])).pressure_pa[0])
    except InflationDomainError:
        return None


def _contact(mem: ClampedMembrane, p_pa: float, s: float) -> MembraneContact:
    if p_pa <= 0.0:
        raise InflationDomainError("a contact needs a positive pressure")
    dp, ds = DIFF_STEP * p_pa, DIFF_STEP * s
    pts_p = np.array([p_pa, p_pa + dp, p_pa - dp, p_pa, p_pa])
    pts_s = np.array([s, s, s, s + ds, s - ds])
    try:
        cs = mem.contact_state(pts_p, pts_s)
    except InflationDomainError as exc:
        raise InflationDomainError(str(exc), quantity=exc.quantity or "standoff") from None
    f, inside = cs.normal_force_n, cs.in_contact
    stiffness = float(-(f[3] - f[4]) / (2 * ds)) if inside[3] and inside[4] else 0.0
    gain = float((f[1] - f[2]) / (2 * dp)) if inside[0] else 0.0
    return MembraneContact(s, cs, stiffness, gain, _touch_pressure(mem, s))


def inflate_membrane(
    energy: StrainEnergy,
    radius_m: float,
    thickness_m: float,
    *,
    pole_stretch: float | None = None,
    pressure_pa: float | None = None,
    apex_height_m: float | None = None,
    standoff_m: float | None = None,
) -> MembraneInflation:
    """Free inflation on the stable branch at a pole stretch, pressure or apex height (exactly
    one), and with ``standoff_m`` the contact against a plane there.

    ``energy`` carries the rings as its fibre term (:meth:`StrainEnergy.with_fibre`).

    Raises
    ------
    InflationDomainError
        A request off the stable branch (``quantity``: the given input) or a standoff the model
        cannot reach (``quantity`` ``"standoff"``).
    SolverError
        A solver fails inside the domain.
    """
    given = {"pole_stretch": pole_stretch, "pressure": pressure_pa, "apex_height": apex_height_m}
    which = next((k for k, v in given.items() if v is not None), "pressure")
    mem = ClampedMembrane(energy, radius_m, thickness_m)
    try:
        if pole_stretch is not None:
            st = mem.free_state(pole_stretch=np.array([pole_stretch]))
        elif pressure_pa is not None:
            st = mem.free_state(pressure_pa=np.array([pressure_pa]))
        else:
            st = mem.free_state(apex_height_m=np.array([apex_height_m]))
        contact = None
        if standoff_m is not None:
            contact = _contact(mem, float(st.pressure_pa[0]), standoff_m)
    except InflationDomainError as exc:
        raise InflationDomainError(str(exc), quantity=exc.quantity or which) from None
    return MembraneInflation(mem, st, mem.limit_point, contact)
