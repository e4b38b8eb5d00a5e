"""Matplotlib figures of an analysis. Figures draw results; they never recompute them.

Every function takes plain arrays (SI unless the name says otherwise), returns a
:class:`matplotlib.figure.Figure`, and labels axes with units and anatomical directions.
"""

from __future__ import annotations

import io

import numpy as np

# Figure objects without pyplot: no global state, no display needed, safe in threads
from matplotlib.figure import Figure

# IEC 61217: +x patient's left, +y superior, +z anterior
AXIS_LABELS = {
    0: "x: right (−) / left (+)",
    1: "y: inferior (−) / superior (+)",
    2: "z: posterior (−) / anterior (+)",
}
ROT_LABELS = {0: "x (pitch, nodding)", 1: "y (yaw, turning)", 2: "z (roll, tilting)"}
PLANES = {  # name: (horizontal axis, vertical axis)
    "coronal (x–y)": (0, 1),
    "sagittal (z–y)": (2, 1),
    "axial (x–z)": (0, 2),
}
DOF_WORDS = ("x (left)", "y (superior)", "z (anterior)", "rx (pitch)", "ry (yaw)", "rz (roll)")


def _new(figsize=(6.4, 4.8)) -> Figure:
    return Figure(figsize=figsize, dpi=110, layout="constrained")


def layout_3d(
    head_vertices_m: np.ndarray,
    head_faces: np.ndarray,
    mounts_m: np.ndarray,
    points_m: np.ndarray,
    normals: np.ndarray,
    ids: list[str],
    title: str,
) -> Figure:
    """The head surface, each IAB's mount and contact point, and the contact normals (mm)."""
    fig = _new((7.5, 6.5))
    ax = fig.add_subplot(projection="3d")
    v = 1e3 * np.asarray(head_vertices_m)
    ax.plot_trisurf(
        v[:, 0],
        v[:, 2],
        v[:, 1],
        triangles=np.asarray(head_faces),
        color="#f2d5c4",
        alpha=0.35,
        linewidth=0.1,
        edgecolor="#c9a38f",
    )
    m = 1e3 * np.asarray(mounts_m)
    p = 1e3 * np.asarray(points_m)
    n = np.asarray(normals)
    ax.scatter(m[:, 0], m[:, 2], m[:, 1], color="tab:blue", s=30, label="IAB mount (base centre)")
    ax.scatter(p[:, 0], p[:, 2], p[:, 1], color="tab:red", s=18, label="contact point")
    arrow = 25.0
    ax.quiver(
        p[:, 0] - arrow * n[:, 0],
        p[:, 2] - arrow * n[:, 2],
        p[:, 1] - arrow * n[:, 1],
        n[:, 0],
        n[:, 2],
        n[:, 1],
        length=arrow,
        color="tab:green",
        linewidth=1.2,
        label="contact normal (push direction)",
    )
    for i, name in enumerate(ids):
        ax.text(m[i, 0], m[i, 2], m[i, 1], f" {name}", fontsize=7)
    ax.set_xlabel("x, mm (left +)")
    ax.set_ylabel("z, mm (anterior +)")
    ax.set_zlabel("y, mm (superior +)")
    lim = np.abs(np.vstack([v, m])).max() * 1.05
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.set_zlim(-lim, lim)
    ax.set_box_aspect((1, 1, 1))
    ax.view_init(elev=20, azim=-60)
    ax.set_title(title)
    ax.legend(loc="upper left", fontsize=8)
    return fig


def _ellipsoid_surface(semi_axes: np.ndarray, axes: np.ndarray, n: int = 30):
    u, w = np.meshgrid(np.linspace(0, 2 * np.pi, n), np.linspace(0, np.pi, n))
    sphere = np.stack([np.cos(u) * np.sin(w), np.sin(u) * np.sin(w), np.cos(w)], axis=-1)
    return sphere @ (np.asarray(axes) * np.asarray(semi_axes)).T


def ellipsoids_3d(
    trans_semi_axes_mm: np.ndarray,
    trans_axes: np.ndarray,
    rot_semi_axes_deg: np.ndarray,
    rot_axes: np.ndarray,
    title: str,
) -> Figure:
    """The translational (mm) and rotational (deg) manipulability ellipsoids in 3-D.

    ``*_axes`` are ``(3, 3)`` with the principal directions as columns (head frame).
    """
    fig = _new((10, 4.8))
    for k, (semi, axes, unit, name) in enumerate(
        [
            (trans_semi_axes_mm, trans_axes, "mm", "translation"),
            (rot_semi_axes_deg, rot_axes, "deg", "rotation"),
        ]
    ):
        ax = fig.add_subplot(1, 2, k + 1, projection="3d")
        pts = _ellipsoid_surface(semi, axes)
        ax.plot_surface(
            pts[..., 0],
            pts[..., 2],
            pts[..., 1],
            color="tab:blue" if k == 0 else "tab:orange",
            alpha=0.35,
            linewidth=0,
        )
        for j in range(3):
            d = np.asarray(axes)[:, j] * semi[j]
            ax.plot([-d[0], d[0]], [-d[2], d[2]], [-d[1], d[1]], color="k", linewidth=1)
        lim = max(float(np.max(semi)), 1e-9) * 1.1
        ax.set_xlim(-lim, lim)
        ax.set_ylim(-lim, lim)
        ax.set_zlim(-lim, lim)
        ax.set_box_aspect((1, 1, 1))
        ax.set_xlabel(f"x, {unit} (left +)")
        ax.set_ylabel(f"z, {unit} (anterior +)")
        ax.set_zlabel(f"y, {unit} (superior +)")
        ax.set_title(
            f"{name} ellipsoid, semi-axes " + ", ".join(f"{s:.3g}" for s in semi) + f" {unit}",
            fontsize=9,
        )
    fig.suptitle(title)
    return fig


