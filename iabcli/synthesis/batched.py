"""One force-model call per distinct table for the ``k`` IABs of a layout.

:mod:`iabcli.grasp.actuators` calls each IAB's model on its own. In synthesis the ``k`` IABs of a
layout usually share one table — the same object at every site in number synthesis, one base
table under :class:`~.size_synthesis.ScaledActuator` in size synthesis, equal closed-form
models — and a tabulated model's
per-call overhead is most of its cost at these sizes (the size synthesis evaluates the models
tens of thousands of times). :func:`evaluate_grouped` groups the IABs by table, maps each
scaled IAB's arguments to its base (membrane similarity, :mod:`.size_synthesis`), calls the
table once per group and applies the similarity factors. The values are those of the per-IAB
calls, element by element (the same arithmetic).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["METHODS", "GroupedModels", "evaluate_grouped"]

#: The actuator methods and their similarity factors ``(a/a₀, H/H₀) ↦ factor``.
METHODS = {
    "normal_force_n": lambda ra, rh: ra * rh,
    "force_gain_n_per_pa": lambda ra, rh: ra * ra,
    "normal_stiffness_n_per_m": lambda ra, rh: rh,
    "contact_radius_m": lambda ra, rh: ra,
}


@dataclass(frozen=True)
class _Group:
    members: np.ndarray  # (g,) indices into the layout's IABs
    model: Any  # the model called (a scaled IAB's base)
    ra: np.ndarray | None  # (g,) a / a0 of scaled IABs (None: not scaled)
    rh: np.ndarray | None  # (g,) H / H0


class GroupedModels:
    """The IABs of one layout grouped by table (see the module docs), for repeated calls.

    ``GroupedModels(actuators).evaluate(method, p, s)`` is :func:`evaluate_grouped`; building
    the groups once serves the bisections that call the same IABs tens of times.
    """

    def __init__(self, actuators: Sequence[Any]) -> None:
        from ..grasp.actuators import shared_model_key
        from .size_synthesis import ScaledActuator

        self.k = len(actuators)
        groups: dict[tuple[object, float, float], list[int]] = {}
        for i, a in enumerate(actuators):
            key: tuple[object, float, float]
            if isinstance(a, ScaledActuator):  # a scaled IAB shares its base model's call
                key = (shared_model_key(a.base), a.base_radius_m, a.base_thickness_m)
            else:
                key = (shared_model_key(a), 0.0, 0.0)
            groups.setdefault(key, []).append(i)
        self.groups: list[_Group] = []
        for members in groups.values():
            first = actuators[members[0]]
            if isinstance(first, ScaledActuator):
                ra = np.array([actuators[i].radius_m for i in members]) / first.base_radius_m
                rh = np.array([actuators[i].thickness_m for i in members]) / first.base_thickness_m
                self.groups.append(_Group(np.asarray(members), first.base, ra, rh))
            else:
                self.groups.append(_Group(np.asarray(members), first, None, None))

    def evaluate(self, method: str, pressure_pa: Any, standoff_m: Any) -> np.ndarray:
        """As :func:`evaluate_grouped` for these IABs."""
        k = self.k
        p = np.asarray(pressure_pa, dtype=float)
        s = np.asarray(standoff_m, dtype=float)
        # (the bisections pass (k,) arrays tens of times a layout: broadcast only what is not)
        if p.shape != (k,):
            p = np.broadcast_to(p, (k,))
        if s.shape != (k,):
            s = np.broadcast_to(s, (k,))
        factor = METHODS[method]
        out = np.empty(k)
        for g in self.groups:
            j = g.members
            if g.ra is not None and g.rh is not None:
                ra, rh = g.ra, g.rh
                base = getattr(g.model, method)(p[j] * ra / rh, s[j] / ra)
                out[j] = factor(ra, rh) * np.asarray(base, float)
            else:
                out[j] = np.asarray(getattr(g.model, method)(p[j], s[j]), float)
        return out


def evaluate_grouped(
    actuators: Sequence[Any], method: str, pressure_pa: Any, standoff_m: Any
) -> np.ndarray:
    """``method`` of every IAB at its own pressure and standoff.

    Parameters
    ----------
    actuators : sequence of k actuator models
    method : str
        One of :data:`METHODS`.
    pressure_pa, standoff_m : array_like, broadcast to (k,)
        [Pa], [m].

    Returns
    -------
    ndarray (k,)
        In the method's unit (N, N/Pa, N/m or m).

    Raises
    ------
    ValueError
        Any IAB's model outside its domain (the caller finds which).
    """
    return GroupedModels(actuators).evaluate(method, pressure_pa, standoff_m)
