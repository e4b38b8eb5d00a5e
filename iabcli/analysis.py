"""The analysis of one mechanism: contacts plus the full grasp analysis (``iab analyze``).

Pure: a :class:`~iabcli.mechanism.Mechanism` in, a frozen :class:`LayoutAnalysis` out, and
:func:`analysis_record` turning it into the JSON-ready dictionary that ``iab analyze --json`` prints
and the report's ``metrics.json`` stores.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .grasp.analysis import GraspAnalysis, analysis_summary, analyze_contacts
from .mechanism import Mechanism


@dataclass(frozen=True)
class LayoutAnalysis:
    """A mechanism and its grasp analysis at the nominal pose."""

    mechanism: Mechanism
    grasp: GraspAnalysis


def analyze_mechanism(mech: Mechanism) -> LayoutAnalysis:
    """Contacts, G, closure, operating point under gravity, linear model, manipulability,
    internal forces, wrench capacity and workspace of ``mech`` (see :func:`analyze_contacts`)."""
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
    )
    return LayoutAnalysis(mechanism=mech, grasp=grasp)


def analysis_record(result: LayoutAnalysis) -> dict:
    """JSON-ready record: ``layout``, ``contacts`` and the keys of :func:`analysis_summary`."""
    mech = result.mechanism
    contacts = [
        {
            "id": mech.ids[i],
            "point_m": np.round(mech.points_m[i], 9).tolist(),
            "normal": np.round(mech.normals[i], 9).tolist(),
            "standoff_m": round(float(mech.standoff_m[i]), 9),
            "valve": int(mech.valves[i]) if mech.valves.size else i,
        }
        for i in range(mech.n)
    ]
    out = {"layout": mech.name, "contacts": contacts}
    out.update(analysis_summary(result.grasp, mech.ids))
    out["limits"] = {
        "p_min_kpa": mech.p_min_pa / 1e3,
        "p_max_kpa": mech.p_max_pa / 1e3,
        "head_mass_kg": mech.head_mass_kg,
    }
    return out
