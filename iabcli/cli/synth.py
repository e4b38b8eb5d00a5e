"""``iab synth``: type, number and size synthesis of IAB layouts from a candidates file.

Loads and validates the candidates file, builds the synthesis problem, runs
:func:`iabcli.synthesis.synthesize` on the chosen executor with a progress bar on stderr, and
writes the report folder ``reports/synth-<name>/`` (HTML, Markdown, JSON, figures) with the
ranked layouts as YAML files that ``iab analyze`` loads unchanged.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import typer

from ..errors import InputError, RuntimeFault
from ._app import app, print_json, to_json
from ._options_common import FORCE_OPTION

DOF_INDEX = {"x": 0, "y": 1, "z": 2, "rx": 3, "ry": 4, "rz": 5}


def problem_from_candidates(loaded):
    """The :class:`~iabcli.synthesis.SynthesisProblem` of a validated candidates file."""
    from ..layout.model import build_site_mechanism
    from ..synthesis import Requirements, SynthesisProblem

    c = loaded.candidates
    sites = build_site_mechanism(loaded)
    ids = [s.id for s in c.sites]
    pos = {sid: i for i, sid in enumerate(ids)}
    mirror = np.array([pos[s.mirror] if s.mirror else i for i, s in enumerate(c.sites)])
    r = c.requirements
    box = r.correction_box or c.correction_box
    req = Requirements(
        dofs=tuple(DOF_INDEX[d] for d in r.dofs),
        hold=r.hold,
        min_sigma_m=r.min_quality.sigma_min_mm * 1e-3,
        min_sigma_rad=math.radians(r.min_quality.sigma_min_deg),
        workspace=r.workspace,
        correction_box=np.array([box.translation_m] * 3 + [box.rotation_rad] * 3),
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


def _mm(v: float) -> str:
    return f"{v * 1e3:.3f} mm"


def layout_yaml(loaded, name: str, sites, sized=None, description: str = "") -> str:
    """YAML text of a layout: the candidates file's shared sections plus ``iabs``.

    ``sized`` (a :class:`~iabcli.synthesis.SizedLayout`) gives each IAB its own type with the
    chosen radius and thickness, and moves its mount along its axis to the chosen standoff.
    """
    import yaml

    c = loaded.candidates
    raw = yaml.safe_load(Path(loaded.path).read_text(encoding="utf-8"))
    head = dict(raw["head"])
    if c.head.shape == "mesh" and loaded.mesh_path is not None:
        head["mesh"] = str(Path(loaded.mesh_path).resolve())  # the layout lives elsewhere
    out = {"name": name, "description": description or f"synthesised from {c.name}", "head": head}
    if raw.get("materials"):
        out["materials"] = raw["materials"]
    types = dict(raw["iab_types"])
    first = next(iter(c.iab_types))
    iabs = []
    for j, i in enumerate(sites):
        site = c.sites[i]
        tname = site.types[0] if site.types else first
        mount = np.array(site.mount_m, dtype=float)
        axis = np.array(site.axis, dtype=float)
        if sized is not None:
            base = raw["iab_types"][tname]
            new = f"{site.id}-sized"
            types[new] = {
                "radius": _mm(sized.radius_m[j]),
                "thickness": f"{sized.thickness_m[j] * 1e3:.4f} mm",
                "material": base["material"],
                "ring_c4": base["ring_c4"],
            }
            tname = new
        iabs.append(
            {
                "id": site.id,
                "type": tname,
                "mount": [_mm(v) for v in mount],
                "axis": [round(float(v), 6) for v in axis],
                "valve": j,
            }
        )
    if sized is not None:
        # standoff s → mount moved along the axis (towards the head for a smaller standoff)
        base_s = _site_standoffs(loaded, sites)
        for j, entry in enumerate(iabs):
            delta = float(base_s[j] - sized.standoff_m[j])
            if abs(delta) > 1e-9:
                m = np.array(c.sites[sites[j]].mount_m) + delta * np.array(c.sites[sites[j]].axis)
                entry["mount"] = [_mm(v) for v in m]
    out["iab_types"] = types
    for key in ("contact", "pressure", "correction_box"):
        if key in raw:
            out[key] = raw[key]
    out["iabs"] = iabs
    header = (
        f"# Layout synthesised by `iab synth` from {Path(loaded.path).name} "
        f"(sha256 {loaded.sha256[:12]})\n"
    )
    return header + yaml.safe_dump(out, sort_keys=False, allow_unicode=True, width=100)


_STANDOFFS: dict = {}


def _site_standoffs(loaded, sites):
    key = loaded.sha256
    if key not in _STANDOFFS:
        from ..layout.model import build_site_mechanism

        _STANDOFFS[key] = build_site_mechanism(loaded).standoff_m
    return _STANDOFFS[key][np.asarray(sites)]


class _Bar:
    """A rich progress bar on stderr with one line per phase (label) and an ETA."""

    def __init__(self, enabled: bool):
        self.enabled = enabled
        self.tasks: dict = {}
        self.progress = None

    def __enter__(self):
        if self.enabled:
            from rich.console import Console
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                Progress,
                TextColumn,
                TimeElapsedColumn,
                TimeRemainingColumn,
            )

            self.progress = Progress(
                TextColumn("{task.description:<26}"),
                BarColumn(),
                MofNCompleteColumn(),
                TimeElapsedColumn(),
                TextColumn("ETA"),
                TimeRemainingColumn(),
                console=Console(stderr=True),
            )
            self.progress.__enter__()
        return self

    def __call__(self, label: str, done: int, total: int) -> None:
        if self.progress is None:
            return
        if label not in self.tasks:
            self.tasks[label] = self.progress.add_task(label, total=max(total, 1))
        self.progress.update(self.tasks[label], completed=done, total=max(total, 1))

    def __exit__(self, *exc):
        if self.progress is not None:
            self.progress.__exit__(*exc)


def _head_surface(loaded):
    """Vertices (m) and faces of the head for the layout drawings."""
    c = loaded.candidates
    if c.head.shape == "mesh":
        from ..geometry.head import MeshHead

        mesh = MeshHead(loaded.mesh_path, scale=c.head.mesh_scale).mesh
        return np.asarray(mesh.vertices), np.asarray(mesh.faces)
    from ..report.synthesis_report import ellipsoid_mesh

    return ellipsoid_mesh(np.asarray(c.head.semi_axes_m), np.asarray(c.head.centre_m))


def synthesis_json(result, site_ids, files: dict, sized_files: dict, out_dir) -> dict:
    """The ``--json`` document (also the report's metrics.json)."""
    from ..synthesis import layout_metrics

    num = result.number
    best = []
    for rank, lay in enumerate(num.layouts, 1):
        entry = {
            "rank": rank,
            "sites": [site_ids[i] for i in lay.sites],
            "mirror": [site_ids[i] for i in lay.mirror] if lay.mirror else None,
            "metrics": layout_metrics(result.problem, lay),
            "file": str(files[("rank", rank)]),
        }
        if rank - 1 < len(result.sized):
            s = result.sized[rank - 1]
            entry["sized"] = {
                "file": str(sized_files[rank]),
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
            "file": str(files[("pareto", len(p.sites))]),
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
        "report": str(out_dir),
    }


@app.command()
def synth(
    candidates: Path | None = typer.Argument(
        None, help="candidates file (.yaml); default: the bundled head-24 set"
    ),
    workers: int | None = typer.Option(
        None, "--workers", "-j", help="local worker processes (default: all cores; 1 = in-process)"
    ),
    dask: str | None = typer.Option(
        None, "--dask", help="run the chunks on the Dask scheduler at ADDRESS (tcp://HOST:PORT)"
    ),
    output: Path | None = typer.Option(
        None, "--output", "-o", help="report folder (default: reports/synth-<name>)"
    ),
    json_out: bool = typer.Option(False, "--json", help="machine-readable result on stdout"),
    seed: int = typer.Option(0, "--seed", help="seed of the size-synthesis optimiser"),
    size_top: int | None = typer.Option(
        None, "--size-top", help="size-synthesise the best N layouts (default: 3; 0 = none)"
    ),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="no progress bar"),
    force: bool = FORCE_OPTION,
) -> None:
    """Type, number and size synthesis of IAB layouts from candidate sites.

    Writes the report folder (index.html, report.md, metrics.json, figures) and the ranked
    layouts as YAML files (layouts/*.yaml) that `iab analyze` loads unchanged.
    """
    from ..bundled import default_candidates
    from ..layout.candidates import load_candidates
    from ..report.synthesis_report import synthesis_report
    from ..report.writer import check_report_dir, write_report
    from ..synthesis import SiteModelError, make_executor, synthesize

    if workers is not None and workers < 1:
        raise InputError(f"must be at least 1 (got {workers})", key="--workers")
    if size_top is not None and size_top < 0:
        raise InputError(f"must not be negative (got {size_top})", key="--size-top")
    if output is not None:
        check_report_dir(output, force=force)  # refuse before minutes of work, not after
    path = candidates if candidates is not None else default_candidates()
    loaded = load_candidates(path)
    problem = problem_from_candidates(loaded)
    site_ids = list(problem.sites.ids)
    out_dir = output if output is not None else Path("reports") / f"synth-{problem.name}"
    try:
        executor = make_executor(workers, dask)
    except (OSError, TimeoutError, RuntimeError) as exc:
        raise RuntimeFault(f"cannot reach the Dask scheduler at {dask}: {exc}") from None
    try:
        with _Bar(not quiet) as bar:
            result = synthesize(
                problem, executor, bar, size_top=3 if size_top is None else size_top, seed=seed
            )
    except SiteModelError as exc:
        # the site's IAB cannot be modelled over the pressure range at its standoff
        raise loaded.error(f"sites[{exc.index}].mount", str(exc)) from None
    finally:
        executor.close()

    files, sized_files, extra = {}, {}, {}
    num = result.number
    for rank, lay in enumerate(num.layouts, 1):
        rel = f"layouts/{problem.name}-{len(lay.sites)}iab-rank{rank}.yaml"
        extra[rel] = layout_yaml(
            loaded,
            f"{problem.name}-{len(lay.sites)}iab-rank{rank}",
            lay.sites,
            description=f"rank {rank} of {len(lay.sites)}-IAB layouts "
            f"({problem.objective} {lay.score:.4g})",
        ).encode()
        files[("rank", rank)] = out_dir / rel
        if rank - 1 < len(result.sized):
            s = result.sized[rank - 1]
            rel_s = f"layouts/{problem.name}-{len(lay.sites)}iab-rank{rank}-sized.yaml"
            extra[rel_s] = layout_yaml(
                loaded,
                f"{problem.name}-{len(lay.sites)}iab-rank{rank}-sized",
                lay.sites,
                sized=s,
                description=f"rank {rank}, sizes chosen by size synthesis (seed {s.seed})",
            ).encode()
            sized_files[rank] = out_dir / rel_s
    for p in num.pareto:
        rel = f"layouts/{problem.name}-{len(p.sites)}iab-best.yaml"
        extra[rel] = layout_yaml(
            loaded,
            f"{problem.name}-{len(p.sites)}iab-best",
            p.sites,
            description=f"best {len(p.sites)}-IAB layout",
        ).encode()
        files[("pareto", len(p.sites))] = out_dir / rel
    doc = synthesis_json(result, site_ids, files, sized_files, out_dir)
    verts, faces = _head_surface(loaded)
    report = synthesis_report(result, site_ids, doc, verts, faces, extra, str(path), to_json(doc))
    write_report(report, out_dir, force=force)
    if json_out:
        print_json(doc)
        return
    _print_summary(result, doc, out_dir)


def objective_text(objective: str, score: float) -> str:
    """The objective value in words (scores are larger-is-better; peak pressure is −Pa)."""
    from ..report.synthesis_report import objective_text as value

    return f"{objective.replace('_', ' ')} {value(objective, score)}"


def _print_summary(result, doc, out_dir) -> None:
    num = result.number
    echo = typer.echo
    echo(
        f"candidates {result.problem.name}: {result.problem.n} sites, objective "
        f"{result.problem.objective}; {doc['evaluated']} layouts evaluated in "
        f"{doc['elapsed_s']:.1f} s ({result.executor})"
    )
    echo(num.certificate.statement)
    for b in doc["best"]:
        m = b["metrics"]
        echo(
            f"  rank {b['rank']}: {', '.join(b['sites'])}  "
            f"{objective_text(result.problem.objective, m['score'])}, smallest semi-axes "
            f"{m['sigma_trans_mm']:.3g} mm / {m['sigma_rot_deg']:.3g} deg"
            f"  -> {b['file']}"
        )
    echo(f"report: {out_dir}/index.html")


__all__ = ["layout_yaml", "problem_from_candidates", "synth", "synthesis_json"]
