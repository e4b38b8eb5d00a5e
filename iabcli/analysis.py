"""The analysis of one layout (``iab analyze``): :func:`analyze_mechanism` and its frozen result.

:func:`analyze_mechanism` takes a built :class:`~iabcli.mechanism.Mechanism` and returns a
:class:`LayoutAnalysis` (``iabcli.workflow.analyze_layout`` does the same from a file); :meth:`LayoutAnalysis.as_record` is the one place the JSON
record that ``iab analyze --json`` prints and the report's ``metrics.json`` stores is assembled.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .grasp.analysis import GraspAnalysis, analyze_contacts
from .grasp.requirements import DEFAULT_REQUIREMENTS
from .mechanism import Mechanism

__all__ = [
    "LayoutAnalysis",
    "TradeoffPoint",
    "analyze_mechanism",
    "hold_tradeoff",
]


@dataclass(frozen=True)
class LayoutAnalysis:
    """A mechanism and its grasp analysis at the nominal pose.

    Attributes
    ----------
    mechanism : Mechanism
    grasp : GraspAnalysis
    loaded : LoadedLayout or None
        The layout file it came from (``None`` for a mechanism built in code).
    """

    mechanism: Mechanism
    grasp: GraspAnalysis
    loaded: Any = None

    def as_record(self) -> dict[str, Any]:
        """JSON-ready record: ``layout``, ``contacts``, the grasp record, ``limits`` and, for a
        layout file, ``layout_file`` and ``layout_sha256``."""
        mech = self.mechanism
        contacts = [
            {
                "id": mech.ids[i],
                "point_m": np.round(mech.points_m[i], 9).tolist(),
                "normal": np.round(mech.normals[i], 9).tolist(),
                "standoff_m": round(float(mech.standoff_m[i]), 9),
                "valve": int(mech.valves[i]) if mech.valves.size else i,
                "kind": "iab" if mech.actuated_mask[i] else "support",
            }
            for i in range(mech.n)
        ]
        out: dict[str, Any] = {"layout": mech.name, "contacts": contacts}
        out.update(self.grasp.as_record(mech.ids))
        out["limits"] = {
            "p_min_kpa": mech.p_min_pa / 1e3,
            "p_max_kpa": mech.p_max_pa / 1e3,
            "head_mass_kg": mech.head_mass_kg,
        }
        if self.loaded is not None:
            out["layout_file"] = str(self.loaded.path)
            out["layout_sha256"] = self.loaded.sha256
        return out


def analyze_mechanism(mech: Mechanism, loaded: Any = None, verify: bool = True) -> LayoutAnalysis:
    """Contacts, G, closure, operating point under gravity, linear model, manipulability,
    internal forces, wrench capacity, workspace and the requirements verdict of ``mech`` (see
    :func:`analyze_contacts`; ``verify`` checks the claimed box on the nonlinear model)."""
    grasp = analyze_contacts(
        mech.points_m,
        mech.frames,
        mech.standoff_m,
        mech.contact_model,
        mech.friction,
        mech.torsional_friction_m,
        mech.actuators,
        mech.p_min_pa,
        mech.p_max_pa,
        mech.head_mass_kg,
        correction_box=mech.correction_box,
        com_m=mech.head_com_m,
        axes=mech.axes,
        ids=mech.ids,
        requirements=mech.requirements if mech.requirements is not None else DEFAULT_REQUIREMENTS,
        actuated=mech.actuated_mask,
        support_area_m2=mech.support_area_m2 if mech.support_area_m2.size else None,
        verify=verify,
    )
    return LayoutAnalysis(mechanism=mech, grasp=grasp, loaded=loaded)


@dataclass(frozen=True)
class TradeoffPoint:
    """One hold on the gentleness–authority curve (:func:`hold_tradeoff`).

    ``floor_fraction`` raises every IAB's pressure floor that far from its floor towards mid
    range; ``box_fraction`` is the trusted reach without the skin limit (the skin pressure is the
    other axis of the trade-off), ``peak_skin_kpa`` and ``squeeze`` those of the hold.
    """

    floor_fraction: float
    squeeze: float
    peak_skin_kpa: float
    box_fraction: float


def hold_tradeoff(mech: Mechanism, levels: int = 4) -> tuple[TradeoffPoint, ...]:
    """Gentleness against correction authority: the gentlest hold with the IABs' pressure floor
    raised step by step towards mid range, and the box fraction each hold can reach."""
    from dataclasses import replace as _replace

    import numpy as _np

    from .grasp.trusted_workspace import reachable_box

    base = mech.requirements if mech.requirements is not None else DEFAULT_REQUIREMENTS
    # The curve is the raised floor alone: no skin limit (it is the other axis) and no
    # holding-stiffness search, which would raise the floor again on its own.
    req = _replace(
        base, skin_pressure_max_pa=_np.inf, max_translation_m=_np.inf, max_rotation_rad=_np.inf
    )
    act = mech.actuated_mask
    out = []
    for a in _np.linspace(0.0, 1.0, levels):
        floor = mech.p_min_pa + a * 0.5 * (mech.p_max_pa - mech.p_min_pa)
        held = _replace(mech, p_min_pa=floor, requirements=req)
        g = analyze_mechanism(held, verify=False).grasp
        op = g.operating
        if not op.feasible or g.linear is None:
            continue
        # the raised floor shapes the hold only: corrections may still use the real floor
        reach = reachable_box(
            g.linear.manipulation, g.linear.internal_force_map, op.contact_forces,
            mech.contact_model, mech.friction, op.gamma_m, op.pressures_pa,
            _np.where(act, mech.p_min_pa, 0.0), _np.where(act, mech.p_max_pa, 0.0),
            req.box_minus, req.box_plus, act, None, req.min_normal_force_n,
        )  # fmt: skip
        skin = op.skin_pressure_pa if op.skin_pressure_pa is not None else op.pressures_pa
        out.append(
            TradeoffPoint(
                float(a),
                op.squeeze_n / (mech.head_mass_kg * 9.80665),
                float(_np.max(skin)) / 1e3,
                reach.fraction,
            )
        )
    return tuple(out)
