"""Skin (contact) pressure at each contact: what the patient's tissue feels.

A membrane IAB in contact with the skin presses it with its own gauge pressure over the contact
patch (the membrane carries no bending load, so the normal traction across the patch equals the
gas pressure; the patch model's accuracy is that of the tabulated actuator). A passive support
(headrest, cushion) presses with its normal force spread over its nominal area.
"""

from __future__ import annotations

import numpy as np

from ..mechanism import Mechanism

__all__ = ["skin_pressure_pa"]


def skin_pressure_pa(
    mech: Mechanism, pressure_pa: np.ndarray, normal_force_n: np.ndarray
) -> np.ndarray:
    """Sustained contact pressure on the skin at every contact.

    Parameters
    ----------
    mech : Mechanism
        The layout (``actuated`` tells IABs from passive supports).
    pressure_pa : (..., n) array
        IAB gauge pressures, Pa (ignored for passive supports).
    normal_force_n : (..., n) array
        Normal contact forces, N (used for passive supports).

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
    act = mech.actuated_mask
    touching = f > 0.0
    out = np.where(touching, np.clip(p, 0.0, None), 0.0)
    if not act.all():
        area = np.asarray(mech.support_area_m2, dtype=float)
        area = np.where(act, 1.0, area)
        out = np.where(act, out, np.clip(f, 0.0, None) / area)
    return out
