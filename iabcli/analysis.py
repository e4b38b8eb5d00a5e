"""The analysis of one layout (``iab analyze``): :func:`analyze_layout` and its frozen result.

:func:`analyze_layout` takes a layout file (or a built :class:`~iabcli.mechanism.Mechanism`) and
returns a :class:`LayoutAnalysis`; :meth:`LayoutAnalysis.as_record` is the one place the JSON
record that ``iab analyze --json`` prints and the report's ``metrics.json`` stores is assembled.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .grasp.analysis import GraspAnalysis, analyze_contacts
from .grasp.requirements import DEFAULT_REQUIREMENTS
from .mechanism import Mechanism

__all__ = ["LayoutAnalysis", "analyze_layout", "analyze_mechanism"]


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


def analyze_layout(source: str | Path | Mechanism | None = None) -> LayoutAnalysis:
    """The full analysis of a layout file, a built mechanism, or (``None``) the bundled default.

    Bad input in a file raises :class:`~iabcli.errors.InputError` naming its line.
    """
    if isinstance(source, Mechanism):
        return analyze_mechanism(source)
    from .bundled import default_layout
    from .layout import load_layout
    from .layout.model import build_mechanism

    loaded = load_layout(Path(source) if source is not None else default_layout())
    return analyze_mechanism(build_mechanism(loaded), loaded)
