"""Skin (contact) pressure at each contact: what the patient's tissue feels.

A membrane IAB in contact with the skin presses it with its own gauge pressure over the contact
patch (the membrane carries no bending load, so the normal traction across the patch equals the
gas pressure; the patch model's accuracy is that of the tabulated actuator). A passive support
(headrest, cushion) presses with its normal force spread over its nominal area.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

if TYPE_CHECKING:
    from ..mechanism import Mechanism

__all__ = ["skin_pressure_pa", "skin_pressures_pa"]


def skin_pressures_pa(
    pressure_pa: ArrayLike, normal_force_n: ArrayLike, support_area_m2: ArrayLike | None = None
) -> NDArray[np.float64]:
    """Sustained contact pressure on the skin at every contact.

    Parameters
    ----------
    pressure_pa : (..., n) array
        IAB gauge pressures, Pa (ignored for passive supports).
    normal_force_n : (..., n) array
        Normal contact forces, N.
    support_area_m2 : (n,) array, optional
        Contact area of each passive support, m²; NaN (or ``None`` for all) marks an IAB.

    Returns
    -------
    (..., n) array
        Skin pressure, Pa: the gauge pressure for an IAB touching the head (0 where its normal
        force is 0: no contact), ``F_n / area`` for a passive support.

    Notes
    -----
    Model "skin pressure" in docs/model.md.
    """
    p = np.asarray(pressure_pa, dtype=float)
    f = np.asarray(normal_force_n, dtype=float)
    out = np.where(f > 0.0, np.clip(p, 0.0, None), 0.0)
    if support_area_m2 is None:
        return out
    area = np.asarray(support_area_m2, dtype=float)
    support = np.isfinite(area)
    return np.where(support, np.clip(f, 0.0, None) / np.where(support, area, 1.0), out)


def skin_pressure_pa(
    mech: Mechanism, pressure_pa: ArrayLike, normal_force_n: ArrayLike
) -> NDArray[np.float64]:
    """:func:`skin_pressures_pa` of a mechanism (``actuated_mask`` tells IABs from supports).

    Parameters
    ----------
    mech : Mechanism
    pressure_pa, normal_force_n : (..., n) arrays
        Pa, N.

    Returns
    -------
    (..., n) array, Pa
    """
    act = mech.actuated_mask
    if act.all():
        return skin_pressures_pa(pressure_pa, normal_force_n)
    area = np.where(act, np.nan, np.asarray(mech.support_area_m2, dtype=float))
    return skin_pressures_pa(pressure_pa, normal_force_n, area)
