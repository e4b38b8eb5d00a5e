"""The holding-stiffness floor as a constraint of the gentlest hold (issue 13 item 4).

The head's holding stiffness is ``(G K Gᵀ)`` with the contact stiffnesses ``K`` of the actuator
model at the hold's pressures (:mod:`.linear_model`); a membrane contact stiffens as its pressure
rises, so a hold that is too gentle lets a disturbance move the head too far. The requirement
(docs/requirements.md) bounds the largest translation and rotation that any disturbance force
``‖f‖ ≤ F`` and moment ``‖m‖ ≤ M`` may cause (:func:`~.requirements.worst_displacement`).

That bound is not convex in the pressures, so it is not a constraint of the sequential convex
hold itself. :func:`stiffened_hold` keeps the gentlest hold when it already meets the floor;
otherwise it raises every IAB's pressure floor by the same fraction ``a`` of its room up to the
skin-pressure limit (``floor = P_min + a (min(P_max, skin limit) − P_min)``), re-solves the
gentlest hold with that floor, and bisects on ``a`` for the least firm hold that meets the
stiffness floor. The raised floor shapes the hold only: corrections may still use the layout's
own floor. When even ``a = 1`` (every IAB at the skin limit or above) does not meet it, the
gentlest hold is kept and the verdict reports the stiffness the firmest admissible hold reaches.

Bisection assumes the worst displacement falls as the floor rises (the contact stiffness grows
with pressure); the returned hold is always one that was solved and measured, never an
interpolation, so a non-monotone case can only make the result firmer than necessary, not
wrong.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..geometry.arrays import BoolArray, FloatArray
from .linear_model import LinearModel
from .operating import OperatingPoint
from .requirements import ClinicalRequirements, worst_displacement

__all__ = ["StiffenedHold", "hold_displacements", "stiffened_hold"]

#: Bisection steps on the floor fraction: 2⁻⁶ of the room, about 0.05 kPa on a 3 kPa room.
BISECTION_STEPS = 6


@dataclass(frozen=True)
class StiffenedHold:
    """The hold that meets the holding-stiffness floor (or why none does).

    Attributes
    ----------
    operating : OperatingPoint
        The hold to use: the gentlest one, or the gentlest with a raised floor.
    floor_pa : ndarray (n,)
        IAB pressure floor that hold was solved with [Pa] (the layout's own when not raised).
    raised : bool
        The floor was raised above the layout's to meet the stiffness floor.
    attainable : bool
        Some hold with IAB pressures within the skin-pressure limit meets the stiffness floor.
    translation_m, rotation_rad : float
        Worst displacement of ``operating`` under the requirement's disturbance [m, rad].
    gentlest_translation_m, gentlest_rotation_rad : float
        The same for the gentlest hold (before any raise) [m, rad].
    firmest_translation_m, firmest_rotation_rad : float
        The same for the firmest admissible hold (``a = 1``; ``inf`` if there is none) [m, rad].
    linear : LinearModel or None
        The linear model at ``operating`` (``None`` when it is infeasible), so callers need not
        build it again.
    """

    operating: OperatingPoint
    floor_pa: FloatArray
    raised: bool
    attainable: bool
    translation_m: float
    rotation_rad: float
    gentlest_translation_m: float
    gentlest_rotation_rad: float
    firmest_translation_m: float
    firmest_rotation_rad: float
    linear: LinearModel | None = None


def hold_displacements(
    req: ClinicalRequirements, op: OperatingPoint, lin: LinearModel | None
) -> tuple[float, float]:
    """Worst translation [m] and rotation [rad] of the hold ``op`` under the requirement's
    disturbance; ``inf`` when there is no hold or the head is not held in every direction."""
    if not op.feasible or lin is None or lin.stiffness_rank < 6:
        return math.inf, math.inf
    return worst_displacement(
        lin.head_compliance, req.disturbance_force_n, req.disturbance_moment_nm
    )


def stiffened_hold(
    req: ClinicalRequirements,
    gentlest: OperatingPoint,
    solve: Callable[[FloatArray], OperatingPoint],
    linearise: Callable[[OperatingPoint], LinearModel],
    p_min_pa: FloatArray,
    p_max_pa: FloatArray,
    actuated: BoolArray,
    steps: int = BISECTION_STEPS,
) -> StiffenedHold:
    """The least firm hold of the raised-floor family that meets the stiffness floor.

    Parameters
    ----------
    req : ClinicalRequirements
        Disturbance, displacement limits and skin-pressure limit.
    gentlest : OperatingPoint
        The gentlest hold with the layout's floor.
    solve : callable
        ``floor (n,) [Pa] -> OperatingPoint``: the gentlest hold with that pressure floor.
    linearise : callable
        ``OperatingPoint -> LinearModel`` at that hold.
    p_min_pa, p_max_pa : ndarray (n,)
        The usable pressure limits [Pa] (a passive support's are 0).
    actuated : ndarray (n,) bool
    steps : int
        Bisection steps on the floor fraction.

    Returns
    -------
    StiffenedHold
    """
    lo = np.asarray(p_min_pa, dtype=float)
    act = np.asarray(actuated, dtype=bool)

    def meets(t: float, r: float) -> bool:
        return t <= req.max_translation_m and r <= req.max_rotation_rad

    def measure(op: OperatingPoint) -> tuple[tuple[float, float], LinearModel | None]:
        lin = linearise(op) if op.feasible else None
        return hold_displacements(req, op, lin), lin

    (t0, r0), lin0 = measure(gentlest)

    def result(
        op: OperatingPoint, lin: LinearModel | None, floor: FloatArray, raised: bool, ok: bool,
        tr: tuple[float, float], firm: tuple[float, float],
    ) -> StiffenedHold:  # fmt: skip
        return StiffenedHold(op, floor, raised, ok, tr[0], tr[1], t0, r0, firm[0], firm[1], lin)

    if meets(t0, r0):
        return result(gentlest, lin0, lo, False, True, (t0, r0), (t0, r0))
    cap = np.minimum(np.asarray(p_max_pa, dtype=float), req.skin_pressure_max_pa)
    room = np.where(act, np.maximum(cap - lo, 0.0), 0.0)
    if not np.any(room > 0):
        return result(gentlest, lin0, lo, False, False, (t0, r0), (math.inf, math.inf))
    firmest = solve(lo + room)
    firm, lin_firm = measure(firmest)
    if not meets(*firm):
        return result(gentlest, lin0, lo, False, False, (t0, r0), firm)
    a_lo, a_hi = 0.0, 1.0
    best, best_tr, best_lin = firmest, firm, lin_firm
    for _ in range(steps):
        a = 0.5 * (a_lo + a_hi)
        op = solve(lo + a * room)
        tr, lin = measure(op)
        if meets(*tr):
            a_hi, best, best_tr, best_lin = a, op, tr, lin
        else:
            a_lo = a
    return result(best, best_lin, lo + a_hi * room, True, True, best_tr, firm)
