"""Rank synthesised designs by the clinical requirements (issue 13 item 6).

Number and size synthesis screen layouts by DOFs, hold and quality. The designs they return are
then judged as ``iab analyze`` judges a layout (gentlest hold in every pose, skin pressure,
squeeze, trusted correction box, holding stiffness; passive supports included) and ranked:
requirements met first, then the number of requirements met, then the margins (box fraction,
skin-pressure and squeeze margins), then σ_min. When no design meets them the ranking says which
requirement fails, by how much, and the nearest relaxation that would pass it; a size that sits on
its synthesis bound is named.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ..grasp.requirements import ClinicalRequirements, Verdict
from ..mechanism import Mechanism
from .problem import SynthesisProblem
from .size_synthesis import SizedLayout, design_actuators

__all__ = ["ClinicalEntry", "ClinicalRanking", "rank_designs", "sized_mechanism"]

BOUND_TOL = 0.01  # a size within 1 % of its range's width of a bound sits on it


@dataclass(frozen=True)
class ClinicalEntry:
    """One judged design.

    Attributes
    ----------
    label : str
        e.g. ``"rank 1"``, ``"rank 1 sized"``, ``"best 7"``.
    sites : tuple of int
    verdict : Verdict
    sigma_min : float or None
        Of the manipulation map over the pressure ranges (commensurate).
    box_fraction, peak_skin_kpa, squeeze : float
    verified : bool or None
        The claimed box checked on the nonlinear model (``None``: not checked).
    """

    label: str
    sites: tuple[int, ...]
    verdict: Verdict
    sigma_min: float | None
    box_fraction: float
    peak_skin_kpa: float
    squeeze: float
    verified: bool | None = None

    def key(self) -> tuple[float, ...]:
        rows = self.verdict.rows
        margins = [r.margin for r in rows if r.requirement.startswith(("correction", "sustained",
                                                                      "squeeze"))]  # fmt: skip
        return (
            float(self.verdict.passed),
            float(sum(r.passed for r in rows)),
            float(min(max(m, -10.0) for m in margins)) if margins else 0.0,
            float(self.sigma_min or 0.0),
        )

    def as_record(self, site_ids: Sequence[str]) -> dict[str, Any]:
        return {
            "label": self.label,
            "sites": [site_ids[i] for i in self.sites],
            "meets_requirements": self.verdict.passed,
            "statement": self.verdict.statement(),
            "box_fraction": round(self.box_fraction, 6),
            "peak_skin_pressure_kpa": round(self.peak_skin_kpa, 4),
            "squeeze_ratio": round(self.squeeze, 4),
            "sigma_min": self.sigma_min,
            "verified_on_nonlinear_model": self.verified,
            "verdict": self.verdict.as_record(),
        }


@dataclass(frozen=True)
class ClinicalRanking:
    """The judged designs, best first, with what fails and the nearest relaxations."""

    entries: tuple[ClinicalEntry, ...]
    relaxations: tuple[str, ...]
    bound_notes: tuple[str, ...]

    @property
    def best(self) -> ClinicalEntry:
        return self.entries[0]

    def statement(self) -> str:
        """``meets the requirements`` only when the best design passes them all."""
        b = self.best
        if b.verdict.passed:
            return f"{b.label} meets the requirements"
        text = f"no design meets the requirements; best ({b.label}): {b.verdict.statement()}"
        if self.relaxations:
            text += "; nearest relaxations: " + "; ".join(self.relaxations)
        return text

    def as_record(self, site_ids: Sequence[str]) -> dict[str, Any]:
        return {
            "statement": self.statement(),
            "meets_requirements": self.best.verdict.passed,
            "relaxations": list(self.relaxations),
            "on_bounds": list(self.bound_notes),
            "designs": [e.as_record(site_ids) for e in self.entries],
        }


def sized_mechanism(problem: SynthesisProblem, sized: SizedLayout) -> Mechanism:
    """The mechanism of a size-synthesised layout: scaled (and ring-interpolated) actuators,
    chosen standoffs and, when chosen, the regulator's pressure range."""
    idx = np.asarray(sized.sites, dtype=int)
    sub = problem.sites.subset(idx)
    acts = design_actuators(problem, idx, sized.radius_m, sized.thickness_m, sized.ring_c4_pa)
    return replace(
        sub,
        actuators=acts,
        disc_radius_m=np.asarray(sized.radius_m, float),
        thickness_m=np.asarray(sized.thickness_m, float),
        standoff_m=np.asarray(sized.standoff_m, float),
        mounts_m=sub.points_m - np.asarray(sized.standoff_m)[:, None] * sub.axes,
        p_min_pa=sub.p_min_pa if sized.p_min_pa is None else float(sized.p_min_pa),
        p_max_pa=sub.p_max_pa if sized.p_max_pa is None else float(sized.p_max_pa),
    )


