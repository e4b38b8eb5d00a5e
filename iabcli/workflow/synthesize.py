"""``iab synth`` as one library call: :func:`synthesize_candidates` reads a candidates file,
builds the :class:`~iabcli.synthesis.problem.SynthesisProblem`, runs
:func:`~iabcli.synthesis.run.synthesize` and returns a
frozen :class:`SynthesisRun` holding the result, the ranked layouts' YAML and the JSON record.

This module is the boundary between the candidates file and the numeric core: it imports the
layout readers and writers lazily, inside the functions.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..synthesis.clinical import ClinicalRanking, rank_designs, sized_mechanism
from ..synthesis.problem import Requirements, SiteModelError, SynthesisProblem
from ..synthesis.run import SynthesisResult, layout_metrics, synthesize

__all__ = ["SynthesisRun", "problem_from_candidates", "synthesize_candidates"]

DOF_INDEX = {"x": 0, "y": 1, "z": 2, "rx": 3, "ry": 4, "rz": 5}


#: Largest ratio between neighbouring ring stiffnesses of the family's tables (the
#: interpolation's tested accuracy holds at this spacing: docs/synthesis.md).
RING_NODE_RATIO = math.sqrt(2.0)
#: Share of the softest-ring free-inflation limit the tables may reach (the membrane balloons
#: there, and a table cannot be built past it).
BALLOON_SHARE = 0.97
#: Highest table pressure as a multiple of the highest ceiling (at the reference size). A table
#: reaching further towards ballooning has its deepest indentation (one ratio s/h for the whole
#: table) raised above the standoffs the sites use: with C4 = 0.7 MPa a table to 155 kPa
#: cannot represent a 10 mm standoff at mid-range pressure. Sizes whose similarity-mapped
#: pressure lies beyond it are outside the model's domain and count as infeasible.
TABLE_PRESSURE_SPAN = 1.35


def _free_top_pa(energy: Any, radius_m: float, thickness_m: float, c4_pa: float) -> float:
    """Highest pressure the free membrane is solved to before it balloons or snaps [Pa]
    (a membrane solve of a few seconds, memoised in the actuator-table store)."""
    from ..mechanics.membrane import ClampedMembrane
    from ..mechanics.table_cache import active_store, table_key

    store = active_store()
    key = table_key(
        {"what": "free-inflation-top", "energy": repr(energy), "radius_m": radius_m,
         "thickness_m": thickness_m, "ring_c4_pa": c4_pa}
    )  # fmt: skip
    got = store.load(key) if store is not None else None
    if got is not None and "top_pa" in got:
        return float(got["top_pa"][0])
    mem = ClampedMembrane(energy.with_fibre(c4_pa, math.pi / 2), radius_m, thickness_m)
    lim = mem.limit_point
    top = float(mem.free_branch.pressure_pa[-1])
    if lim is not None:
        top = min(top, float(lim.pressure_pa))
    if store is not None:
        store.save(key, {"top_pa": np.array([top])})
    return top


def ring_family(
    loaded: Any, sites: Any = None, progress: Callable[[str, int, int], None] | None = None
) -> tuple[Any, np.ndarray] | None:
    """The actuator tables size synthesis needs when it chooses the ring stiffness or the
    pressure range (:class:`~iabcli.synthesis.ring_stiffness.RingFamily`) and each site's
    nominal ring stiffness; ``None`` when it chooses neither.

    Tables: the first IAB type's size and material, at log-spaced ring stiffnesses no more than
    :data:`RING_NODE_RATIO` apart over ``sizes.ring_c4`` (else at the types' own values), over
    the pressures that every radius, thickness and pressure bound maps to by similarity (up to
    the softest ring's ballooning limit). Built through the cached table machinery.

    When the sites' force models (``sites``, the site mechanism) are not membrane tables — a
    closed-form stand-in has no ring stiffness — the family is the sites' own first model at
    its type's ring stiffness: the pressure range is still sized, the ring stiffness is not.
    """
    from ..layout.materials import energy_of
    from ..layout.model import resolve_material
    from ..mechanics.actuator import DEFAULT_PRESSURE_RANGE_PA, TabulatedActuator
    from ..mechanics.errors import InflationDomainError
    from ..mechanics.table_cache import active_store
    from ..synthesis.ring_stiffness import PressureBandedActuator, RingFamily

    c = loaded.candidates
    sz = c.sizes
    if sz.ring_c4 is None and sz.pressure_min is None and sz.pressure_max is None:
        return None
    key = next(f"sizes.{k}" for k in ("ring_c4", "pressure_min", "pressure_max") if getattr(sz, k))
    materials = sorted({t.material for t in c.iab_types.values()})
    if len(materials) > 1:
        raise loaded.error(
            key, f"needs one material for every IAB type (got {', '.join(materials)})"
        )
    first = next(iter(c.iab_types))
    site_types = [s.types[0] if s.types else first for s in c.sites]
    site_c4 = np.array([c.iab_types[t].ring_c4_pa for t in site_types], dtype=float)
    if sz.ring_c4 is not None:
        lo, hi = sz.ring_c4.lo_pa, sz.ring_c4.hi_pa
        n = 1 if hi <= lo else max(2, math.ceil(math.log(hi / lo) / math.log(RING_NODE_RATIO)) + 1)
        nodes = [float(v) for v in np.geomspace(lo, hi, n)]
        if n == 1:  # a range of one value fixes every IAB's ring stiffness at it
            site_c4 = np.full(len(c.sites), float(lo))
    else:
        nodes = sorted({float(v) for v in site_c4})
        if nodes[0] <= 0:
            raise loaded.error(key, "needs ring-reinforced IAB types (ring_c4 > 0)")
    ref = c.iab_types[first]
    if sites is not None and not all(isinstance(a, TabulatedActuator) for a in sites.actuators):
        c4 = float(ref.ring_c4_pa)
        fam = RingFamily((c4,), (sites.actuators[0],), float(ref.radius_m), float(ref.thickness_m))
        return fam, np.full(len(c.sites), c4)
    energy = energy_of(resolve_material(c.materials, ref.material))
    radii = [sz.radius.lo_m, sz.radius.hi_m, *(t.radius_m for t in c.iab_types.values())]
    walls = [sz.thickness.lo_m, sz.thickness.hi_m, *(t.thickness_m for t in c.iab_types.values())]
    p_floor = min(
        sz.pressure_min.lo_pa if sz.pressure_min else c.pressure.min_pa, c.pressure.min_pa
    )
    p_ceiling = max(
        sz.pressure_max.hi_pa if sz.pressure_max else c.pressure.max_pa, c.pressure.max_pa
    )
    # similarity maps (P, a, H) to the reference table's P a H_ref / (a_ref H)
    p_lo = 0.9 * p_floor * (min(radii) / ref.radius_m) / (max(walls) / ref.thickness_m)
    p_hi = 1.05 * p_ceiling * (max(radii) / ref.radius_m) / (min(walls) / ref.thickness_m)
    tables = []
    # bands: below the types' tables (the pressure floor), the types' own range (the same
    # tables as the sites', a cache hit at their ring stiffness), and above it
    d_lo, d_hi = DEFAULT_PRESSURE_RANGE_PA
    for j, c4 in enumerate(nodes):
        top = BALLOON_SHARE * _free_top_pa(energy, ref.radius_m, ref.thickness_m, c4)
        hi = min(p_hi, TABLE_PRESSURE_SPAN * p_ceiling, top)
        bands, splits = [(d_lo, min(d_hi, hi))], []
        if p_lo < d_lo:
            bands.insert(0, (p_lo, 1.02 * d_lo))
            splits.append(d_lo)
        if hi > 1.01 * d_hi:
            bands.append((0.98 * d_hi, hi))
            splits.append(d_hi)
        try:
            built = tuple(
                TabulatedActuator.build(
                    energy, ref.radius_m, ref.thickness_m, c4, pressure_range_pa=band,
                    store=active_store(),
                )
                for band in bands
            )  # fmt: skip
        except (InflationDomainError, ValueError) as exc:
            raise loaded.error(
                key, f"no actuator table at ring stiffness {c4 / 1e6:.3g} MPa: {exc}"
            ) from None
        tables.append(built[0] if len(built) == 1 else PressureBandedActuator(built, tuple(splits)))
        if progress:
            progress("ring-stiffness tables", j + 1, len(nodes))
    family = RingFamily(tuple(nodes), tuple(tables), float(ref.radius_m), float(ref.thickness_m))
    return family, site_c4


def problem_from_candidates(
    loaded: Any, progress: Callable[[str, int, int], None] | None = None, sizing: bool = True
) -> SynthesisProblem:
    """The :class:`~iabcli.synthesis.problem.SynthesisProblem` of a validated candidates file
    (with the ring-stiffness tables when size synthesis chooses the ring stiffness or the
    pressure range; ``sizing=False``: no size synthesis will run, so neither is chosen)."""
    from ..layout.model import build_site_mechanism

    c = loaded.candidates
    sites = build_site_mechanism(loaded)
    ids = [s.id for s in c.sites]
    pos = {sid: i for i, sid in enumerate(ids)}
    mirror = np.array([pos[s.mirror] if s.mirror else i for i, s in enumerate(c.sites)])
    r = c.requirements
    if r.correction_box is not None:
        minus, plus = r.correction_box.minus_plus()
        half = np.maximum(minus, plus)
    else:
        box = c.correction_box
        half = np.array([box.translation_m] * 3 + [box.rotation_rad] * 3)
    req = Requirements(
        dofs=tuple(DOF_INDEX[d] for d in r.dofs),
        hold=r.hold,
        min_sigma_m=r.min_quality.sigma_min_mm * 1e-3,
        min_sigma_rad=math.radians(r.min_quality.sigma_min_deg),
        workspace=r.workspace,
        correction_box=half,
    )
    sz = c.sizes
    fam = ring_family(loaded, sites, progress) if sizing else None
    return SynthesisProblem(
        sites=sites,
        regions=tuple(s.region for s in c.sites),
        mirror=mirror,
        count_min=c.count.min,
        count_max=c.count.max,
        requirements=req,
        objective=c.objective,
        keep=c.keep,
        radius_range_m=(sz.radius.lo_m, sz.radius.hi_m),
        thickness_range_m=(sz.thickness.lo_m, sz.thickness.hi_m),
        standoff_range_m=(sz.standoff.lo_m, sz.standoff.hi_m) if sz.standoff else None,
        name=c.name,
        ring_c4_range_pa=(
            (sz.ring_c4.lo_pa, sz.ring_c4.hi_pa)
            if sz.ring_c4 and fam is not None and len(fam[0].c4_pa) > 1
            else None
        ),
        pressure_min_range_pa=(
            (sz.pressure_min.lo_pa, sz.pressure_min.hi_pa) if sz.pressure_min and fam else None
        ),
        pressure_max_range_pa=(
            (sz.pressure_max.lo_pa, sz.pressure_max.hi_pa) if sz.pressure_max and fam else None
        ),
        ring_family=None if fam is None else fam[0],
        site_ring_c4_pa=None if fam is None else fam[1],
    )


@dataclass(frozen=True)
class SynthesisRun:
    """One ``iab synth`` run.

    Attributes
    ----------
    loaded : LoadedCandidates
    result : SynthesisResult
    out_dir : Path
        Where the report (and ``layouts/``) goes; recorded in the JSON, not written here.
    layout_files : tuple of (str, str)
        ``(relative path, YAML text)`` of every written layout, ranked, sized and best per count.
    clinical : ClinicalRanking or None
        The designs judged and ranked by the clinical requirements.
    """

    loaded: Any
    result: SynthesisResult
    out_dir: Path
    layout_files: tuple[tuple[str, str], ...]
    clinical: ClinicalRanking | None = None

    def _path(self, kind: str, value: int) -> str:
        name, n = self.result.problem.name, None
        if kind == "rank":
            n = len(self.result.number.layouts[value - 1].sites)
            return str(self.out_dir / f"layouts/{name}-{n}iab-rank{value}.yaml")
        if kind == "sized":
            n = len(self.result.number.layouts[value - 1].sites)
            return str(self.out_dir / f"layouts/{name}-{n}iab-rank{value}-sized.yaml")
        return str(self.out_dir / f"layouts/{name}-{value}iab-best.yaml")

    def as_record(self) -> dict[str, Any]:
        """The ``--json`` document (also the report's metrics.json)."""
        result = self.result
        site_ids = list(result.problem.sites.ids)
        num = result.number
        best = []
        for rank, lay in enumerate(num.layouts, 1):
            entry: dict[str, Any] = {
                "rank": rank,
                "sites": [site_ids[i] for i in lay.sites],
                "mirror": [site_ids[i] for i in lay.mirror] if lay.mirror else None,
                "metrics": layout_metrics(result.problem, lay),
                "file": self._path("rank", rank),
            }
            if rank - 1 < len(result.sized):
                s = result.sized[rank - 1]
                entry["sized"] = {
                    "file": self._path("sized", rank),
                    "radius_mm": (s.radius_m * 1e3).round(3).tolist(),
                    "thickness_mm": (s.thickness_m * 1e3).round(4).tolist(),
                    "standoff_mm": (s.standoff_m * 1e3).round(3).tolist(),
                    "ring_c4_mpa": (
                        None if s.ring_c4_pa is None else (s.ring_c4_pa / 1e6).round(4).tolist()
                    ),
                    "pressure_min_kpa": None if s.p_min_pa is None else round(s.p_min_pa / 1e3, 3),
                    "pressure_max_kpa": None if s.p_max_pa is None else round(s.p_max_pa / 1e3, 3),
                    "score_before": s.score_before,
                    "score_after": s.score_after,
                    "metrics": s.metrics,
                    "evaluations": s.evaluations,
                    "seed": s.seed,
                }
            best.append(entry)
        pareto = [
            {
                "count": len(p.sites),
                "sites": [site_ids[i] for i in p.sites],
                "metrics": layout_metrics(result.problem, p),
                "file": self._path("pareto", len(p.sites)),
            }
            for p in num.pareto
        ]
        return {
            "candidates": result.problem.name,
            "objective": result.problem.objective,
            "types": [t.as_dict(site_ids) for t in result.types],
            "min_iabs": num.min_iabs,
            "certificate": num.certificate.as_dict(site_ids),
            "best": best,
            "pareto": pareto,
            "evaluated": int(result.evaluated),
            "screened": int(num.screened),
            "exact_checked": int(num.exact_checked),
            "elapsed_s": round(result.elapsed_s, 3),
            "executor": result.executor,
            "report": str(self.out_dir),
            "requirements": None if self.clinical is None else self.clinical.as_record(site_ids),
        }

    def head_surface(self) -> tuple[np.ndarray, np.ndarray]:
        """Vertices (m) and faces of the head for the layout drawings."""
        c = self.loaded.candidates
        if c.head.shape == "mesh":
            from ..geometry.head import MeshHead

            mesh = MeshHead(self.loaded.mesh_path, scale=c.head.mesh_scale).mesh
            return np.asarray(mesh.vertices), np.asarray(mesh.faces)
        from ..report.synthesis_report import ellipsoid_mesh

        return ellipsoid_mesh(np.asarray(c.head.semi_axes_m), np.asarray(c.head.centre_m))


def _layout_files(loaded: Any, result: SynthesisResult) -> tuple[tuple[str, str], ...]:
    from ..layout.layout_writer import layout_yaml

    problem, num = result.problem, result.number
    standoff = problem.sites.standoff_m
    files = []
    for rank, lay in enumerate(num.layouts, 1):
        stem = f"{problem.name}-{len(lay.sites)}iab-rank{rank}"
        desc = f"rank {rank} of {len(lay.sites)}-IAB layouts ({problem.objective} {lay.score:.4g})"
        files.append(
            (f"layouts/{stem}.yaml", layout_yaml(loaded, stem, lay.sites, description=desc))
        )
        if rank - 1 < len(result.sized):
            s = result.sized[rank - 1]
            text = layout_yaml(
                loaded,
                f"{stem}-sized",
                lay.sites,
                sized=s,
                description=f"rank {rank}, sizes chosen by size synthesis (seed {s.seed})",
                standoff_m=standoff[np.asarray(lay.sites)],
            )
            files.append((f"layouts/{stem}-sized.yaml", text))
    for p in num.pareto:
        stem = f"{problem.name}-{len(p.sites)}iab-best"
        text = layout_yaml(loaded, stem, p.sites, description=f"best {len(p.sites)}-IAB layout")
        files.append((f"layouts/{stem}.yaml", text))
    return tuple(files)


def synthesize_candidates(
    source: str | Path | Any | None = None,
    executor: Any = None,
    progress: Callable[[str, int, int], None] | None = None,
    size_top: int = 3,
    seed: int = 0,
    out_dir: str | Path | None = None,
    judge: bool = True,
    size_evaluations: int = 400,
) -> SynthesisRun:
    """Type, number and size synthesis of a candidates file (default: the bundled set).

    Parameters
    ----------
    source : path, LoadedCandidates or None
    executor : optional
        Runs the number-synthesis chunks (:mod:`.executors`); in-process by default.
    progress : callable(label, done, total), optional
    size_top : int
        How many ranked layouts get size synthesis.
    seed : int
        Seed of the size-synthesis optimiser.
    out_dir : path, optional
        The report folder the record names (default ``reports/synth-<name>``).
    judge : bool
        Judge and rank the written designs by the clinical requirements (:mod:`.clinical`).
    size_evaluations : int
        Size-synthesis objective evaluations per optimiser start (fewer: faster, coarser sizes).

    Raises
    ------
    InputError
        For a bad file, or a site whose IAB cannot be modelled at its standoff (its line).
    """
    from ..layout.candidates import LoadedCandidates, load_candidates

    if isinstance(source, LoadedCandidates):
        loaded = source
    else:
        from ..bundled import default_candidates

        loaded = load_candidates(Path(source) if source is not None else default_candidates())
    problem = problem_from_candidates(loaded, progress, sizing=size_top > 0)
    try:
        result = synthesize(
            problem,
            executor,
            progress,
            size_top=size_top,
            seed=seed,
            size_evaluations=size_evaluations,
        )
    except SiteModelError as exc:
        # the site's IAB cannot be modelled over the pressure range at its standoff
        raise loaded.error(f"sites[{exc.index}].mount", str(exc)) from None
    out = Path(out_dir) if out_dir is not None else Path("reports") / f"synth-{problem.name}"
    clinical = judge_designs(loaded, result, progress) if judge else None
    return SynthesisRun(loaded, result, out, _layout_files(loaded, result), clinical)


def _support_variants(supports: list[Any]) -> list[tuple[str, list[Any]]]:
    """(label suffix, supports) of every choice of the optional supports (all kept ones at their
    nominal size): 2^m variants for m optional supports."""
    optional = [s for s in supports if getattr(s, "optional", False)]
    if not supports:
        return [("", [])]
    out = []
    for mask in itertools.product((True, False), repeat=len(optional)):
        chosen = {s.id for s, keep in zip(optional, mask, strict=True) if keep}
        kept = [s for s in supports if not getattr(s, "optional", False) or s.id in chosen]
        words = [f"+ {s.id}" if s.id in chosen else f"no {s.id}" for s in optional]
        out.append((" " + ", ".join(words) if words else "", kept))
    return out


def _bounded_values(lo: float, hi: float) -> list[float]:
    return [lo] if hi <= lo else [lo, math.sqrt(lo * hi), hi]


def _support_grid(supports: list[Any]) -> list[tuple[str, list[Any], list[str]]]:
    """Every support with bounds at each of {min, geometric mid, max} of its stiffness and area
    (label suffix, supports, what sits on a bound)."""
    axes = []  # (support index, field, values, unit label, bounds)
    for i, s in enumerate(supports):
        if getattr(s, "stiffness_range", None) is not None:
            r = s.stiffness_range
            axes.append((i, "stiffness", _bounded_values(r.lo_n_per_m, r.hi_n_per_m), r))
        if getattr(s, "area_range", None) is not None:
            r = s.area_range
            axes.append((i, "area", _bounded_values(r.lo_m2, r.hi_m2), r))
    if not axes:
        return []
    out = []
    for combo in itertools.product(*(values for _, _, values, _ in axes)):
        specs = list(supports)
        words, notes = [], []
        for (i, what, values, _r), v in zip(axes, combo, strict=True):
            sup = specs[i]
            if what == "stiffness":
                specs[i] = sup.model_copy(update={"stiffness_n_per_m": v})
                words.append(f"{sup.id} {v / 1e3:.3g} kN/m")
            else:
                specs[i] = sup.model_copy(update={"area_m2": v, "radius_m": None})
                words.append(f"{sup.id} {v * 1e4:.3g} cm²")
            if len(values) > 1 and v in (values[0], values[-1]):
                side = "lower" if v == values[0] else "upper"
                unit = f"{v / 1e3:.3g} kN/m" if what == "stiffness" else f"{v * 1e4:.3g} cm²"
                notes.append(f"{sup.id} {what} on the {side} bound {unit}")
        out.append((" (" + ", ".join(words) + ")", specs, notes))
    return out


def judge_designs(
    loaded: Any, result: SynthesisResult, progress: Callable[[str, int, int], None] | None = None
) -> ClinicalRanking | None:
    """Every design the synthesis wrote (ranked, sized, best per count), with the candidate
    set's passive supports — with and without each optional one — judged and ranked by the
    clinical requirements; the bounded supports of the best design that keeps them are then
    sized within their bounds (each of min, geometric mid, max) and judged too."""
    from ..geometry.head import EllipsoidHead, MeshHead
    from ..layout.supports import with_supports

    problem, num = result.problem, result.number
    designs = []
    for rank, lay in enumerate(num.layouts, 1):
        designs.append((f"rank {rank}", tuple(lay.sites), problem.sites.subset(lay.sites)))
        if rank - 1 < len(result.sized):
            s = result.sized[rank - 1]
            designs.append((f"rank {rank} sized", tuple(lay.sites), sized_mechanism(problem, s)))
    for p in num.pareto:
        if all(tuple(p.sites) != d[1] for d in designs):
            designs.append((f"best {len(p.sites)}", tuple(p.sites), problem.sites.subset(p.sites)))
    if not designs:
        return None
    c = loaded.candidates
    head = (
        EllipsoidHead(np.asarray(c.head.semi_axes_m), np.asarray(c.head.centre_m))
        if c.head.shape == "ellipsoid"
        else MeshHead(loaded.mesh_path, scale=c.head.mesh_scale)
    )
    judged, bases = [], {}
    for label, sites, mech in designs:
        for suffix, specs in _support_variants(list(c.supports)):
            judged.append((label + suffix, sites, with_supports(mech, specs, head, loaded.source)))
            bases[label + suffix] = (sites, mech, specs)
    grid_notes: dict[str, list[str]] = {}

    def refine(labels: list[str]) -> list[tuple[str, tuple[int, ...], Any]]:
        # the best design that keeps a bounded support (the best may do without it)
        best = next((lab for lab in labels if _support_grid(bases[lab][2])), None)
        if best is None:
            return []
        sites, mech, specs = bases[best]
        out = []
        for suffix, chosen, notes in _support_grid(specs):
            out.append((best + suffix, sites, with_supports(mech, chosen, head, loaded.source)))
            grid_notes[best + suffix] = notes
        return out

    ranking = rank_designs(problem, judged, None, result.sized, progress, refine)
    notes = [f"{ranking.best.label}: {n}" for n in grid_notes.get(ranking.best.label, [])]
    return replace(ranking, bound_notes=ranking.bound_notes + tuple(notes))
