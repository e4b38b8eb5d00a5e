"""The synthesis report (``reports/synth-<name>/``): type table, number certificate, Pareto plot
of quality against IAB count, ranked and sized layouts, and drawings of the best layouts.

Figures draw results of :func:`iabcli.synthesis.synthesize`; nothing is recomputed here.
"""

from __future__ import annotations

import numpy as np

from .figures import _new, layout_3d, png_bytes
from .writer import Figure, Report, Section, Table

OBJECTIVE_WORDS = {
    "sigma_min": "smallest singular value of the commensurate manipulation map (σ_min, larger is better)",
    "isotropy": "isotropy σ_min/σ_max of the commensurate manipulation map (larger is better)",
    "yoshikawa": "Yoshikawa manipulability Π σ_i (larger is better)",
    "peak_pressure": "peak operating pressure of the gravity hold (smaller is better)",
}


def ellipsoid_mesh(semi_axes_m, centre_m=(0.0, 0.0, 0.0), n: int = 24):
    """Triangulated ellipsoid surface: vertices (V, 3) [m] and faces (F, 3)."""
    a = np.asarray(semi_axes_m, dtype=float)
    th = np.linspace(0.0, np.pi, n + 1)[1:-1]
    ph = np.linspace(0.0, 2 * np.pi, 2 * n, endpoint=False)
    t, p = np.meshgrid(th, ph, indexing="ij")
    ring = np.stack([np.sin(t) * np.cos(p), np.cos(t), np.sin(t) * np.sin(p)], axis=-1).reshape(
        -1, 3
    )
    verts = np.vstack([[0.0, 1.0, 0.0], ring, [0.0, -1.0, 0.0]]) * a + np.asarray(centre_m, float)
    m = 2 * n
    faces = []
    for j in range(m):  # caps
        faces.append([0, 1 + j, 1 + (j + 1) % m])
        base = 1 + (th.size - 1) * m
        faces.append([len(verts) - 1, base + (j + 1) % m, base + j])
    for i in range(th.size - 1):
        for j in range(m):
            a0, a1 = 1 + i * m + j, 1 + i * m + (j + 1) % m
            b0, b1 = a0 + m, a1 + m
            faces += [[a0, b0, a1], [a1, b0, b1]]
    return verts, np.asarray(faces, dtype=int)


def objective_text(objective: str, score: float) -> str:
    """The objective's value in words (scores are larger-is-better; peak pressure is −Pa)."""
    if objective == "peak_pressure":
        return f"{-score / 1e3:.2f} kPa" if np.isfinite(score) else "—"
    return f"{score:.4g}"


def pareto_figure(pareto: list[dict], objective: str, title: str):
    """Best objective per IAB count, and its translational / rotational ellipsoid semi-axes."""
    fig = _new((9, 4))
    ax = fig.add_subplot(1, 2, 1)
    counts = [p["count"] for p in pareto]
    vals = [p["metrics"]["score"] for p in pareto]
    if objective == "peak_pressure":
        vals = [-v / 1e3 for v in vals]
        label = "smallest peak pressure, kPa"
    else:
        label = f"best {objective}"
    ax.plot(counts, vals, "o-", color="tab:blue")
    for c, v in zip(counts, vals, strict=False):
        ax.annotate(
            f"{v:.3g}", (c, v), textcoords="offset points", xytext=(0, 6), ha="center", fontsize=8
        )
    ax.set_xlabel("number of IABs")
    ax.set_ylabel(label)
    ax.set_xticks(counts)
    ax.set_title("quality vs IAB count (best layout per count)", fontsize=9)
    ax2 = fig.add_subplot(1, 2, 2)
    ax2.plot(
        counts,
        [p["metrics"]["sigma_trans_mm"] for p in pareto],
        "s-",
        color="tab:green",
        label="smallest translational semi-axis, mm",
    )
    ax2.plot(
        counts,
        [p["metrics"]["sigma_rot_deg"] for p in pareto],
        "^-",
        color="tab:orange",
        label="smallest rotational semi-axis, deg",
    )
    ax2.set_xlabel("number of IABs")
    ax2.set_xticks(counts)
    ax2.set_ylabel("semi-axis (mm or deg)")
    ax2.legend(fontsize=7)
    ax2.set_title("manipulability of those layouts", fontsize=9)
    fig.suptitle(title)
    return fig