def ellipsoid_planes(
    trans_semi_axes_mm: np.ndarray,
    trans_axes: np.ndarray,
    rot_semi_axes_deg: np.ndarray,
    rot_axes: np.ndarray,
    title: str,
) -> Figure:
    """Sections of both ellipsoids' projections on the coronal, sagittal and axial planes."""
    fig = _new((11, 7))
    t = np.linspace(0, 2 * np.pi, 200)
    for row, (semi, axes, unit, name, colour) in enumerate(
        [
            (trans_semi_axes_mm, trans_axes, "mm", "translation", "tab:blue"),
            (rot_semi_axes_deg, rot_axes, "deg", "rotation", "tab:orange"),
        ]
    ):
        shape = np.asarray(axes) * np.asarray(semi)  # columns: semi-axis vectors
        for col, (plane, (h, v)) in enumerate(PLANES.items()):
            ax = fig.add_subplot(2, 3, 3 * row + col + 1)
            # projection of the ellipsoid {A u : |u| <= 1} on a coordinate plane is {P A u}
            proj = shape[[h, v], :]
            uu, ss, _ = np.linalg.svd(proj)
            circle = np.stack([np.cos(t), np.sin(t)])
            curve = uu @ (ss[:, None] * circle)
            ax.fill(curve[0], curve[1], color=colour, alpha=0.3)
            ax.plot(curve[0], curve[1], color=colour)
            lim = max(float(np.max(semi)), 1e-9) * 1.1
            ax.set_xlim(-lim, lim)
            ax.set_ylim(-lim, lim)
            ax.set_aspect("equal")
            ax.axhline(0, color="0.7", linewidth=0.5)
            ax.axvline(0, color="0.7", linewidth=0.5)
            if unit == "deg":
                ax.set_xlabel(f"rotation about {ROT_LABELS[h]}, deg", fontsize=8)
                ax.set_ylabel(f"rotation about {ROT_LABELS[v]}, deg", fontsize=8)
            else:
                ax.set_xlabel(f"{AXIS_LABELS[h]}, {unit}", fontsize=8)
                ax.set_ylabel(f"{AXIS_LABELS[v]}, {unit}", fontsize=8)
            ax.set_title(f"{name}: {plane}", fontsize=9)
    fig.suptitle(title)
    return fig


def singular_values(sigma_trans_mm: np.ndarray, sigma_rot_deg: np.ndarray, title: str) -> Figure:
    """Bar chart of the translational (mm) and rotational (deg) singular values."""
    fig = _new((8, 4))
    for k, (vals, unit, colour) in enumerate(
        [(sigma_trans_mm, "mm", "tab:blue"), (sigma_rot_deg, "deg", "tab:orange")]
    ):
        ax = fig.add_subplot(1, 2, k + 1)
        idx = np.arange(1, len(vals) + 1)
        ax.bar(idx, vals, color=colour)
        ax.set_xticks(idx)
        ax.set_xlabel("principal direction (largest first)")
        ax.set_ylabel(f"semi-axis, {unit}")
        ax.set_title(("translational" if k == 0 else "rotational") + " manipulability", fontsize=9)
        for i, v in enumerate(vals, start=1):  # i: the bar's x position (idx above)
            ax.text(i, v, f"{v:.3g}", ha="center", va="bottom", fontsize=8)
    fig.suptitle(title)
    return fig


def contact_forces(
    ids: list[str], normal_forces_n: np.ndarray, utilisation: np.ndarray, title: str
) -> Figure:
    """Normal force per IAB (N) and its friction-cone utilisation (0 = pure push, 1 = sliding)."""
    fig = _new((9, 4))
    x = np.arange(len(ids))
    ax = fig.add_subplot(1, 2, 1)
    ax.bar(x, normal_forces_n, color="tab:green")
    ax.set_xticks(x, ids, rotation=45, ha="right", fontsize=8)
    ax.set_ylabel("normal force, N")
    ax.set_title("contact normal forces at the operating point", fontsize=9)
    ax2 = fig.add_subplot(1, 2, 2)
    util = np.asarray(utilisation, float)
    ax2.bar(x, util, color=np.where(util > 0.9, "tab:red", "tab:purple"))
    ax2.axhline(1.0, color="tab:red", linestyle="--", label="cone boundary (slip)")
    ax2.set_xticks(x, ids, rotation=45, ha="right", fontsize=8)
    ax2.set_ylim(0, max(1.1, float(np.nanmax(util)) * 1.1 if util.size else 1.1))
    ax2.set_ylabel("friction-cone utilisation (–)")
    ax2.set_title("cone utilisation", fontsize=9)
    ax2.legend(fontsize=8)
    fig.suptitle(title)
    return fig


