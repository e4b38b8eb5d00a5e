"""Figures of schedules and simulations: target vs predicted pose, errors, pressures vs limits.

Object-oriented matplotlib only (``matplotlib.figure.Figure``; no pyplot state), so figures can
be made from threads and never open windows.
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

_AXES = ("x", "y", "z")
_COLOURS = ("tab:red", "tab:green", "tab:blue")


def tracking_figure(
    t_s,
    pose,
    pressures_pa,
    p_min_pa: float,
    p_max_pa: float,
    ids,
    target_t_s=None,
    target_pose=None,
    commands_pa=None,
    tolerance_mm: float = 0.5,
    tolerance_deg: float = 0.5,
    title: str = "",
    beam_on=None,
    skin_pressure_pa=None,
    skin_limit_pa: float | None = None,
    pose_label: str = "predicted",
    alarm_t_s=None,
) -> Figure:
    """Four panels: translation and rotation (``pose_label`` solid, target dashed), tracking
    error against the tolerances, and the IAB pressures against their limits.

    Parameters
    ----------
    t_s : (N,) times [s]
    pose : (N, 6) predicted head pose (m, rad)
    pressures_pa : (N, n) actual pressures [Pa]
    p_min_pa, p_max_pa : pressure limits [Pa]
    ids : IAB ids (legend)
    target_t_s, target_pose : (M,), (M, 6) optional target trajectory
    commands_pa : (N, n) optional commanded pressures (dotted)
    tolerance_mm, tolerance_deg : tolerance lines of the error panel
    title : figure title
    beam_on : (N,) bool, optional — the beam gate; hold intervals are shaded on every panel
    skin_pressure_pa : (N, n) optional skin pressure per contact (a fifth panel, with
        ``skin_limit_pa``)
    pose_label : what the solid pose lines are ("predicted" by a model, "simulated")
    alarm_t_s : (A,) optional pressure-alarm times (ticks on the pressure panel)
    """
    t = np.asarray(t_s, float)
    pose = np.asarray(pose, float)
    panels = 5 if skin_pressure_pa is not None else 4
    fig = Figure(figsize=(8.0, 2.25 * panels), dpi=110, layout="constrained")
    axs = fig.subplots(panels, 1, sharex=True)
    have_target = target_pose is not None and target_t_s is not None
    if have_target:
        tt = np.asarray(target_t_s, float)
        tp = np.asarray(target_pose, float)
    for j in range(3):
        axs[0].plot(t, 1e3 * pose[:, j], color=_COLOURS[j], label=f"{_AXES[j]} {pose_label}")
        axs[1].plot(
            t, np.degrees(pose[:, 3 + j]), color=_COLOURS[j], label=f"r{_AXES[j]} {pose_label}"
        )
        if have_target:
            axs[0].plot(
                tt, 1e3 * tp[:, j], color=_COLOURS[j], ls="--", lw=1, label=f"{_AXES[j]} target"
            )
            axs[1].plot(
                tt,
                np.degrees(tp[:, 3 + j]),
                color=_COLOURS[j],
                ls="--",
                lw=1,
                label=f"r{_AXES[j]} target",
            )
    axs[0].set_ylabel("translation (mm)")
    axs[1].set_ylabel("rotation (deg)")
    legends = {0: 3, 1: 3, 2: 1, 3: 5, 4: 5}  # panel: legend columns (drawn last)
    if have_target:
        from ..control.simulate import tracking_errors

        e_mm, e_deg = tracking_errors(t, pose, tt, tp)
        axs[2].plot(t, e_mm, color="tab:purple", label="translation error (mm)")
        axs[2].plot(t, e_deg, color="tab:orange", label="rotation error (deg)")
        axs[2].axhspan(
            0.0,
            min(tolerance_mm, tolerance_deg),
            color="tab:green",
            alpha=0.08,
            label="within both tolerances",
        )
        if tolerance_deg != tolerance_mm:
            axs[2].axhline(
                tolerance_mm, color="tab:purple", ls=":", lw=1, label=f"{tolerance_mm:g} mm"
            )
            axs[2].axhline(
                tolerance_deg, color="tab:orange", ls=":", lw=1, label=f"{tolerance_deg:g}°"
            )
        else:
            axs[2].axhline(
                tolerance_mm,
                color="tab:purple",
                ls=":",
                lw=1,
                label=f"{tolerance_mm:g} mm / {tolerance_deg:g}° tolerance",
            )
        axs[2].set_ylabel("error (mm, deg)")
        axs[2].set_yscale("symlog", linthresh=0.01)
        axs[2].set_ylim(bottom=0.0)
    else:
        axs[2].plot(
            t,
            1e3 * np.linalg.norm(pose[:, :3], axis=1),
            color="tab:purple",
            label="|translation| (mm)",
        )
        axs[2].plot(
            t,
            np.degrees(np.linalg.norm(pose[:, 3:], axis=1)),
            color="tab:orange",
            label="|rotation| (deg)",
        )
        axs[2].set_ylabel("motion (mm, deg)")
    p = np.asarray(pressures_pa, float) / 1e3
    cmap = [f"C{k % 10}" for k in range(p.shape[1])]
    for k in range(p.shape[1]):
        axs[3].plot(t, p[:, k], color=cmap[k], lw=1.2, label=str(ids[k]))
        if commands_pa is not None:
            axs[3].plot(
                t, np.asarray(commands_pa, float)[:, k] / 1e3, color=cmap[k], lw=0.6, ls=":"
            )
    axs[3].axhline(p_min_pa / 1e3, color="k", ls="--", lw=1)
    axs[3].axhline(p_max_pa / 1e3, color="k", ls="--", lw=1, label="pressure limits")
    if commands_pa is not None:
        axs[3].plot([], [], color="0.3", lw=0.6, ls=":", label="commands")
    if alarm_t_s is not None and np.size(alarm_t_s):
        axs[3].plot(
            np.asarray(alarm_t_s, float),
            np.full(np.size(alarm_t_s), p_max_pa / 1e3),
            "|",
            color="tab:red",
            ms=8,
            label="pressure alarm",
        )
    axs[3].set_ylabel("bladder pressure (kPa)")
    if skin_pressure_pa is not None:
        sk = np.asarray(skin_pressure_pa, float) / 1e3
        for k in range(sk.shape[1]):
            axs[4].plot(t, sk[:, k], color=cmap[k], lw=1.0, label=str(ids[k]))
        if skin_limit_pa is not None:
            axs[4].axhline(skin_limit_pa / 1e3, color="tab:red", ls="--", lw=1, label="skin limit")
        axs[4].set_ylabel("skin pressure (kPa)")
        axs[4].set_ylim(bottom=0.0)
    axs[-1].set_xlabel("time (s)")
    if beam_on is not None:
        _shade_holds(axs, t, np.asarray(beam_on, bool))
    for k, ax in enumerate(axs):
        ax.grid(True, alpha=0.3)
        ax.legend(ncol=legends[k], fontsize=7, loc="best")
    if title:
        fig.suptitle(title)
    return fig


def _shade_holds(axs, t, beam_on) -> None:
    """Shade the intervals where the beam is held (grey) on every panel."""
    held = ~beam_on
    if not held.any():
        return
    edges = np.flatnonzero(np.diff(np.concatenate([[0], held.astype(int), [0]])))
    for k, (a, b) in enumerate(zip(edges[::2], edges[1::2], strict=True)):
        t0, t1 = t[a], t[min(b, t.size - 1)]
        for ax in axs:
            ax.axvspan(t0, t1, color="0.5", alpha=0.2, lw=0, label="beam held" if k == 0 else None)


def schedule_figure(run, target_t_s, target_pose) -> Figure:
    """:func:`tracking_figure` of a planned schedule (:class:`~iabcli.control.runs.ScheduleRun`):
    the model pose against the target and the modelled pressures against the limits."""
    res, plant = run.result, run.plant
    return tracking_figure(
        res.t_s,
        res.model_pose,
        res.model_pressures_pa,
        plant.p_min_pa,
        plant.p_max_pa,
        plant.ids,
        target_t_s,
        target_pose,
        res.commands_pa,
        run.tolerance_mm,
        run.tolerance_deg,
        title=f"schedule for {plant.mechanism.name}: model pose vs target",
        pose_label="model",
    )


def simulation_figure(run, title: str = "") -> Figure:
    """:func:`tracking_figure` of a simulated run (:class:`~iabcli.control.runs.SimulationRun`):
    pose against target, error against the tolerance band with beam-hold intervals shaded,
    pressures against their limits, skin pressure against its limit."""
    from ..control.runs import skin_limit_pa
    from ..grasp.skin import skin_pressure_pa

    sim, plant = run.simulation, run.plant
    tt, tp = (None, None) if run.target is None else run.target
    cl = run.closed_loop
    skin = skin_pressure_pa(plant.mechanism, sim.pressures_pa, sim.normal_force_n)
    return tracking_figure(
        sim.t_s,
        sim.pose,
        sim.pressures_pa,
        plant.p_min_pa,
        plant.p_max_pa,
        plant.ids,
        tt,
        tp,
        sim.commands_pa,
        run.tolerance_mm,
        run.tolerance_deg,
        title=title,
        beam_on=None if cl is None else cl.beam_on,
        skin_pressure_pa=skin,
        skin_limit_pa=skin_limit_pa(plant.mechanism),
        pose_label="simulated",
        alarm_t_s=None if cl is None else cl.pressure_alarm_t_s,
    )
