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

import math
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.optimize import minimize

from .batched import METHODS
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

    def _call(self, method: str, pressure_pa, standoff_m):
        """The base model's ``method`` at the mapped arguments times its similarity factor (the
        factors of :data:`~.batched.METHODS`, which the grouped evaluation applies too)."""
        p0, s0, ra, rh = self._args(pressure_pa, standoff_m)
        return METHODS[method](ra, rh) * getattr(self.base, method)(p0, s0)

    def normal_force_n(self, pressure_pa, standoff_m):
        return self._call("normal_force_n", pressure_pa, standoff_m)

    def force_gain_n_per_pa(self, pressure_pa, standoff_m):
        return self._call("force_gain_n_per_pa", pressure_pa, standoff_m)

    def normal_stiffness_n_per_m(self, pressure_pa, standoff_m):
        return self._call("normal_stiffness_n_per_m", pressure_pa, standoff_m)

    def contact_radius_m(self, pressure_pa, standoff_m):
        return self._call("contact_radius_m", pressure_pa, standoff_m)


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
    ring_c4_pa : ndarray (k,) or None
        Ring stiffness of each IAB [Pa] when the problem has a ring family (chosen, one value
        for the layout, if the problem sizes it; else each site's nominal).
    p_min_pa, p_max_pa : float or None
        The regulator's pressure range [Pa] when chosen (else the sites' own).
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
    ring_c4_pa: np.ndarray | None = None
    p_min_pa: float | None = None
    p_max_pa: float | None = None


@dataclass(frozen=True)
class _Design:
    """One point of the design space (sizes of the ``k`` IABs and the layout-wide values)."""

    radius_m: np.ndarray
    thickness_m: np.ndarray
    standoff_m: np.ndarray
    ring_c4_pa: np.ndarray | None
    p_min_pa: float
    p_max_pa: float