def pressures(
    ids: list[str], pressures_kpa: np.ndarray, p_min_kpa: float, p_max_kpa: float, title: str
) -> Figure:
    """Operating pressure per IAB against the pressure limits (kPa, with psi on the right)."""
    fig = _new((7, 4))
    ax = fig.add_subplot()
    x = np.arange(len(ids))
    ax.bar(x, pressures_kpa, color="tab:blue", label="operating pressure")
    ax.axhline(p_min_kpa, color="tab:gray", linestyle="--", label=f"min {p_min_kpa:.1f} kPa")
    ax.axhline(p_max_kpa, color="tab:red", linestyle="--", label=f"max {p_max_kpa:.1f} kPa")
    ax.set_xticks(x, ids, rotation=45, ha="right", fontsize=8)
    ax.set_ylabel("gauge pressure, kPa")
    ax.set_ylim(0, p_max_kpa * 1.15)
    sec = ax.secondary_yaxis(
        "right",
        functions=(lambda k: np.asarray(k) / 6.894757, lambda p: np.asarray(p) * 6.894757),
    )
    sec.set_ylabel("psi")
    ax.legend(fontsize=8, loc="upper left")
    ax.set_title(title)
    return fig


def wrench_capacity(
    labels: list[str], capacity: np.ndarray, units: list[str], weight_n: float, title: str
) -> Figure:
    """Largest resisted disturbance along each ± axis: forces (N) and moments (N·m)."""
    fig = _new((10, 4))
    cap = np.asarray(capacity, float)
    force = [i for i, u in enumerate(units) if u == "N"]
    moment = [i for i, u in enumerate(units) if u != "N"]
    for k, (sel, unit) in enumerate([(force, "N"), (moment, "N·m")]):
        ax = fig.add_subplot(1, 2, k + 1)
        x = np.arange(len(sel))
        ax.bar(x, cap[sel], color="tab:cyan" if k == 0 else "tab:olive")
        ax.set_xticks(x, [labels[i] for i in sel], rotation=45, ha="right", fontsize=8)
        ax.set_ylabel(f"largest resisted disturbance, {unit}")
        if k == 0:
            ax.axhline(
                weight_n, color="tab:red", linestyle="--", label=f"head weight {weight_n:.1f} N"
            )
            ax.legend(fontsize=8)
        ax.set_title("forces" if k == 0 else "moments about the head origin", fontsize=9)
    fig.suptitle(title)
    return fig


def workspace(reach_neg: np.ndarray, reach_pos: np.ndarray, box: np.ndarray, title: str) -> Figure:
    """Reach along each DOF (mm / deg, both signs) against the required correction box."""
    fig = _new((9, 4))
    for k, (sl, unit) in enumerate([(slice(0, 3), "mm"), (slice(3, 6), "deg")]):
        ax = fig.add_subplot(1, 2, k + 1)
        names = DOF_WORDS[sl]
        x = np.arange(3)
        ax.bar(x, np.asarray(reach_pos)[sl], color="tab:blue", label="reachable (+)")
        ax.bar(x, -np.asarray(reach_neg)[sl], color="tab:blue", alpha=0.5, label="reachable (−)")
        b = np.asarray(box)[sl]
        ax.hlines(b, x - 0.4, x + 0.4, color="tab:red", linestyle="--", label="required box")
        ax.hlines(-b, x - 0.4, x + 0.4, color="tab:red", linestyle="--")
        ax.set_xticks(x, names, fontsize=8)
        ax.set_ylabel(f"correction, {unit}")
        ax.axhline(0, color="0.5", linewidth=0.5)
        ax.legend(fontsize=7)
    fig.suptitle(title)
    return fig


def png_bytes(fig: Figure) -> bytes:
    """The figure as PNG bytes (the caller writes them atomically,
    :func:`iabcli.fileio.atomic_write_bytes`)."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return buf.getvalue()


def tradeoff(squeeze: np.ndarray, box: np.ndarray, skin_kpa: np.ndarray, title: str) -> Figure:
    """Squeeze (Σ F_n / weight) against the reachable box fraction, labelled by skin pressure."""
    fig = _new()
    ax = fig.add_subplot(111)
    ax.plot(squeeze, box, "o-")
    for x, y, p in zip(squeeze, box, skin_kpa, strict=True):
        ax.annotate(f"{p:.0f} kPa", (x, y), textcoords="offset points", xytext=(5, 5), fontsize=8)
    ax.axhline(1.0, color="r", lw=0.8, ls="--")
    ax.set_xlabel("squeeze Σ F_n / head weight")
    ax.set_ylabel("reachable fraction of the correction box")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    return fig
