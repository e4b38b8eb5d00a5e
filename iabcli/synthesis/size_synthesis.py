"""Size synthesis: each IAB's disc radius, wall thickness and (optionally) standoff within the
allowed ranges, optimising the objective subject to the requirements (scipy, seeded).

Sizes enter through the actuator model. Membrane theory (docs/architecture.md, "Modelling decisions": membrane) makes the
response of a disc of radius ``a`` and thickness ``H`` of a material of modulus ``μ`` a function
of dimensionless groups only: with ``p̂ = P a/(μ H)`` and ``ŝ = s/a``,

    F_n = μ H a · F̂(p̂, ŝ),    c = a · ĉ(p̂, ŝ).

So one IAB's model at ``(a₀, H₀)`` gives every other size (:class:`ScaledActuator`):
``F(P, s) = (H a)/(H₀ a₀) · F₀(P a H₀/(a₀ H), s a₀/a)``, ``∂F/∂P = (a/a₀)² ∂F₀/∂P``,
``−∂F/∂s = (H/H₀) k₀``, ``c = (a/a₀) c₀`` (all at the mapped arguments).

The optimiser is :func:`scipy.optimize.minimize` (Powell, bounded, derivative-free) from the
layout's own sizes and ``starts − 1`` further starts drawn by ``numpy.random.default_rng(seed)``;
every evaluation runs the screening tests and, when the head must be held, the exact hold SOCP;
the point each run returns is then checked with every exact test (closure, correction box) before
it is accepted, so the returned sizes meet every requirement. Same seed, same answer.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from scipy.optimize import minimize

from .exact import evaluate_exact
from .problem import SynthesisProblem, site_tables
from .screening import FEASIBLE, SURVIVOR, screen


@dataclass(frozen=True)
class ScaledActuator:
    """An actuator of disc radius ``radius_m`` and thickness ``thickness_m`` obtained from a
    ``base`` model of size ``(base_radius_m, base_thickness_m)`` by membrane similarity
    (module docs). Same material; vectorised like the base."""

    base: object
    base_radius_m: float
    base_thickness_m: float
    radius_m: float
    thickness_m: float

    def _args(self, p, s):
        ra = self.radius_m / self.base_radius_m
        rh = self.thickness_m / self.base_thickness_m
        return np.asarray(p, float) * ra / rh, np.asarray(s, float) / ra, ra, rh

    def normal_force_n(self, pressure_pa, standoff_m):
        p0, s0, ra, rh = self._args(pressure_pa, standoff_m)
        return ra * rh * self.base.normal_force_n(p0, s0)

    def force_gain_n_per_pa(self, pressure_pa, standoff_m):
        p0, s0, ra, _ = self._args(pressure_pa, standoff_m)
        return ra * ra * self.base.force_gain_n_per_pa(p0, s0)

    def normal_stiffness_n_per_m(self, pressure_pa, standoff_m):
        p0, s0, _, rh = self._args(pressure_pa, standoff_m)
        return rh * self.base.normal_stiffness_n_per_m(p0, s0)

    def contact_radius_m(self, pressure_pa, standoff_m):
        p0, s0, ra, _ = self._args(pressure_pa, standoff_m)
        return ra * self.base.contact_radius_m(p0, s0)


def scaled_actuator(base, base_radius_m, base_thickness_m, radius_m, thickness_m):
    """The actuator of another size: the base model's own ``scaled`` method when it has one
    (the tabulated membrane model may), else :class:`ScaledActuator`."""
    if hasattr(base, "scaled"):
        return base.scaled(radius_m, thickness_m)
    if isinstance(base, ScaledActuator):
        return ScaledActuator(
            base.base, base.base_radius_m, base.base_thickness_m, radius_m, thickness_m
        )
    return ScaledActuator(
        base, float(base_radius_m), float(base_thickness_m), float(radius_m), float(thickness_m)
    )


@dataclass(frozen=True)
class SizedLayout:
    """Sizes chosen for one layout.

    Attributes
    ----------
    sites : tuple of int
    radius_m, thickness_m, standoff_m : ndarray (k,)
        Chosen sizes [m] (standoff unchanged unless a standoff range is given).
    score_before, score_after : float
        Objective at the nominal sizes and at the chosen ones (larger is better).
    metrics : dict
        Screening and exact metrics at the chosen sizes.
    evaluations : int
    seed : int
    """

    sites: tuple[int, ...]
    radius_m: np.ndarray
    thickness_m: np.ndarray
    standoff_m: np.ndarray
    score_before: float
    score_after: float
    metrics: dict = field(default_factory=dict)
    evaluations: int = 0
    seed: int = 0


class _SizeObjective:
    def __init__(self, problem: SynthesisProblem, subset):
        self.idx = np.asarray(subset, dtype=int)
        sub = problem.sites.subset(self.idx)
        k = self.idx.size
        self.problem = replace(
            problem,
            sites=sub,
            regions=tuple(problem.regions[i] for i in self.idx),
            mirror=np.arange(k),
            count_min=1,
            count_max=k,
        )
        self.base = sub.actuators
        self.r0, self.h0, self.s0 = sub.disc_radius_m, sub.thickness_m, sub.standoff_m
        self.ranges = [problem.radius_range_m, problem.thickness_range_m]
        standoff_range = problem.standoff_range_m
        self.sized_standoff = standoff_range is not None
        if standoff_range is not None:
            self.ranges.append(standoff_range)
        self.k = k
        self.evaluations = 0

    def sizes(self, x):
        x = np.clip(np.asarray(x, float).reshape(len(self.ranges), self.k), 0.0, 1.0)
        vals = [lo + xi * (hi - lo) for xi, (lo, hi) in zip(x, self.ranges, strict=False)]
        r, h = vals[0], vals[1]
        s = vals[2] if self.sized_standoff else self.s0
        return r, h, s

    def x_of(self, r, h, s):
        vals = [r, h] + ([s] if self.sized_standoff else [])
        x = [
            (v - lo) / max(hi - lo, 1e-300) for v, (lo, hi) in zip(vals, self.ranges, strict=False)
        ]
        return np.clip(np.concatenate(x), 0.0, 1.0)

    def evaluate(self, r, h, s, full: bool = True):
        """(feasible, score, metrics) of the layout with sizes r, h, s.

        ``full=False`` (inside the optimiser) runs the screening tests and the exact gravity
        hold only; closure and the workspace LP — the costly exact tests — are run on the
        points the optimiser returns (``full=True``) before they are accepted.
        """
        self.evaluations += 1
        acts = tuple(
            scaled_actuator(b, r0, h0, ri, hi)
            for b, r0, h0, ri, hi in zip(self.base, self.r0, self.h0, r, h, strict=False)
        )
        t = site_tables(self.problem, actuators=acts, standoff_m=s)
        sc = screen(self.problem, t, np.arange(self.k)[None, :])
        base = {
            "sigma_min": float(sc.sigma_min[0]),
            "isotropy": float(sc.isotropy[0]),
            "yoshikawa": float(sc.yoshikawa[0]),
            "sigma_trans_mm": float(sc.sigma_trans_m[0] * 1e3),
            "sigma_rot_deg": float(np.degrees(sc.sigma_rot_rad[0])),
        }
        if sc.status[0] != SURVIVOR:
            return False, float("-inf"), base
        problem = self.problem if full else self._cheap
        # exact tests on the sized actuators: the sub-problem's sites carry the nominal models
        ex = evaluate_exact(problem, t, np.arange(self.k), float(sc.score[0]), acts, s)
        base.update(ex.metrics)
        return ex.status == FEASIBLE, float(ex.score), base

    @property
    def _cheap(self):
        req = self.problem.requirements
        hold = "gravity" if req.needs_gravity else "none"
        return replace(self.problem, requirements=replace(req, hold=hold, workspace=False))

    def __call__(self, x):
        try:
            feasible, score, _ = self.evaluate(*self.sizes(x), full=False)
        except ValueError:  # sizes that take the actuator model outside its domain
            return 1e6
        return -score if feasible and np.isfinite(score) else 1e6


def size_synthesis(
    problem: SynthesisProblem, subset, seed: int = 0, starts: int = 3, max_evaluations: int = 600
) -> SizedLayout:
    """Choose sizes for the layout ``subset`` (k,) to maximise the objective (module docs).

    Parameters
    ----------
    problem : SynthesisProblem
    subset : sequence of int
        Site indices of the layout.
    seed : int
        Seed of the extra starting points.
    starts : int
        Starting points (the first is the layout's own sizes).
    max_evaluations : int
        Objective evaluations per start.

    Returns
    -------
    SizedLayout
        The best feasible sizes found (the nominal ones if nothing better is feasible).
    """
    obj = _SizeObjective(problem, subset)
    r0 = np.clip(obj.r0, *problem.radius_range_m)
    h0 = np.clip(obj.h0, *problem.thickness_range_m)
    s0 = obj.s0 if problem.standoff_range_m is None else np.clip(obj.s0, *problem.standoff_range_m)
    ok0, score0, m0 = obj.evaluate(obj.r0, obj.h0, obj.s0)
    rng = np.random.default_rng(seed)
    d = len(obj.ranges) * obj.k
    x_starts = [obj.x_of(r0, h0, s0)] + [
        rng.uniform(0.0, 1.0, d) for _ in range(max(starts, 1) - 1)
    ]
    best = (score0 if ok0 else float("-inf"), obj.r0, obj.h0, obj.s0, m0)
    # the peak-pressure objective is a bisection of hold problems: a quarter of the budget
    budget = int(max_evaluations) // (4 if problem.objective == "peak_pressure" else 1)
    for x0 in x_starts:
        res = minimize(
            obj,
            x0,
            method="Powell",
            bounds=[(0.0, 1.0)] * d,
            options={"maxfev": max(budget, 10), "xtol": 1e-3, "ftol": 1e-7},
        )
        r, h, s = obj.sizes(res.x)
        try:
            ok, score, metrics = obj.evaluate(r, h, s)
        except ValueError:
            continue
        if ok and score > best[0] + 1e-15:
            best = (score, r, h, s, metrics)
    score, r, h, s, metrics = best
    return SizedLayout(
        tuple(int(i) for i in obj.idx),
        np.asarray(r, float),
        np.asarray(h, float),
        np.asarray(s, float),
        float(score0) if ok0 else float("-inf"),
        float(score),
        metrics,
        obj.evaluations,
        int(seed),
    )
