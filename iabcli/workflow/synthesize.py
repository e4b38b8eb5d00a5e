"""``iab synth`` as one library call: :func:`synthesize_candidates` reads a candidates file,
builds the :class:`~iabcli.synthesis.problem.SynthesisProblem`, runs
:func:`~iabcli.synthesis.run.synthesize` and returns a
frozen :class:`SynthesisRun` holding the result, the ranked layouts' YAML and the JSON record.

This module is the boundary between the candidates file and the numeric core: it imports the
layout readers and writers lazily, inside the functions.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..synthesis.clinical import ClinicalRanking, rank_designs, sized_mechanism
from ..synthesis.problem import Requirements, SiteModelError, SynthesisProblem
from ..synthesis.run import SynthesisResult, layout_metrics, synthesize

__all__ = ["SynthesisRun", "problem_from_candidates", "synthesize_candidates"]

DOF_INDEX = {"x": 0, "y": 1, "z": 2, "rx": 3, "ry": 4, "rz": 5}


def problem_from_candidates(loaded: Any) -> SynthesisProblem:
    """The :class:`~iabcli.synthesis.problem.SynthesisProblem` of a validated candidates file."""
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
    problem = problem_from_candidates(loaded)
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


def judge_designs(
    loaded: Any, result: SynthesisResult, progress: Callable[[str, int, int], None] | None = None
) -> ClinicalRanking | None:
    """Every design the synthesis wrote (ranked, sized, best per count), with the candidate
    set's passive supports, judged and ranked by the clinical requirements."""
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

    def add(mech: Any) -> Any:
        return with_supports(mech, c.supports, head, loaded.source)

    return rank_designs(problem, designs, add, result.sized, progress)