def _entry(label: str, sites: tuple[int, ...], mech: Mechanism, verify: bool) -> ClinicalEntry:
    from ..analysis import analyze_mechanism

    a = analyze_mechanism(mech, verify=verify).grasp
    assert a.verdict is not None
    op = a.operating
    skin = op.skin_pressure_pa if op.skin_pressure_pa is not None else op.pressures_pa
    weight = mech.head_mass_kg * 9.80665
    sigma = None if a.manipulability is None else float(a.manipulability.sigma_min)
    return ClinicalEntry(
        label,
        sites,
        a.verdict,
        sigma,
        float(a.reach.fraction) if a.reach is not None else 0.0,
        float(np.max(skin)) / 1e3,
        float(np.sum(op.normal_forces_n)) / weight,
        None if not verify else (a.verification is not None and a.verification.all_reached),
    )


def _relaxations(best: ClinicalEntry, req: ClinicalRequirements, p_min_pa: float) -> list[str]:
    out = []
    for r in best.verdict.failing:
        if r.requirement == "sustained skin pressure" and p_min_pa / 1e3 >= r.limit:
            out.append(
                f"a skin-pressure limit of {r.value:.3g} kPa (asked {r.limit:.3g}); an IAB presses "
                f"the skin with its gauge pressure, so its floor ({p_min_pa / 1e3:.3g} kPa) must "
                f"stay below the limit"
            )
        elif r.requirement == "sustained skin pressure":
            # the floor is below the limit: the hold itself needs the pressure
            out.append(
                f"a skin-pressure limit of {r.value:.3g} kPa (asked {r.limit:.3g}); the floor "
                f"({p_min_pa / 1e3:.3g} kPa) is below the limit, so the hold itself needs the "
                f"pressure ({r.limited_by}): more or larger IABs under the head, or a support "
                f"carrying its weight"
            )
        elif r.requirement.startswith("squeeze"):
            out.append(f"a squeeze limit of {r.value:.3g} × the weight (asked {r.limit:.3g})")
        elif r.requirement.startswith("correction box") and r.value < 1e-3:
            out.append(
                f"no correction is reachable from this hold ({r.limited_by}): a larger cone "
                f"margin, a softer support or more pressure room above the floor"
            )
        elif r.requirement.startswith("correction box"):
            frac = max(r.value, 0.0)
            t = 1e3 * float(np.max(req.box_half_widths[:3])) * frac
            a = math.degrees(float(np.max(req.box_half_widths[3:]))) * frac
            out.append(
                f"a correction box {frac:.3g} × the asked one (±{t:.2g} mm / ±{a:.2g} deg; "
                f"{r.limited_by})"
            )
        elif r.requirement.startswith("holding stiffness"):
            out.append(f"{r.requirement}: allow {r.value:.3g} {r.unit} (asked {r.limit:.3g})")
        elif r.requirement.startswith("hold"):
            out.append(f"the hold fails ({r.limited_by}): a lower cone margin or more sites")
    return out


def _bound_note(label: str, what: str, count: str, side: str, bound: str) -> str:
    return f"{label}: {count}{what} on the {side} bound {bound}"


