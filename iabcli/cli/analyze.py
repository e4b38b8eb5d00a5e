"""``iab analyze``: the grasp analysis of one layout, as a summary or JSON."""

from __future__ import annotations

from pathlib import Path

import typer

from ..units import PSI_PA
from ._app import app, print_json
from ._options_common import FORCE_OPTION


@app.command()
def analyze(
    layout: Path | None = typer.Argument(
        None, help="layout YAML (default: the bundled paper-8iab.yaml)"
    ),
    json_out: bool = typer.Option(False, "--json", help="machine-readable result on stdout"),
) -> None:
    """Contacts, grasp matrix, force closure, operating point, manipulability, internal forces,
    wrench capacity and workspace of a layout."""
    from ..workflow import analyze_layout

    record = analyze_layout(layout).as_record()
    if json_out:
        print_json(record)
        return
    typer.echo(summary_text(record))


def _fmt(x, spec=".3g"):
    return "—" if x is None else format(x, spec)


def _contacts(rec: dict) -> list[str]:
    lines = [f"layout {rec['layout']!r} ({rec.get('layout_file', '')})", ""]
    lines.append(
        f"{'contact':<14}{'valve':>5}  {'contact point (mm)':<28}{'normal':<26}{'standoff':>9}"
    )
    for c in rec["contacts"]:
        p = ", ".join(f"{1e3 * v:6.1f}" for v in c["point_m"])
        n = ", ".join(f"{v:6.3f}" for v in c["normal"])
        valve = c["valve"] if c.get("kind", "iab") == "iab" else "—"
        lines.append(f"{c['id']:<14}{valve:>5}  {p:<28}{n:<26}{1e3 * c['standoff_m']:7.1f} mm")
    lines += [
        "",
        f"grasp matrix: rank {rec['rank_G']}, null space dim {rec['null_space_dim']}, "
        f"classes: {', '.join(rec['grasp_classes']) or 'none'}",
    ]
    if rec["unresisted_dofs"]:
        lines.append(f"  unresisted: {'; '.join(rec['unresisted_dofs'])}")
    lines.append(
        f"force closure: {'yes' if rec['force_closure'] else 'no'} "
        f"(margin {_fmt(rec['force_closure_margin'])})"
    )
    return lines


def _hold(rec: dict) -> list[str]:
    op = rec["operating_point"]
    if not op["feasible"]:
        return ["", f"operating point: INFEASIBLE — {op['reason']}"]
    how = op.get("objective", "mid-range").replace("-", " ")
    hold = rec.get("requirements", {}).get("hold", {})
    if hold.get("floor_raised"):
        how += f", IAB floor raised to {max(hold['floor_kpa']):.2f} kPa for the holding stiffness"
    lines = [
        "",
        f"operating point ({how}; holds the {rec['limits']['head_mass_kg']:g} kg head):",
    ]
    skin = op.get("skin_pressure_kpa", {})
    for name, kpa in op["pressures_kpa"].items():
        cone = _fmt(op["cone_utilisation"][name], ".2f")
        lines.append(
            f"  {name:<14}{kpa:8.2f} kPa ({1e3 * kpa / PSI_PA:5.2f} psi)  "
            f"F_n {op['normal_forces_n'][name]:7.2f} N  skin {skin.get(name, kpa):6.2f} kPa  "
            f"cone {cone}"
        )
    return lines