def _requirements_text(problem) -> str:
    from ..synthesis import DOF_NAMES

    r = problem.requirements
    parts = [
        f"controllable DOFs: {', '.join(DOF_NAMES[d] for d in r.dofs)}",
        f"hold: {r.hold}"
        + (
            f" (cone margin {r.cone_margin:g}, ≥ {r.min_normal_force_n:g} N per IAB)"
            if r.needs_gravity
            else ""
        ),
    ]
    if r.min_sigma_m or r.min_sigma_rad:
        parts.append(
            f"minimum quality {r.min_sigma_m * 1e3:g} mm / {np.degrees(r.min_sigma_rad):g} deg"
        )
    if r.workspace:
        box = r.correction_box
        parts.append(f"correction box ±{box[0] * 1e3:g} mm / ±{np.degrees(box[3]):g} deg reachable")
    m = problem.sites
    parts.append(
        f"pressures {m.p_min_pa / 1e3:.1f}–{m.p_max_pa / 1e3:.1f} kPa, design pressure "
        f"{problem.pressure_pa / 1e3:.1f} kPa; counts {problem.count_min}–{problem.count_max}"
    )
    return "; ".join(parts) + "."


def synthesis_report(
    result,
    site_ids,
    doc: dict,
    head_vertices_m,
    head_faces,
    extra_files: dict,
    source: str,
    metrics_json: str,
    drawn: int = 3,
) -> Report:
    """The :class:`~iabcli.report.writer.Report` of a synthesis.

    Parameters
    ----------
    result : SynthesisResult
    site_ids : list of str
    doc : dict
        The ``--json`` document (ranked layouts with files and metrics).
    head_vertices_m, head_faces : arrays
        Head surface for the drawings.
    extra_files : dict
        Layout YAML files to include (relative path -> bytes).
    source : str
        Candidates file name.
    metrics_json : str
        JSON text of ``doc``.
    drawn : int
        How many of the best layouts to draw.
    """
    from ..synthesis.screening import STATUS_WORDS

    problem = result.problem
    num = result.number
    cert = num.certificate
    summary = [
        f"Candidates: {source} — {problem.n} sites in {len(set(problem.regions))} regions "
        f"({', '.join(sorted(set(problem.regions)))}).",
        f"Requirements: {_requirements_text(problem)}",
        f"Objective: {OBJECTIVE_WORDS[problem.objective]}, evaluated with the compliant model "
        f"linearised at the design pressure (docs/synthesis.md).",
        cert.statement,
        f"{doc['evaluated']} layouts evaluated ({doc['screened']} screened in numpy, "
        f"{doc['exact_checked']} checked exactly) in {doc['elapsed_s']:.1f} s on {result.executor}.",
    ]
    if result.types:
        full = result.types[-1]
        missing = [
            d
            for d in (problem.requirements.dofs)
            if ("x", "y", "z", "rx", "ry", "rz")[d] not in full.controllable
        ]
        if missing:
            from ..grasp.matrix import TWIST_NAMES

            summary.append(
                f"All {problem.n} sites together control only: {', '.join(full.subspace) or 'nothing'} "
                f"(rank {full.rank}). Not controllable by any number of IABs at these sites: "
                + "; ".join(TWIST_NAMES[d] for d in missing)
                + "."
            )
    sections = [Section("Summary", tuple(summary))]

    if result.types:
        rows = tuple(
            (
                t.label,
                str(len(t.sites)),
                str(t.rank),
                ", ".join(t.controllable) or "none",
                "; ".join(t.subspace) or "—",
                "yes" if t.meets_dofs else "no",
                (f"yes ({t.closure_margin:.3f})" if t.closure else "no"),
                {True: "yes", False: "no", None: "undecided"}[t.gravity_hold],
            )
            for t in result.types
        )
        sections.append(
            Section(
                "Type synthesis",
                (
                    "Each type is a combination of regions, represented by an IAB at every candidate site "
                    "of those regions. Mirror partners share a region, so each type is its own mirror "
                    "image (types are listed up to mirror symmetry). The controllable twist subspace is "
                    "the range of M; 'controllable' lists the head DOFs the valves can move along on "
                    "their own. Closure: force closure margin of the SOCP; gravity: pressures within the "
                    "limits hold the head.",
                ),
                (
                    Table(
                        (
                            "type",
                            "sites",
                            "rank",
                            "controllable",
                            "controllable twist subspace",
                            "meets DOFs",
                            "force closure",
                            "gravity hold",
                        ),
                        rows,
                    ),
                ),
            )
        )

    crow = []
    for r in cert.records:
        if r.bound:
            how = f"bound: {r.bound}"
        else:
            how = "; ".join(f"{k}: {v}" for k, v in sorted(r.excluded.items()) if v) or "—"
        crow.append(
            (
                str(r.count),
                str(r.subsets),
                str(r.screened) if not r.bound else "0",
                how,
                str(r.feasible),
                str(r.unchecked),
                "yes" if r.complete else "no",
            )
        )
    legend = tuple(f"{k}: {v}." for k, v in STATUS_WORDS.items())
    sections.append(
        Section(
            "Number synthesis and certificate",
            (
                cert.statement,
                "Per count: subsets C(n, k); how many were evaluated (mirror images paired when the "
                "problem is mirror symmetric: each evaluated subset also stands for its image); how "
                "many each test excluded (images counted); how many meet the requirements; survivors "
                "not checked once the best were certain. A count is certified impossible when it is "
                "complete with no feasible subset.",
                *legend,
            ),
            (
                Table(
                    (
                        "IABs",
                        "subsets",
                        "evaluated",
                        "excluded by",
                        "feasible",
                        "unchecked",
                        "complete",
                    ),
                    tuple(crow),
                ),
            ),
        )
    )

    if doc["pareto"]:
        fig = pareto_figure(
            doc["pareto"], problem.objective, f"{problem.name}: quality vs IAB count"
        )
        sections.append(
            Section(
                "Quality vs IAB count",
                (
                    "The best layout at each count from the smallest feasible one to the count range's "
                    "maximum (Pareto front of quality against IAB count).",
                ),
                (
                    Table(
                        ("IABs", "objective", "σ trans, mm", "σ rot, deg", "sites", "file"),
                        tuple(
                            (
                                str(p["count"]),
                                objective_text(problem.objective, p["metrics"]["score"]),
                                f"{p['metrics']['sigma_trans_mm']:.3g}",
                                f"{p['metrics']['sigma_rot_deg']:.3g}",
                                ", ".join(p["sites"]),
                                _rel(p["file"]),
                            )
                            for p in doc["pareto"]
                        ),
                    ),
                ),
                (Figure("pareto.png", png_bytes(fig), "Quality vs number of IABs"),),
            )
        )

    if doc["best"]:
        best_rows: list[tuple[str, ...]] = []
        for b in doc["best"]:
            m = b["metrics"]
            best_rows.append(
                (
                    str(b["rank"]),
                    ", ".join(b["sites"]),
                    objective_text(problem.objective, m["score"]),
                    f"{m['sigma_trans_mm']:.3g}",
                    f"{m['sigma_rot_deg']:.3g}",
                    f"{m['isotropy']:.3g}",
                    ", ".join(f"{p:.1f}" for p in m.get("hold_pressures_kpa", [])) or "—",
                    ", ".join(b["mirror"]) if b["mirror"] else "(self-mirrored)",
                    _rel(b["file"]),
                )
            )
        figs = []
        m_all = problem.sites
        for b in doc["best"][:drawn]:
            idx = [site_ids.index(s) for s in b["sites"]]
            fig = layout_3d(
                head_vertices_m,
                head_faces,
                m_all.mounts_m[idx],
                m_all.points_m[idx],
                m_all.normals[idx],
                [site_ids[i] for i in idx],
                f"rank {b['rank']}: {len(idx)} IABs",
            )
            figs.append(
                Figure(
                    f"layout-rank{b['rank']}.png",
                    png_bytes(fig),
                    f"Rank {b['rank']} layout: mounts, contact points and push directions",
                )
            )
        sections.append(
            Section(
                f"Ranked layouts ({num.min_iabs} IABs)",
                (
                    "Metrics at the design pressure; holding pressures from the gravity-hold SOCP. Each "
                    "layout's mirror image is equally good.",
                ),
                (
                    Table(
                        (
                            "rank",
                            "sites",
                            "objective",
                            "σ trans, mm",
                            "σ rot, deg",
                            "isotropy",
                            "hold pressures, kPa",
                            "mirror image",
                            "file",
                        ),
                        tuple(best_rows),
                    ),
                ),
                tuple(figs),
            )
        )
    sized = [b for b in doc["best"] if "sized" in b]
    if sized:
        sized_rows = tuple(
            (
                str(b["rank"]),
                ", ".join(f"{v:.1f}" for v in b["sized"]["radius_mm"]),
                ", ".join(f"{v:.2f}" for v in b["sized"]["thickness_mm"]),
                ", ".join(f"{v:.1f}" for v in b["sized"]["standoff_mm"]),
                _ring_text(b["sized"].get("ring_c4_mpa")),
                _range_text(b["sized"].get("pressure_min_kpa"), b["sized"].get("pressure_max_kpa")),
                objective_text(problem.objective, b["sized"]["score_before"]),
                objective_text(problem.objective, b["sized"]["score_after"]),
                str(b["sized"]["evaluations"]),
                _rel(b["sized"]["file"]),
            )
            for b in sized
        )
        sections.append(
            Section(
                "Size synthesis",
                (
                    f"Disc radius in [{problem.radius_range_m[0] * 1e3:.1f}, "
                    f"{problem.radius_range_m[1] * 1e3:.1f}] mm "
                    f"and thickness in [{problem.thickness_range_m[0] * 1e3:.2f}, "
                    f"{problem.thickness_range_m[1] * 1e3:.2f}] mm per IAB"
                    + (
                        f", standoff in [{problem.standoff_range_m[0] * 1e3:.1f}, "
                        f"{problem.standoff_range_m[1] * 1e3:.1f}] mm"
                        if problem.standoff_range_m
                        else ""
                    )
                    + "; actuator models of other sizes by membrane similarity, of other ring "
                    "stiffnesses by interpolation between solved tables; seeded Powell search; "
                    "every accepted point passes the exact closure and hold tests afresh (the "
                    "clinical verdict is judged on top, in the table above).",
                ),
                (
                    Table(
                        (
                            "rank",
                            "radius, mm",
                            "thickness, mm",
                            "standoff, mm",
                            "ring C4, MPa",
                            "pressure range, kPa",
                            "objective before",
                            "objective after",
                            "evaluations",
                            "file",
                        ),
                        sized_rows,
                    ),
                ),
            )
        )
    return Report(
        f"Synthesis: {problem.name}",
        f"iab synth — {problem.n} candidate sites, objective {problem.objective}",
        tuple(sections),
        metrics_json,
        dict(extra_files),
    )


def _ring_text(c4_mpa: float | list[float] | None) -> str:
    """The sized ring stiffness (one value per design, or per IAB); "as set" when not sized."""
    if c4_mpa is None:
        return "as set"
    vals = c4_mpa if isinstance(c4_mpa, list) else [c4_mpa]
    return ", ".join(sorted({f"{float(v):.2f}" for v in vals}))


def _range_text(lo_kpa: float | None, hi_kpa: float | None) -> str:
    """The sized regulator range; "as set" for an end that was not a design variable."""
    lo = "as set" if lo_kpa is None else f"{float(lo_kpa):.2f}"
    hi = "as set" if hi_kpa is None else f"{float(hi_kpa):.1f}"
    return f"{lo} – {hi}"


def _rel(path: str) -> str:
    parts = str(path).replace("\\", "/").split("/")
    return "/".join(parts[-2:])