def design_actuators(problem: SynthesisProblem, subset, radius_m, thickness_m, ring_c4_pa=None):
    """The actuator models of the IABs ``subset`` at the given sizes (and ring stiffnesses, with
    the problem's ring family): similarity scaling of each site's own table, or of the family's
    table at each ring stiffness (one interpolated table per distinct value, shared)."""
    idx = np.asarray(subset, dtype=int)
    sub = problem.sites.subset(idx)
    if ring_c4_pa is None or problem.ring_family is None:
        return tuple(
            scaled_actuator(b, r0, h0, r, h)
            for b, r0, h0, r, h in zip(
                sub.actuators, sub.disc_radius_m, sub.thickness_m, radius_m, thickness_m,
                strict=True,
            )
        )  # fmt: skip
    fam = problem.ring_family
    bases: dict[float, object] = {}
    out = []
    for r, h, c4 in zip(radius_m, thickness_m, ring_c4_pa, strict=True):
        base = bases.get(float(c4))
        if base is None:
            base = bases[float(c4)] = fam.at(float(c4))
        out.append(ScaledActuator(base, fam.radius_m, fam.thickness_m, float(r), float(h)))
    return tuple(out)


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
            site_ring_c4_pa=(
                None if problem.site_ring_c4_pa is None else problem.site_ring_c4_pa[self.idx]
            ),
        )
        self.full_problem = problem
        self.r0, self.h0, self.s0 = sub.disc_radius_m, sub.thickness_m, sub.standoff_m
        self.c40 = self.problem.site_ring_c4_pa if problem.ring_family is not None else None
        self.p0 = (float(sub.p_min_pa), float(sub.p_max_pa))
        # blocks of the unit-cube vector: per-IAB (k values) then layout-wide (one value)
        self.blocks: list[tuple[str, int, tuple[float, float]]] = [
            ("radius", k, problem.radius_range_m),
            ("thickness", k, problem.thickness_range_m),
        ]
        if problem.standoff_range_m is not None:
            self.blocks.append(("standoff", k, problem.standoff_range_m))
        if problem.ring_c4_range_pa is not None:
            lo, hi = problem.ring_c4_range_pa
            self.blocks.append(("ring_c4", 1, (math.log(lo), math.log(hi))))  # log-spaced
        if problem.pressure_min_range_pa is not None:
            self.blocks.append(("pressure_min", 1, problem.pressure_min_range_pa))
        if problem.pressure_max_range_pa is not None:
            self.blocks.append(("pressure_max", 1, problem.pressure_max_range_pa))
        self.k = k
        self.dim = sum(n for _, n, _ in self.blocks)
        self.evaluations = 0
        # the optimiser's values by point: Powell's line searches ask for about a quarter of
        # their points again, and the objective is a pure function of the point
        self._values: dict[bytes, float] = {}

    @property
    def ranges(self):
        return [rng for _, _, rng in self.blocks]

    def nominal(self) -> _Design:
        return _Design(self.r0, self.h0, self.s0, self.c40, *self.p0)

    def design(self, x) -> _Design:
        x = np.clip(np.asarray(x, float), 0.0, 1.0)
        vals: dict[str, np.ndarray] = {}
        pos = 0
        for name, n, (lo, hi) in self.blocks:
            vals[name] = lo + x[pos : pos + n] * (hi - lo)
            pos += n
        c4 = self.c40
        if "ring_c4" in vals:  # exp(ln C4) clipped: the bounds exactly, not to rounding
            lo, hi = self.full_problem.ring_c4_range_pa  # type: ignore[misc]
            c4 = np.full(self.k, float(np.clip(np.exp(vals["ring_c4"][0]), lo, hi)))
        return _Design(
            vals["radius"],
            vals["thickness"],
            vals.get("standoff", self.s0),
            c4,
            float(vals["pressure_min"][0]) if "pressure_min" in vals else self.p0[0],
            float(vals["pressure_max"][0]) if "pressure_max" in vals else self.p0[1],
        )

    def x_of(self, d: _Design):
        parts = []
        for name, _n, (lo, hi) in self.blocks:
            v = {
                "radius": d.radius_m,
                "thickness": d.thickness_m,
                "standoff": d.standoff_m,
                "ring_c4": None if d.ring_c4_pa is None else np.log(d.ring_c4_pa[:1]),
                "pressure_min": np.array([d.p_min_pa]),
                "pressure_max": np.array([d.p_max_pa]),
            }[name]
            v = np.asarray(v, float)
            parts.append(np.clip((v - lo) / max(hi - lo, 1e-300), 0.0, 1.0))
        return np.concatenate(parts)

    def clipped(self, d: _Design) -> _Design:
        """The design moved into the ranges (a start point)."""
        return self.design(self.x_of(d))

    def evaluate(self, d: _Design, full: bool = True):
        """(feasible, score, metrics) of the layout with design ``d``.

        ``full=False`` (inside the optimiser) runs the screening tests and the exact gravity
        hold only; closure and the workspace LP — the costly exact tests — are run on the
        points the optimiser returns (``full=True``) before they are accepted.
        """
        self.evaluations += 1
        if not d.p_min_pa < d.p_max_pa:
            return False, float("-inf"), {}
        acts = design_actuators(
            self.problem, np.arange(self.k), d.radius_m, d.thickness_m, d.ring_c4_pa
        )
        problem = self.problem
        if (d.p_min_pa, d.p_max_pa) != self.p0:
            problem = replace(
                problem, sites=replace(problem.sites, p_min_pa=d.p_min_pa, p_max_pa=d.p_max_pa)
            )
        t = site_tables(problem, actuators=acts, standoff_m=d.standoff_m)
        sc = screen(problem, t, np.arange(self.k)[None, :])
        base = {
            "sigma_min": float(sc.sigma_min[0]),
            "isotropy": float(sc.isotropy[0]),
            "yoshikawa": float(sc.yoshikawa[0]),
            "sigma_trans_mm": float(sc.sigma_trans_m[0] * 1e3),
            "sigma_rot_deg": float(np.degrees(sc.sigma_rot_rad[0])),
        }
        if sc.status[0] != SURVIVOR:
            return False, float("-inf"), base
        if not full:
            req = problem.requirements
            hold = "gravity" if req.needs_gravity else "none"
            problem = replace(problem, requirements=replace(req, hold=hold, workspace=False))
        # exact tests on the sized actuators: the sub-problem's sites carry the nominal models
        ex = evaluate_exact(problem, t, np.arange(self.k), float(sc.score[0]), acts, d.standoff_m)
        base.update(ex.metrics)
        return ex.status == FEASIBLE, float(ex.score), base

    def __call__(self, x):
        key = np.asarray(x, dtype=float).tobytes()
        if key in self._values:
            self.evaluations += 1  # counted as an evaluation the optimiser asked for
            return self._values[key]
        try:
            feasible, score, _ = self.evaluate(self.design(x), full=False)
            value = -score if feasible and np.isfinite(score) else 1e6
        except ValueError:  # sizes that take the actuator model outside its domain
            value = 1e6
        self._values[key] = value
        return value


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
    nominal = obj.nominal()
    try:
        ok0, score0, m0 = obj.evaluate(nominal)
    except ValueError:  # the nominal sizes outside the (family's) tables
        ok0, score0, m0 = False, float("-inf"), {}
    rng = np.random.default_rng(seed)
    x_starts = [obj.x_of(nominal)] + [
        rng.uniform(0.0, 1.0, obj.dim) for _ in range(max(starts, 1) - 1)
    ]
    best = (score0 if ok0 else float("-inf"), nominal, m0)
    # the peak-pressure objective is a bisection of hold problems: a quarter of the budget
    budget = int(max_evaluations) // (4 if problem.objective == "peak_pressure" else 1)
    for x0 in x_starts:
        res = minimize(
            obj,
            x0,
            method="Powell",
            bounds=[(0.0, 1.0)] * obj.dim,
            options={"maxfev": max(budget, 10), "xtol": 1e-3, "ftol": 1e-7},
        )
        d = obj.design(res.x)
        try:
            ok, score, metrics = obj.evaluate(d)
        except ValueError:
            continue
        if ok and score > best[0] + 1e-15:
            best = (score, d, metrics)
    score, d, metrics = best
    return SizedLayout(
        tuple(int(i) for i in obj.idx),
        np.asarray(d.radius_m, float),
        np.asarray(d.thickness_m, float),
        np.asarray(d.standoff_m, float),
        float(score0) if ok0 else float("-inf"),
        float(score),
        metrics,
        obj.evaluations,
        int(seed),
        None if d.ring_c4_pa is None else np.asarray(d.ring_c4_pa, float),
        float(d.p_min_pa) if problem.pressure_min_range_pa is not None else None,
        float(d.p_max_pa) if problem.pressure_max_range_pa is not None else None,
    )