def bound_notes(problem: SynthesisProblem, sized: Sequence[SizedLayout]) -> list[str]:
    """Design variables that sit on their synthesis bounds (the optimum may lie beyond them):
    radii, thicknesses, standoffs (per IAB), the ring stiffness and the pressure floor and
    ceiling (per layout)."""
    notes = []
    per_iab = {"radius": problem.radius_range_m, "thickness": problem.thickness_range_m}
    if problem.standoff_range_m is not None:
        per_iab["standoff"] = problem.standoff_range_m
    plural = {"radius": "radii", "thickness": "thicknesses", "standoff": "standoffs"}
    for k, s in enumerate(sized, 1):
        label = f"rank {k} sized"
        values = {"radius": s.radius_m, "thickness": s.thickness_m, "standoff": s.standoff_m}
        for name, (lo, hi) in per_iab.items():
            v = np.asarray(values[name], float)
            tol = BOUND_TOL * (hi - lo)
            at_hi, at_lo = int(np.sum(v >= hi - tol)), int(np.sum(v <= lo + tol))
            if at_hi:
                notes.append(
                    _bound_note(label, plural[name], f"{at_hi} of {v.size} ", "upper",
                                f"{hi * 1e3:.3g} mm")
                )  # fmt: skip
            if at_lo:
                notes.append(
                    _bound_note(label, plural[name], f"{at_lo} of {v.size} ", "lower",
                                f"{lo * 1e3:.3g} mm")
                )  # fmt: skip
        scalars = []
        if problem.ring_c4_range_pa is not None and s.ring_c4_pa is not None:
            # log-spaced variable: the tolerance is 1 % of the range in log C4
            lo, hi = (math.log(v) for v in problem.ring_c4_range_pa)
            scalars.append(("ring stiffness C4", math.log(float(s.ring_c4_pa[0])), lo, hi,
                            lambda v: f"{math.exp(v) / 1e6:.3g} MPa"))  # fmt: skip
        for name, rng, val in (
            ("pressure floor", problem.pressure_min_range_pa, s.p_min_pa),
            ("pressure ceiling", problem.pressure_max_range_pa, s.p_max_pa),
        ):
            if rng is not None and val is not None:
                scalars.append((name, float(val), rng[0], rng[1], lambda v: f"{v / 1e3:.3g} kPa"))
        for name, x, lo, hi, fmt in scalars:
            tol = BOUND_TOL * (hi - lo)
            if x >= hi - tol:
                notes.append(_bound_note(label, name, "", "upper", fmt(hi)))
            elif x <= lo + tol:
                notes.append(_bound_note(label, name, "", "lower", fmt(lo)))
    return notes


def rank_designs(
    problem: SynthesisProblem,
    designs: Sequence[tuple[str, tuple[int, ...], Mechanism]],
    with_supports: Callable[[Mechanism], Mechanism] | None = None,
    sized: Sequence[SizedLayout] = (),
    progress: Callable[[str, int, int], None] | None = None,
    refine: Callable[[list[str]], Sequence[tuple[str, tuple[int, ...], Mechanism]]] | None = None,
) -> ClinicalRanking:
    """Judge ``designs`` (label, sites, mechanism) by their requirements and rank them.

    ``with_supports`` adds the candidate set's passive supports to each design. ``refine``
    returns, given the labels best first, further designs derived from them (the best one's
    supports at their stiffness and area bounds), which are judged and ranked with the rest. The best
    design is then verified on the nonlinear contact model.
    """
    add = with_supports or (lambda m: m)
    todo = [(lab, sites, add(m)) for lab, sites, m in designs]
    entries = []
    for j, (label, sites, mech) in enumerate(todo):
        entries.append(_entry(label, sites, mech, verify=False))
        if progress:
            progress("requirements", j + 1, len(todo) + 1)
    entries.sort(key=lambda e: e.key(), reverse=True)
    if refine is not None:
        extra = list(refine([e.label for e in entries]))
        for j, (label, sites, mech) in enumerate(extra):
            entries.append(_entry(label, sites, mech, verify=False))
            if progress:
                progress("supports sized", j + 1, len(extra))
        todo += extra
        entries.sort(key=lambda e: e.key(), reverse=True)
    best_label = entries[0].label
    best_mech = next(m for lab, _, m in todo if lab == best_label)
    entries[0] = _entry(best_label, entries[0].sites, best_mech, verify=True)
    if progress:
        progress("requirements", len(designs) + 1, len(designs) + 1)
    req = best_mech.requirements or ClinicalRequirements()
    relax = [] if entries[0].verdict.passed else _relaxations(entries[0], req, best_mech.p_min_pa)
    return ClinicalRanking(tuple(entries), tuple(relax), tuple(bound_notes(problem, sized)))
