"""``iab manipulability report``: the analysis of one layout as HTML + Markdown + JSON + PNGs.

The report draws the :class:`~iabcli.analysis.LayoutAnalysis` and its JSON record; it computes
nothing new (the record is exactly what ``iab analyze --json`` prints).
"""

from __future__ import annotations

import numpy as np

from ..units import PSI_PA
from . import figures
from .writer import Figure, Report, Section, Table


def head_surface(head) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (m) and triangles of the head surface for drawing (ellipsoid: a UV mesh)."""
    if hasattr(head, "mesh"):
        return np.asarray(head.mesh.vertices, float), np.asarray(head.mesh.faces, int)
    nu, nv = 36, 18
    u = np.linspace(0, 2 * np.pi, nu, endpoint=False)
    v = np.linspace(0, np.pi, nv + 1)
    uu, vv = np.meshgrid(u, v)
    pts = np.stack([np.cos(uu) * np.sin(vv), np.cos(vv), np.sin(uu) * np.sin(vv)], axis=-1).reshape(
        -1, 3
    )
    # axes order (x, y, z): the polar axis of the UV sphere is y (superior)
    verts = pts * np.asarray(head.semi_axes_m) + np.asarray(head.centre_m)
    faces = []
    for i in range(nv):
        for j in range(nu):
            a, b = i * nu + j, i * nu + (j + 1) % nu
            c, d = a + nu, b + nu
            faces += [(a, b, d), (a, d, c)]
    return verts, np.array(faces)


def _fmt(x, spec=".3g"):
    return "—" if x is None else format(x, spec)


def _verdict_section(req: dict) -> Section:
    rows = tuple(
        (
            r["requirement"],
            _fmt(r["value"]),
            f"{'≥' if r['comparison'] == '>=' else '≤'} {_fmt(r['limit'])}",
            r["unit"],
            "pass" if r["passed"] else "FAIL",
            r["limited_by"],
        )
        for r in req["rows"]
    )
    v = req.get("verification")
    text = [req["statement"] + "."]
    if v is not None:
        text.append(
            f"The claimed box ({_fmt(v['fraction'])} × the asked one) was checked on the nonlinear "
            f"contact model at all {v['vertices']} vertices: {v['reached']} reached (pose error ≤ "
            f"{_fmt(v['max_pose_error_mm'])} mm / {_fmt(v['max_pose_error_deg'])}°, friction "
            f"utilisation ≤ {_fmt(v['max_cone_utilisation'])})."
        )
    table = Table(("requirement", "value", "limit", "unit", "verdict", "limited by"), rows)
    return Section("Requirements", tuple(text), (table,))


def _reach_section(result, record: dict) -> Section | None:
    g, req = result.grasp, record["requirements"]
    if g.linear is None or g.reach is None or record["workspace"] is None:
        return None
    m = g.linear.manipulation * g.pressure_scale_pa[None, :]
    extent = np.sqrt(np.sum(m * m, axis=1))  # half-extent of the ellipsoid along each axis
    conv = np.array([1e3] * 3 + [np.degrees(1.0)] * 3)
    lin = np.asarray(record["workspace"]["axis_reach_mm_or_deg"], float)
    r = g.reach
    ask_m, ask_p = g.requirements.box_minus * conv, g.requirements.box_plus * conv
    names = ("x (mm)", "y (mm)", "z (mm)", "rx (deg)", "ry (deg)", "rz (deg)")
    rows = tuple(
        (
            names[i],
            f"±{extent[i] * conv[i]:.3g}",
            f"−{lin[2 * i + 1]:.3g} / +{lin[2 * i]:.3g}",
            f"−{r.axis_minus[i] * conv[i]:.3g} / +{r.axis_plus[i] * conv[i]:.3g}",
            f"−{ask_m[i]:.3g} / +{ask_p[i]:.3g}",
        )
        for i in range(6)
    )
    text = (
        "Three views of reach, in the same units. The manipulability ellipsoid is local and "
        "linear: the head motion of every pressure change within ± half the pressure ranges, "
        "about the hold, with no limit on the contacts. The linear workspace adds the pressure "
        "limits. The trusted reach adds the skin-pressure limit, the friction cones and the "
        "normal-force floor, and its box is verified vertex by vertex on the nonlinear contact "
        f"model. Trusted box fraction {_fmt(req['reach']['fraction'])}, limited by "
        f"{req['reach']['limited_by']}.",
    )
    table = Table(("axis", "ellipsoid", "linear reach (limits)", "trusted reach", "required"), rows)
    return Section("Ellipsoid against verified reach", text, (table,))


def _tradeoff_section(name: str, tradeoff) -> Section | None:
    if not tradeoff:
        return None
    sq = np.array([t.squeeze for t in tradeoff])
    box = np.array([t.box_fraction for t in tradeoff])
    skin = np.array([t.peak_skin_kpa for t in tradeoff])
    rows = tuple(
        (
            f"{t.floor_fraction:.2f}",
            f"{t.squeeze:.3g}",
            f"{t.peak_skin_kpa:.3g}",
            f"{t.box_fraction:.3g}",
        )
        for t in tradeoff
    )
    fig = Figure(
        "tradeoff.png",
        figures.png_bytes(figures.tradeoff(sq, box, skin, f"{name}: gentleness against authority")),
        "Squeeze against the reachable box fraction (skin limit lifted; the labels give each "
        "hold's peak skin pressure).",
    )
    return Section(
        "Gentleness against correction authority",
        (
            "The gentlest hold with the IABs' pressure floor raised step by step towards mid "
            "range: a harsher hold leaves more pressure room and friction reserve for corrections.",
        ),
        (Table(("floor raised", "squeeze ×W", "peak skin kPa", "box fraction"), rows),),
        (fig,),
    )


def _requirements_sections(result, record: dict, tradeoff) -> list[Section]:
    req = record.get("requirements")
    if req is None:
        return []
    out = [_verdict_section(req)]
    for s in (_reach_section(result, record), _tradeoff_section(result.mechanism.name, tradeoff)):
        if s is not None:
            out.append(s)
    return out


def build_report(result, record: dict, head, metrics_json: str, tradeoff=()) -> Report:
    """Assemble the report of one analysed layout.

    Parameters
    ----------
    result : LayoutAnalysis
    record : dict
        :func:`iabcli.analysis.analysis_record` of ``result`` (plus the layout file and hash).
    head : HeadModel
        For drawing the head surface.
    metrics_json : str
        The JSON text stored as ``metrics.json`` (identical to ``iab analyze --json``).
    tradeoff : sequence of TradeoffPoint
        :func:`iabcli.analysis.hold_tradeoff` of the layout (the gentleness curve).
    """
    mech = result.mechanism
    g = result.grasp
    name = mech.name
    ids = list(mech.ids)
    sections = []

    verts, faces = head_surface(head)
    fig_layout = Figure(
        "layout-3d.png",
        figures.png_bytes(
            figures.layout_3d(
                verts,
                faces,
                mech.mounts_m,
                mech.points_m,
                mech.normals,
                ids,
                f"{name}: IABs around the head",
            )
        ),
        "Layout in 3-D: head surface, IAB mounts (blue), contact points (red) and contact normals "
        "(green arrows, the direction each IAB pushes). Head frame IEC 61217: x left, y superior, z anterior.",
    )
    contact_rows = tuple(
        (
            c["id"],
            str(c["valve"]),
            ", ".join(f"{1e3 * v:.1f}" for v in c["point_m"]),
            ", ".join(f"{v:.3f}" for v in c["normal"]),
            f"{1e3 * c['standoff_m']:.1f}",
        )
        for c in record["contacts"]
    )
    sections.append(
        Section(
            "Layout and contacts",
            (
                f"{mech.n} IABs, contact model {mech.contact_model}, friction μ = {mech.friction:g}, "
                f"pressure limits {mech.p_min_pa / 1e3:.1f}–{mech.p_max_pa / 1e3:.1f} kPa "
                f"({mech.p_min_pa / PSI_PA:.1f}–{mech.p_max_pa / PSI_PA:.1f} psi), head mass {mech.head_mass_kg:g} kg.",
            ),
            (
                Table(
                    ("IAB", "valve", "contact point (mm)", "inward normal", "standoff (mm)"),
                    contact_rows,
                ),
            ),
            (fig_layout,),
        )
    )

    sections.append(
        Section(
            "Grasp matrix and force closure",
            (
                f"rank G = {record['rank_G']}, dim 𝒩(G) = {record['null_space_dim']}; grasp classes: "
                f"{', '.join(record['grasp_classes']) or 'none'}.",
                ("Unresisted head motions: " + "; ".join(record["unresisted_dofs"]) + ".")
                if record["unresisted_dofs"]
                else "Every head motion is resisted by some contact (rank 6).",
                f"Force closure: {'yes' if record['force_closure'] else 'no'} (margin "
                f"{_fmt(record['force_closure_margin'])}; normalisation in docs/model.md).",
            ),
        )
    )

    op = record["operating_point"]
    op_figs = []
    if op["feasible"]:
        p_kpa = np.array([op["pressures_kpa"][i] for i in ids])
        op_figs.append(
            Figure(
                "pressures.png",
                figures.png_bytes(
                    figures.pressures(
                        ids,
                        p_kpa,
                        mech.p_min_pa / 1e3,
                        mech.p_max_pa / 1e3,
                        f"{name}: operating pressures",
                    )
                ),
                "Operating pressure of each IAB (holding the head against gravity) against the pressure limits.",
            )
        )
        fn = np.array([op["normal_forces_n"][i] for i in ids])
        util = np.array(
            [
                np.nan if op["cone_utilisation"][i] is None else op["cone_utilisation"][i]
                for i in ids
            ]
        )
        op_figs.append(
            Figure(
                "contact-forces.png",
                figures.png_bytes(figures.contact_forces(ids, fn, util, f"{name}: contact forces")),
                "Normal force of each IAB and its friction-cone utilisation (1 = on the point of slipping).",
            )
        )
        rows = tuple(
            (
                i,
                f"{op['pressures_kpa'][i]:.2f}",
                f"{1e3 * op['pressures_kpa'][i] / PSI_PA:.2f}",
                f"{op['normal_forces_n'][i]:.2f}",
                _fmt(op["cone_utilisation"][i], ".2f"),
            )
            for i in ids
        )
        text = (
            f"Pressures within the limits hold the {mech.head_mass_kg:g} kg head against gravity with every "
            f"contact inside its friction cone by the margin {_fmt(op['cone_margin'], '.2f')}.",
        )
        tables: tuple[Table, ...] = (
            Table(
                ("IAB", "pressure (kPa)", "pressure (psi)", "normal force (N)", "cone utilisation"),
                rows,
            ),
        )
    else:
        text = (f"No pressures within the limits hold the head: {op['reason']}",)
        tables = ()
    sections.append(Section("Operating point under gravity", text, tables, tuple(op_figs)))

    man = record["manipulability"]
    if man is not None and g.manipulability is not None:
        m = g.manipulability
        t_mm = np.asarray(man["translational_semi_axes_mm"])
        r_deg = np.asarray(man["rotational_semi_axes_deg"])
        t_axes = np.asarray(m.translational_axes)
        r_axes = np.asarray(m.rotational_axes)
        figs = (
            Figure(
                "ellipsoids-3d.png",
                figures.png_bytes(
                    figures.ellipsoids_3d(
                        t_mm, t_axes, r_deg, r_axes, f"{name}: manipulability ellipsoids"
                    )
                ),
                "Translational (mm) and rotational (deg) manipulability ellipsoids: the head corrections "
                "reached when each pressure moves by up to half its range from the operating point.",
            ),
            Figure(
                "ellipsoids-planes.png",
                figures.png_bytes(
                    figures.ellipsoid_planes(
                        t_mm, t_axes, r_deg, r_axes, f"{name}: ellipsoids in the anatomical planes"
                    )
                ),
                "Projections of both ellipsoids on the coronal, sagittal and axial planes.",
            ),
            Figure(
                "singular-values.png",
                figures.png_bytes(
                    figures.singular_values(t_mm, r_deg, f"{name}: principal semi-axes")
                ),
                "Principal semi-axes of the translational and rotational ellipsoids.",
            ),
        )
        para = (
            f"Translational semi-axes {', '.join(f'{v:.3g}' for v in t_mm)} mm; rotational "
            f"{', '.join(f'{v:.3g}' for v in r_deg)} deg. Yoshikawa measure {_fmt(man['yoshikawa'])}, "
            f"condition number {_fmt(man['condition_number'])}, smallest singular value "
            f"{_fmt(man['sigma_min'])}.",
            ("Not controllable: " + "; ".join(man["uncontrollable_dofs"]) + ".")
            if man["uncontrollable_dofs"]
            else "All six DOFs are controllable.",
            f"Force (dual) ellipsoid semi-axes: {', '.join(f'{v:.3g}' for v in man['force_semi_axes_n'])} N; "
            f"moments {', '.join(f'{v:.3g}' for v in man['moment_semi_axes_nm'])} N·m.",
            "Kinematic (Plücker-line) singular values of the contact normals: "
            + ", ".join(f"{v:.3g}" for v in record["kinematic"]["singular_values"])
            + ".",
        )
        sections.append(Section("Manipulability", para, (), figs))
    else:
        sections.append(
            Section(
                "Manipulability",
                ("Not computed: there is no feasible operating point to linearise about.",),
            )
        )

    intf = record["internal_forces"]
    if intf is not None:
        sections.append(
            Section(
                "Internal forces",
                (
                    f"dim 𝒩(G) = {intf['null_space_dim']}; the pressures control {intf['controllable_dim']} of them. "
                    f"A squeeze that keeps every contact inside its cone within the pressure limits is "
                    f"{'feasible' if intf['squeeze_feasible'] else 'infeasible'} (best margin "
                    f"{_fmt(intf['squeeze_margin'])} N).",
                ),
                (
                    Table(
                        ("IAB", "squeeze pressure (kPa)"),
                        tuple((i, f"{intf['squeeze_pressures_kpa'][i]:.2f}") for i in ids),
                    ),
                ),
            )
        )

    w = record["wrench_capacity"]
    units = ["N" if d.lstrip("+−-").startswith("force") else "N·m" for d in w["directions"]]
    sections.append(
        Section(
            "Wrench capacity",
            (
                f"Largest disturbance resisted along each ± axis within the pressure limits and friction cones. "
                f"Worst force direction: {w['worst_force'][0]} ({_fmt(w['worst_force'][1])} N, "
                f"{_fmt(w['worst_force'][1] / w['head_weight_n'] if w['worst_force'][1] else None)} × the head's "
                f"weight {w['head_weight_n']:.1f} N); worst moment: {w['worst_moment'][0]} ({_fmt(w['worst_moment'][1])} N·m).",
            ),
            (
                Table(
                    ("direction", "capacity", "unit"),
                    tuple(
                        (d, _fmt(c), u)
                        for d, c, u in zip(w["directions"], w["capacity"], units, strict=False)
                    ),
                ),
            ),
            (
                Figure(
                    "wrench-capacity.png",
                    figures.png_bytes(
                        figures.wrench_capacity(
                            list(w["directions"]),
                            np.asarray(w["capacity"], float),
                            units,
                            w["head_weight_n"],
                            f"{name}: wrench capacity",
                        )
                    ),
                    "Wrench capacity along the 12 ± axis directions against the head weight.",
                ),
            ),
        )
    )

    ws = record["workspace"]
    if ws is not None:
        reach = np.asarray(ws["axis_reach_mm_or_deg"], float)
        box = np.concatenate([1e3 * mech.correction_box[:3], np.degrees(mech.correction_box[3:])])
        sections.append(
            Section(
                "Workspace",
                (
                    f"Head corrections reachable within the pressure limits (linearised). The required box "
                    f"±{box[0]:g} mm, ±{box[3]:g}° {'fits' if ws['fits'] else 'does NOT fit'}: "
                    f"{100 * ws['box_scale']:.1f}% of it is reachable"
                    + (f", limited by {', '.join(ws['limiting'])}." if not ws["fits"] else "."),
                ),
                (
                    Table(
                        ("direction", "reach"),
                        tuple(
                            (d, f"{r:.3g}") for d, r in zip(ws["directions"], reach, strict=False)
                        ),
                    ),
                ),
                (
                    Figure(
                        "workspace.png",
                        figures.png_bytes(
                            figures.workspace(
                                reach[1::2],
                                reach[0::2],
                                box,
                                f"{name}: reach against the required correction box",
                            )
                        ),
                        "Reach along each DOF in both directions (mm, deg) against the required correction box (red).",
                    ),
                ),
            )
        )

    sections += _requirements_sections(result, record, tradeoff)
    if record.get("notes"):
        sections.append(Section("Notes", tuple(record["notes"])))
    return Report(
        title=f"Manipulability report: {name}",
        subtitle=f"Layout {record.get('layout_file', '')} (sha256 {record.get('layout_sha256', '')[:12]}…)",
        sections=tuple(sections),
        metrics_json=metrics_json,
    )