def _quality(rec: dict) -> list[str]:
    m, lines = rec["manipulability"], [""]
    if m is not None:
        t = ", ".join(f"{v:.3g}" for v in m["translational_semi_axes_mm"])
        r = ", ".join(f"{v:.3g}" for v in m["rotational_semi_axes_deg"])
        lines += [
            "manipulability over the pressure ranges (local, linear):",
            f"  translation semi-axes: {t} mm",
            f"  rotation semi-axes:    {r} deg",
            f"  Yoshikawa {_fmt(m['yoshikawa'])}, condition number "
            f"{_fmt(m['condition_number'])}, sigma_min {_fmt(m['sigma_min'])}",
        ]
        unc = m["uncontrollable_dofs"]
        lines.append(
            "  not controllable: " + "; ".join(unc) if unc else "  all six DOFs controllable"
        )
    i = rec["internal_forces"]
    if i is not None:
        lines.append(
            f"internal forces: null space dim {i['null_space_dim']}, controllable dim "
            f"{i['controllable_dim']}, squeeze "
            f"{'feasible' if i['squeeze_feasible'] else 'infeasible'} "
            f"(margin {_fmt(i['squeeze_margin'])} N)"
        )
    w = rec["wrench_capacity"]
    lines.append(
        f"wrench capacity: worst force {w['worst_force'][0]} {_fmt(w['worst_force'][1])} N, "
        f"worst moment {w['worst_moment'][0]} {_fmt(w['worst_moment'][1])} N·m "
        f"(head weight {_fmt(w['head_weight_n'])} N)"
    )
    ws = rec["workspace"]
    if ws is not None:
        why = (
            f"; limited by {', '.join(ws['limiting'])}" if ws["limiting"] and not ws["fits"] else ""
        )
        lines.append(
            f"workspace (linear, pressure limits only): the layout's correction box "
            f"{'fits' if ws['fits'] else 'does NOT fit'} (scale {_fmt(ws['box_scale'])}{why})"
        )
    return lines


def _requirements(rec: dict) -> list[str]:
    req = rec.get("requirements")
    if req is None:
        return []
    lines = [
        "",
        "requirements (the correction box reach includes the skin limit and the friction cones,",
        "which the manipulability ellipsoid above does not):",
        f"{'requirement':<52}{'value':>10}{'limit':>11} {'unit':<12}{'':<5} limited by",
    ]
    for r in req["rows"]:
        cmp_ = "≥" if r["comparison"] == ">=" else "≤"
        lines.append(
            f"{r['requirement']:<52}{_fmt(r['value'], '10.3g')}{cmp_:>3}{_fmt(r['limit'], '8.3g')} "
            f"{r['unit']:<12}{'pass' if r['passed'] else 'FAIL':<5} {r['limited_by']}"
        )
    v = req.get("verification")
    if v is not None:
        lines.append(
            f"verified on the nonlinear contact model: {v['reached']} of {v['vertices']} box "
            f"vertices at {_fmt(v['fraction'])} × the box (pose error ≤ "
            f"{_fmt(v['max_pose_error_mm'])} mm / {_fmt(v['max_pose_error_deg'])} deg)"
        )
    lines.append(req["statement"])
    return lines


def summary_text(rec: dict) -> str:
    """The human summary of an analysis record."""
    return "\n".join(_contacts(rec) + _hold(rec) + _quality(rec) + _requirements(rec))


__all__ = ["analyze", "summary_text"]


manipulability_app = typer.Typer(help="Manipulability of a layout.", no_args_is_help=True)
app.add_typer(manipulability_app, name="manipulability")


@manipulability_app.command("report")
def manipulability_report(
    layout: Path | None = typer.Argument(
        None, help="layout YAML (default: the bundled paper-8iab.yaml)"
    ),
    out: Path | None = typer.Option(
        None, "-o", "--out", help="output folder (default: reports/<layout name>/)"
    ),
    json_out: bool = typer.Option(False, "--json", help="print the metrics JSON on stdout"),
    force: bool = FORCE_OPTION,
) -> None:
    """Write a self-contained report (index.html, report.md, metrics.json, PNG figures)."""
    from ..analysis import hold_tradeoff
    from ..layout.model import build_head
    from ..report.manipulability_report import build_report
    from ..report.writer import check_report_dir, write_report
    from ..workflow import analyze_layout
    from ._app import to_json

    if out is not None:
        check_report_dir(out, force=force)  # refuse before the work, not after
    result = analyze_layout(layout)
    record = result.as_record()
    curve = hold_tradeoff(result.mechanism)
    report = build_report(result, record, build_head(result.loaded), to_json(record), curve)
    out_dir = write_report(
        report, out if out is not None else Path("reports") / result.mechanism.name, force=force
    )
    if json_out:
        print_json(record)
    else:
        typer.echo(
            f"wrote {out_dir / 'index.html'}, report.md, metrics.json and "
            f"{sum(len(s.figures) for s in report.sections)} figures"
        )
