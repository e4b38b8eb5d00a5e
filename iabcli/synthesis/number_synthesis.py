"""Number synthesis: the smallest number of IABs meeting the requirements, the layouts that
achieve it, and a certificate that no smaller number does (docs/synthesis.md).

For each count ``k = 1, 2, …``:

1. a *bound* may exclude every ``k``-subset at once (each IAB is one pressure input, so
   ``rank M ≤ k``; the contact normals of all sites together span only ``r`` twist directions;
   force closure needs ≥ 7 frictionless or ≥ 3 point contacts);
2. otherwise every subset is screened in numpy (chunks of colex ranks, mirror images pruned
   when the problem is mirror symmetric, each canonical subset standing for its image);
3. the survivors are checked exactly (SOCP / LP), best screening score first, until — at the
   first feasible count — ``keep`` feasible layouts are certainly the best (``1`` at larger
   counts, for the Pareto front), or until none is left (the count is then certified
   infeasible: every subset was excluded by a named test).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from math import comb
from typing import Any

import numpy as np

from ..grasp.contact_model import ContactModel
from .exact import ExactResult, evaluate_exact
from .executors import SerialExecutor
from .problem import SiteTables, SynthesisProblem, mirror_symmetric, site_tables
from .screening import FEASIBLE, STATUS_NAMES, SURVIVOR, screen
from .subsets import binomial_table, canonical_mask, chunks, unrank

#: Subsets per screening task (independent of the executor, so results never depend on it).
CHUNK_SIZE = 16384
#: Survivors per exact-check task, and tasks per wave (stopping is decided after each wave).
EXACT_BATCH = 16
EXACT_WAVE = 4
#: Best survivors each screening task returns; the others are
#: only summarised (count, best score) and, if ever needed, checked inside a certification task.
TOP_PER_CHUNK = 64
#: Resolution of the peak-pressure bisection [Pa] (also the tolerance of its ranking).
PEAK_TOL_PA = 25.0

_TABLES: dict = {}


def tables_for(problem: SynthesisProblem) -> SiteTables:
    """Site tables of ``problem``, cached per process (workers rebuild them once)."""
    key = problem.key
    t = _TABLES.get(key)
    if t is None:
        if len(_TABLES) > 8:
            _TABLES.clear()
        t = _TABLES[key] = site_tables(problem)
    return t


@dataclass(frozen=True)
class ScreenChunk:
    """What one screening task returns: weighted status counts and its best survivors.

    Only the ``top`` best survivors (score, then rank) travel back, so memory stays bounded
    however large the candidate space; ``cut`` is the best score among the others.
    """

    screened: int
    counts: dict
    ranks: np.ndarray
    scores: np.ndarray
    weights: np.ndarray
    survivors: int
    survivor_weight: int
    cut: float


def _screen_subsets(problem: SynthesisProblem, k, start, stop, prune):
    t = tables_for(problem)
    table = binomial_table(problem.n, k)
    ranks = np.arange(start, stop, dtype=np.int64)
    subs = unrank(ranks, problem.n, k, table)
    if prune:
        canon, weight = canonical_mask(subs, ranks, problem.mirror, table)
        subs, ranks, weight = subs[canon], ranks[canon], weight[canon]
    else:
        weight = np.ones(ranks.size, dtype=np.int64)
    sc = screen(problem, t, subs)
    counts = {
        STATUS_NAMES[int(c)]: int(weight[sc.status == c].sum())
        for c in np.unique(sc.status)
        if c != SURVIVOR
    }
    keep = sc.status == SURVIVOR
    r, sco, w, sb = ranks[keep], sc.score[keep], weight[keep], subs[keep]
    order = np.lexsort((r, -sco))
    return t, int(ranks.size), counts, r[order], sco[order], w[order], sb[order]


def screen_chunk(problem: SynthesisProblem, task) -> ScreenChunk:
    """Screening task ``(k, start, stop, prune, top)``: subsets of colex ranks ``[start, stop)``."""
    k, start, stop, prune, top = task
    _, screened, counts, r, sco, w, _ = _screen_subsets(problem, k, start, stop, prune)
    cut = float(sco[top]) if r.size > top else float("-inf")
    return ScreenChunk(
        screened, counts, r[:top], sco[:top], w[:top], int(r.size), int(w.sum()), cut
    )


@dataclass(frozen=True)
class CertifyChunk:
    """What one certification task returns: exact verdicts of the survivors past its top list."""

    counts: dict
    checked: int
    feasible: list  # (score, rank, weight, metrics) of its best feasible layouts
    feasible_weight: int


def certify_chunk(problem: SynthesisProblem, task) -> CertifyChunk:
    """Certification task ``(k, start, stop, prune, top, want)``: screen the chunk again and
    check exactly every survivor after its ``top`` best (those were checked by the caller)."""
    k, start, stop, prune, top, want = task
    t, _, _, r, sco, w, sb = _screen_subsets(problem, k, start, stop, prune)
    counts: dict = {}
    feas = []
    fw = 0
    for j in range(top, r.size):
        res = evaluate_exact(problem, t, sb[j], float(sco[j]))
        if res.status == FEASIBLE:
            feas.append((res.score, int(r[j]), int(w[j]), res.metrics))
            fw += int(w[j])
        else:
            name = STATUS_NAMES[res.status]
            counts[name] = counts.get(name, 0) + int(w[j])
    feas.sort(key=lambda x: (-x[0], x[1]))
    return CertifyChunk(counts, max(0, r.size - top), feas[:want], fw)


def exact_chunk(problem: SynthesisProblem, task) -> list[ExactResult]:
    """Exact-check task ``(k, ranks, scores)``."""
    k, ranks, scores = task
    t = tables_for(problem)
    subs = unrank(np.asarray(ranks), problem.n, k, binomial_table(problem.n, k))
    return [evaluate_exact(problem, t, s, float(sc)) for s, sc in zip(subs, scores, strict=False)]


@dataclass(frozen=True)
class Layout:
    """A layout that meets the requirements.

    Attributes
    ----------
    sites : tuple of int
        Site indices (ascending).
    mirror : tuple of int or None
        The mirror-image layout (equally good), if different.
    score : float
        Objective (larger is better; minus the peak pressure in Pa for ``peak_pressure``).
    metrics : dict
    """

    sites: tuple[int, ...]
    mirror: tuple[int, ...] | None
    score: float
    metrics: dict


@dataclass(frozen=True)
class CountRecord:
    """What was established about all ``k``-subsets.

    Attributes
    ----------
    count : int
    subsets : int
        ``C(n, k)``.
    bound : str or None
        If set, the reason no ``k``-subset can meet the requirements (nothing enumerated).
    screened : int
        Subsets evaluated in numpy (mirror representatives when pruning).
    excluded : dict
        Test name → number of subsets it excluded (mirror images counted).
    feasible : int
        Subsets found to meet the requirements (mirror images counted).
    unchecked : int
        Survivors of the screening not checked exactly (left once the best were certain).
    complete : bool
        Every subset was classified (``Σ excluded + feasible = subsets``).
    best : Layout or None
    """

    count: int
    subsets: int
    bound: str | None
    screened: int
    excluded: dict
    feasible: int
    unchecked: int
    complete: bool
    best: Layout | None = None

    def as_dict(self, site_ids=None) -> dict:
        d: dict[str, Any] = {
            "count": self.count,
            "subsets": self.subsets,
            "bound": self.bound,
            "screened": self.screened,
            "excluded": dict(self.excluded),
            "feasible": self.feasible,
            "unchecked": self.unchecked,
            "complete": self.complete,
        }
        if self.best is not None:
            d["best_sites"] = (
                [site_ids[i] for i in self.best.sites]
                if site_ids is not None
                else list(self.best.sites)
            )
            d["best_score"] = self.best.score
        return d


@dataclass(frozen=True)
class Certificate:
    """Why no smaller number of IABs meets the requirements.

    Attributes
    ----------
    min_iabs : int or None
        ``None``: no count up to the search limit works.
    records : tuple of CountRecord
        One per count examined, ascending (each below ``min_iabs`` is ``complete`` or bounded).
    global_bound : str or None
        A reason that *no* number of IABs works (e.g. all sites' normals span < 6 directions).
    mirror_pruning : bool
    statement : str
        One paragraph, for reports.
    """

    min_iabs: int | None
    records: tuple[CountRecord, ...]
    global_bound: str | None
    mirror_pruning: bool
    statement: str

    def as_dict(self, site_ids=None) -> dict:
        return {
            "min_iabs": self.min_iabs,
            "global_bound": self.global_bound,
            "mirror_pruning": self.mirror_pruning,
            "statement": self.statement,
            "counts": [r.as_dict(site_ids) for r in self.records],
        }


@dataclass(frozen=True)
class NumberSynthesis:
    """Result of :func:`number_synthesis`.

    Attributes
    ----------
    min_iabs : int or None
    layouts : tuple of Layout
        The ``keep`` best layouts at ``min_iabs``, best first.
    pareto : tuple of Layout
        The best layout at each count from ``min_iabs`` to ``count_max``.
    certificate : Certificate
    evaluated : int
        Layouts screened (mirror representatives) plus exact checks.
    screened : int
    exact_checked : int
    elapsed_s : float
    """

    min_iabs: int | None
    layouts: tuple[Layout, ...]
    pareto: tuple[Layout, ...]
    certificate: Certificate
    evaluated: int
    screened: int
    exact_checked: int
    elapsed_s: float


def plucker_rank(tables: SiteTables, subset=None) -> int:
    """Rank of the actuation wrenches ``b_i`` (commensurate) of ``subset`` (default: all sites)."""
    b = tables.b_cols if subset is None else tables.b_cols[np.asarray(subset)]
    bs = b.copy()
    bs[:, 3:] /= tables.length_scale_m
    bs /= np.maximum(np.linalg.norm(bs, axis=1, keepdims=True), 1e-300)
    sv = np.linalg.svd(bs, compute_uv=False)
    return int(np.sum(sv > 1e-9 * max(sv[0], 1e-300))) if sv.size else 0


def count_bound(problem: SynthesisProblem, k: int, rank_all: int) -> str | None:
    """A reason no ``k``-subset can meet the requirements, or ``None``."""
    req = problem.requirements
    nd = len(req.dofs)
    if k < nd:
        return f"each IAB is one pressure input, so M (6×{k}) has rank ≤ {k} < {nd} required DOFs"
    if rank_all < nd:
        return (
            f"the actuation wrenches of all {problem.n} sites span only {rank_all} "
            f"directions < {nd} required DOFs"
        )
    model = problem.sites.contact_model
    if req.needs_closure and model == ContactModel.FRICTIONLESS and k < 7:
        return (
            "force closure with frictionless contacts needs at least 7 contacts in 3-D "
            "(Mishra, Schwartz & Sharir 1987)"
        )
    if req.needs_closure and model == ContactModel.POINT_WITH_FRICTION and k < 3:
        return (
            "force closure with point contacts with friction needs at least 3 contacts "
            "(two cannot resist a moment about the line joining them)"
        )
    if req.needs_closure and k < 2:
        return "one contact cannot be in force closure (rank G ≤ 4 < 6)"
    return None


def _map_chunks(executor, fn, problem, tasks, label, total, progress, excluded: dict):
    """Run ``fn`` on every chunk ``(k, start, stop, ...)``, report progress in subsets, and add
    each chunk's exclusion counts to ``excluded``."""
    done = [0]

    def on_done(i, _result):
        done[0] += tasks[i][2] - tasks[i][1]
        if progress:
            progress(label, done[0], total)

    if progress:
        progress(label, 0, total)
    parts = executor.map(fn, problem, tasks, on_done)
    for part in parts:
        for key, v in part.counts.items():
            excluded[key] = excluded.get(key, 0) + v
    return parts


def _evaluate_count(problem, k, want, executor, prune, progress, stats):
    n = problem.n
    total = comb(n, k)
    top = TOP_PER_CHUNK
    spans = chunks(total, CHUNK_SIZE)
    tasks = [(k, a, b, prune, top) for a, b in spans]
    excluded: dict = {}
    parts = _map_chunks(
        executor, screen_chunk, problem, tasks, f"{k} IABs: screening", total, progress, excluded
    )
    screened = sum(p.screened for p in parts)
    stats["screened"] += screened
    ranks = np.concatenate([p.ranks for p in parts]) if parts else np.zeros(0, np.int64)
    scores = np.concatenate([p.scores for p in parts]) if parts else np.zeros(0)
    weights = np.concatenate([p.weights for p in parts]) if parts else np.zeros(0, np.int64)
    order = np.lexsort((ranks, -scores))
    ranks, scores, weights = ranks[order], scores[order], weights[order]
    # best score of any survivor not in the merged lists (each chunk's first left-out one)
    outside = max((p.cut for p in parts), default=float("-inf"))
    total_surv_weight = sum(p.survivor_weight for p in parts)
    found: list[tuple[float, int, int, dict]] = []
    checked_weight = 0
    pos = 0
    n_top = ranks.size
    certain = False
    # resolution of "certain": exact σ-type scores equal their screening scores; peak pressures
    # are found by bisection to PEAK_TOL_PA
    slack = PEAK_TOL_PA if problem.objective == "peak_pressure" else 0.0
    n_wave = 0
    if progress and n_top:
        progress(f"{k} IABs: exact checks", 0, n_top)
    while pos < n_top:
        # waves grow 16, 32, 64, 64 …: few exact checks when the best are found at once
        wave = EXACT_BATCH * min(2**n_wave, EXACT_WAVE)
        n_wave += 1
        stop = min(pos + wave, n_top)
        batches = [
            (k, ranks[a:b], scores[a:b])
            for a, b in ((a, min(a + EXACT_BATCH, stop)) for a in range(pos, stop, EXACT_BATCH))
        ]
        results = executor.map(exact_chunk, problem, batches)
        flat = [r for part in results for r in part]
        for j, r in enumerate(flat):
            w = int(weights[pos + j])
            stats["exact"] += 1
            checked_weight += w
            if r.status == FEASIBLE:
                found.append((r.score, int(ranks[pos + j]), w, r.metrics))
            else:
                name = STATUS_NAMES[r.status]
                excluded[name] = excluded.get(name, 0) + w
        pos = stop
        if progress:
            progress(f"{k} IABs: exact checks", pos, n_top)
        found.sort(key=lambda x: (-x[0], x[1]))
        nxt = max(float(scores[pos]) if pos < n_top else float("-inf"), outside)
        # exact scores never beat the screening score (equal, or a bound for peak pressure)
        if len(found) >= want and found[want - 1][0] >= nxt - slack:
            certain = True
            break
    if progress and n_top and pos < n_top:
        # stopped early: the best layouts are certain; close the bar at what was checked
        progress(f"{k} IABs: exact checks", pos, pos)
    feasible = sum(f[2] for f in found)
    unchecked = total_surv_weight - checked_weight
    if not certain and outside > float("-inf"):
        # the merged lists ran out: every chunk checks its remaining survivors itself
        ctasks = [(k, a, b, prune, top, want) for a, b in spans]
        cparts = _map_chunks(
            executor,
            certify_chunk,
            problem,
            ctasks,
            f"{k} IABs: certifying",
            total,
            progress,
            excluded,
        )
        for c in cparts:
            stats["exact"] += c.checked
            found.extend(c.feasible)
            feasible += c.feasible_weight
        found.sort(key=lambda x: (-x[0], x[1]))
        unchecked = 0
    complete = unchecked == 0
    table = binomial_table(n, k)
    layouts = []
    for score, r_, _w, metrics in found[: max(want, 1)]:
        sub = tuple(int(x) for x in unrank(np.array([r_]), n, k, table)[0])
        img = tuple(sorted(int(problem.mirror[i]) for i in sub))
        layouts.append(Layout(sub, img if img != sub else None, float(score), metrics))
    rec = CountRecord(
        k,
        total,
        None,
        screened,
        excluded,
        feasible,
        unchecked,
        complete,
        layouts[0] if layouts else None,
    )
    if complete:
        assert sum(excluded.values()) + feasible == total, "certificate does not add up"
    return rec, layouts


def evaluate_count(
    problem: SynthesisProblem,
    k: int,
    want: int | None = None,
    executor=None,
    progress: Callable[[str, int, int], None] | None = None,
    mirror_pruning: bool = True,
) -> tuple[CountRecord, list[Layout]]:
    """Classify all ``k``-subsets: screening, then exact checks in score order until the best
    ``want`` (default ``keep``) feasible layouts are certain or none is left.

    Returns
    -------
    (CountRecord, list of Layout)
    """
    executor = executor or SerialExecutor()
    tables = tables_for(problem)
    prune = bool(
        mirror_pruning
        and mirror_symmetric(problem, tables)
        and np.any(problem.mirror != np.arange(problem.n))
    )
    stats = {"screened": 0, "exact": 0}
    return _evaluate_count(
        problem, k, problem.keep if want is None else want, executor, prune, progress, stats
    )


def number_synthesis(
    problem: SynthesisProblem,
    executor=None,
    progress: Callable[[str, int, int], None] | None = None,
    tables: SiteTables | None = None,
    mirror_pruning: bool = True,
) -> NumberSynthesis:
    """Smallest IAB count meeting the requirements, its best layouts and the certificate.

    Parameters
    ----------
    problem : SynthesisProblem
    executor : SerialExecutor | ProcessExecutor | DaskExecutor, optional
        Runs the chunks (default: in-process). Results do not depend on it.
    progress : callable(label, done, total), optional
        Called as chunks complete.
    tables : SiteTables, optional
    mirror_pruning : bool
        Use mirror symmetry when the problem has it (never changes the result).

    Returns
    -------
    NumberSynthesis
    """
    t0 = time.perf_counter()
    executor = executor or SerialExecutor()
    tables = tables or tables_for(problem)
    prune = bool(
        mirror_pruning
        and mirror_symmetric(problem, tables)
        and np.any(problem.mirror != np.arange(problem.n))
    )
    rank_all = plucker_rank(tables)
    nd = len(problem.requirements.dofs)
    global_bound = None
    if rank_all < nd:
        global_bound = count_bound(problem, problem.n, rank_all)
    stats = {"screened": 0, "exact": 0}
    records: list[CountRecord] = []
    min_k = None
    best_layouts: list[Layout] = []
    pareto: list[Layout] = []
    for k in range(1, problem.count_max + 1):
        bound = count_bound(problem, k, rank_all)
        if bound is not None:
            records.append(
                CountRecord(
                    k, comb(problem.n, k), bound, 0, {"bound": comb(problem.n, k)}, 0, 0, True
                )
            )
            continue
        if min_k is not None and k < problem.count_min:
            continue
        want = problem.keep if min_k is None else 1
        rec, layouts = _evaluate_count(problem, k, want, executor, prune, progress, stats)
        records.append(rec)
        if layouts:
            if min_k is None:
                min_k = k
                best_layouts = layouts[: problem.keep]
            pareto.append(layouts[0])
    statement = _statement(problem, min_k, records, global_bound, prune)
    cert = Certificate(min_k, tuple(records), global_bound, prune, statement)
    return NumberSynthesis(
        min_k,
        tuple(best_layouts),
        tuple(pareto),
        cert,
        stats["screened"] + stats["exact"],
        stats["screened"],
        stats["exact"],
        time.perf_counter() - t0,
    )


def _statement(problem, min_k, records, global_bound, prune) -> str:
    parts = []
    below = [r for r in records if min_k is None or r.count < min_k]
    for r in below:
        if r.bound:
            parts.append(f"{r.count}: none of the {r.subsets} subsets ({r.bound})")
        else:
            ex = ", ".join(f"{v} by {k}" for k, v in sorted(r.excluded.items()) if v)
            parts.append(
                f"{r.count}: all {r.subsets} subsets examined "
                f"({r.screened} evaluated{' with mirror images paired' if prune else ''}); "
                f"excluded {ex}"
            )
    head = (
        f"The smallest number of IABs passing the screening tests (DOFs, hold, quality) is {min_k}."
        if min_k is not None
        else f"No layout of up to {problem.count_max} IABs passes the screening tests (DOFs, "
        f"hold, quality)."
    )
    if global_bound:
        head += f" No number of IABs can: {global_bound}."
    return head + (" Smaller counts — " + "; ".join(parts) + "." if parts else "")
