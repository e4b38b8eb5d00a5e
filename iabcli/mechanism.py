"""The numeric model of one layout: what the grasp analysis, synthesis, schedules and the
simulator need, as arrays in SI. Built from a layout file by :func:`iabcli.layout.model.build_mechanism`;
built directly from arrays in tests and synthesis.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np


@dataclass(frozen=True)
class Mechanism:
    """One layout of ``n`` IABs around a head, at its nominal pose.

    Attributes
    ----------
    name : str
    ids : tuple of str, length n
    mounts_m : (n, 3) IAB base centres, head frame, m
    axes : (n, 3) unit inflation directions (towards the head)
    points_m : (n, 3) contact points on the head, m
    frames : (n, 3, 3) contact frames, columns (x tangent, y tangent, z = inward normal)
    standoff_m : (n,) mount-to-head distance along each axis, m
    curvatures_per_m : (n, 2) principal curvatures of the head at the contacts, 1/m (convex > 0)
    actuators : tuple of n actuator models (``normal_force_n(P, s)`` ... see
        :class:`iabcli.grasp.actuators.ActuatorModel`)
    disc_radius_m, thickness_m : (n,) IAB disc radius and wall thickness, m
    contact_model : "soft-finger" | "point-with-friction" | "frictionless"
    friction : Coulomb friction coefficient mu
    torsional_friction_m : torsional friction length gamma, m, or None (from the patch radius)
    p_min_pa, p_max_pa : gauge pressure limits, Pa
    max_rate_pa_s : largest |dP/dt|, Pa/s
    time_constant_s : first-order pneumatic lag of a valve, s
    head_mass_kg : head mass, kg
    head_inertia_kg_m2 : (3, 3) inertia about the head origin, kg m^2
    head_com_m : (3,) centre of mass, m
    correction_box : (6,) required half-widths: 3 translations (m) and 3 rotations (rad)
    valves : (n,) valve channel of each IAB
    iab_density_kg_m3 : (n,) elastomer density (for the IAB inertia terms), kg/m^3
    actuated : (n,) bool, True for a pressure-driven IAB, False for a passive support (headrest,
        cushion) whose ``actuators[i]`` force model ignores pressure; empty means all actuated
    support_area_m2 : (n,) nominal contact area of a passive support, m^2 (NaN for IABs); empty
        means none
    requirements : ClinicalRequirements or None
        What the clinic needs of this layout (:mod:`iabcli.grasp.requirements`); ``None``: the
        bundled defaults
    """

    name: str
    ids: tuple[str, ...]
    mounts_m: np.ndarray
    axes: np.ndarray
    points_m: np.ndarray
    frames: np.ndarray
    standoff_m: np.ndarray
    curvatures_per_m: np.ndarray
    actuators: tuple
    disc_radius_m: np.ndarray
    thickness_m: np.ndarray
    contact_model: str
    friction: float
    torsional_friction_m: float | None
    p_min_pa: float
    p_max_pa: float
    max_rate_pa_s: float
    time_constant_s: float
    head_mass_kg: float
    head_inertia_kg_m2: np.ndarray
    head_com_m: np.ndarray
    correction_box: np.ndarray
    valves: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    iab_density_kg_m3: np.ndarray = field(default_factory=lambda: np.zeros(0))
    actuated: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    support_area_m2: np.ndarray = field(default_factory=lambda: np.zeros(0))
    requirements: Any = None

    @property
    def n(self) -> int:
        return len(self.ids)

    @property
    def actuated_mask(self) -> np.ndarray:
        """(n,) bool: which contacts take a pressure input (all of them unless supports exist)."""
        if self.actuated.size:
            return np.asarray(self.actuated, dtype=bool)
        return np.ones(self.n, dtype=bool)

    @property
    def normals(self) -> np.ndarray:
        """(n, 3) inward unit normals of the head at the contacts."""
        return self.frames[:, :, 2]

    def subset(self, index) -> Mechanism:
        """The mechanism made of the IABs at ``index`` (a sequence of positions)."""
        idx = np.asarray(index, dtype=int)
        return replace(
            self,
            ids=tuple(self.ids[i] for i in idx),
            mounts_m=self.mounts_m[idx],
            axes=self.axes[idx],
            points_m=self.points_m[idx],
            frames=self.frames[idx],
            standoff_m=self.standoff_m[idx],
            curvatures_per_m=self.curvatures_per_m[idx],
            actuators=tuple(self.actuators[i] for i in idx),
            disc_radius_m=self.disc_radius_m[idx],
            thickness_m=self.thickness_m[idx],
            valves=self.valves[idx] if self.valves.size else self.valves,
            iab_density_kg_m3=self.iab_density_kg_m3[idx]
            if self.iab_density_kg_m3.size
            else self.iab_density_kg_m3,
            actuated=self.actuated[idx] if self.actuated.size else self.actuated,
            support_area_m2=self.support_area_m2[idx]
            if self.support_area_m2.size
            else self.support_area_m2,
        )
