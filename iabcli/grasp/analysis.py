"""One entry point for the full grasp analysis of a layout's contacts (issue 2 items 4–5, issue 4).

:func:`analyze_contacts` chains: grasp matrix and classes → force closure → operating point under
gravity → linearised compliant model at that point → manipulability (compliant, force, kinematic)
→ internal forces and best squeeze → wrench capacity → workspace.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ..errors import InputError
from ..geometry.arrays import BoolArray, FloatArray
from .actuators import (
    ActuatorModel,
    contact_radii_m,
    force_gains_n_per_pa,
    normal_forces_n,
    normal_stiffnesses_n_per_m,
    usable_pressure_range,
)
from .closure import ClosureResult, force_closure
from .contact_model import ContactModel
from .hold_stiffness import StiffenedHold, stiffened_hold
from .internal import InternalForces, internal_forces
from .linear_model import TANGENTIAL_RATIO, TORSION_FACTOR, LinearModel, linear_model
from .manipulability import (
    ForceEllipsoid,
    KinematicManipulability,
    Manipulability,
    force_ellipsoid,
    kinematic_manipulability,
    manipulability,
    unconstrained_by_normals,
    uncontrollable_dofs,
)
from .matrix import (
    GraspClasses,
    actuation_jacobian,
    characteristic_length_m,
    check_model,
    grasp_classes,
    grasp_matrix,
    grasp_null_space,
    plucker_lines,
)
from .operating import (
    HoldObjective,
    OperatingPoint,
    gravity_wrench,
    nonlinear_statics,
    operating_point,
)
from .requirements import ClinicalRequirements, Verdict, judge, pose_gravity_wrenches
from .trusted_workspace import BoxReach, BoxVerification, reachable_box, verify_box
from .workspace import DEFAULT_CORRECTION_BOX, Workspace, workspace
from .wrench import WrenchCapacity, wrench_capacity


def normal_contact_stiffness(
    standoff_stiffness_n_per_m: ArrayLike, normals: ArrayLike, axes: ArrayLike | None = None
) -> FloatArray:
    """Contact stiffness along the normal from ``k_s = −∂F_n/∂s`` along the IAB axis.

    A normal displacement δ of the head's surface changes the standoff measured along the axis
    ``a_i`` by ``δ/(n_i·a_i)`` (the ray meets the tangent plane), so ``k_n = k_s/(n_i·a_i)``;
    equal when the IAB pushes head-on. ``n·a`` is clipped at 0.05 (grazing IABs).

    Parameters
    ----------
    standoff_stiffness_n_per_m : ndarray (n,)
    normals : ndarray (n, 3)
        Inward normals.
    axes : ndarray (n, 3), optional
        IAB axes (unit); head-on when omitted.
    """
    k = np.asarray(standoff_stiffness_n_per_m, dtype=float)
    if axes is None:
        return k
    cos = np.sum(np.asarray(normals, float) * np.asarray(axes, float), axis=-1)
    kn: FloatArray = k / np.clip(cos, 0.05, 1.0)
    return kn


@dataclass(frozen=True)
class GraspAnalysis:
    """Everything the grasp core computes for one layout.

    Attributes
    ----------
    model : str
    length_m : float
        Characteristic length (RMS contact distance from the head origin) [m].
    grasp_matrix : ndarray (6, n·m_c)
    rank_g : int
    null_space : ndarray (n·m_c, d)
    classes : GraspClasses
    plucker : ndarray (n, 6)
    closure : ClosureResult
        Uses ``gamma_m`` if given, else γ = 2μc/3 from the operating-point patch radii.
    operating : OperatingPoint
    linear : LinearModel or None
        ``None`` when the operating point is infeasible (unless ``linearise_when_infeasible``).
    manipulability : Manipulability or None
    force_ellipsoid : ForceEllipsoid or None
    kinematic : KinematicManipulability
    uncontrollable_dofs : tuple of str
    unconstrained_by_normals : tuple of str
    internal : InternalForces or None
    wrench_capacity : WrenchCapacity
    workspace : Workspace or None
    pressure_scale_pa : ndarray (n,)
        ``ΔP`` used for the manipulability (half the requested pressure range).
    pressure_min_pa, pressure_max_pa : ndarray (n,)
        The limits actually used: the requested ones shrunk to the actuator model's domain.
    notes : tuple of str
        Why any limit was shrunk.
    requirements : ClinicalRequirements or None
        What the verdict judges against (``None``: the first version's analysis, no verdict).
    reach : BoxReach or None
        The reachable fraction of the required box with every hold constraint.
    verification : BoxVerification or None
        Its vertices checked on the nonlinear contact model.
    verdict : Verdict or None
    stiffened : StiffenedHold or None
        How the hold meets the holding-stiffness floor (:mod:`.hold_stiffness`): the gentlest
        hold, or the gentlest with the IAB floor raised for it; ``None`` without requirements or
        for the mid-range hold.
    """

    model: str
    length_m: float
    grasp_matrix: FloatArray
    rank_g: int
    null_space: FloatArray
    classes: GraspClasses
    plucker: FloatArray
    closure: ClosureResult
    operating: OperatingPoint
    linear: LinearModel | None
    manipulability: Manipulability | None
    force_ellipsoid: ForceEllipsoid | None
    kinematic: KinematicManipulability
    uncontrollable_dofs: tuple[str, ...]
    unconstrained_by_normals: tuple[str, ...]
    internal: InternalForces | None
    wrench_capacity: WrenchCapacity
    workspace: Workspace | None
    pressure_scale_pa: FloatArray
    pressure_min_pa: FloatArray
    pressure_max_pa: FloatArray
    notes: tuple[str, ...]
    requirements: ClinicalRequirements | None = None
    reach: BoxReach | None = None
    verification: BoxVerification | None = None
    verdict: Verdict | None = None
    stiffened: StiffenedHold | None = None

    def as_record(self, ids: Sequence[str] | None = None) -> dict[str, Any]:
        """Plain-Python (JSON-ready) record with the keys of issue 2 item 6 / issue 4 item 8.

        Parameters
        ----------
        ids : sequence of str, optional
            IAB ids in contact order (indices otherwise).

        Returns
        -------
        dict
            ``rank_G``, ``force_closure``, ``force_closure_margin``, ``null_space_dim``,
            ``grasp_classes``, ``operating_point``, ``manipulability``, ``internal_forces``,
            ``wrench_capacity``, ``workspace`` (floats in the units their key names).
        """
        op = self.operating
        n = op.pressures_pa.shape[0]
        names = list(ids) if ids is not None else [str(i) for i in range(n)]
        fl = _fl

        operating: dict[str, Any] = {
            "feasible": bool(op.feasible),
            "reason": op.reason,
            "pressures_kpa": dict(
                zip(names, (op.pressures_pa / 1e3).round(4).tolist(), strict=False)
            ),
            "contact_forces_n": dict(
                zip(names, [row.round(5).tolist() for row in op.contact_forces], strict=False)
            ),
            "normal_forces_n": dict(zip(names, op.normal_forces_n.round(5).tolist(), strict=False)),
            "cone_utilisation": dict(
                zip(names, [fl(u) for u in op.cone_utilisation], strict=False)
            ),
            "cone_margin": fl(op.cone_margin),
        }
        out: dict[str, Any] = {
            "rank_G": int(self.rank_g),
            "force_closure": bool(self.closure.force_closure),
            "force_closure_margin": fl(self.closure.margin),
            "null_space_dim": int(self.null_space.shape[1]),
            "grasp_classes": list(self.classes.labels),
            "notes": list(self.notes),
            "unresisted_dofs": list(self.classes.unresisted),
            "operating_point": operating,
            "manipulability": None,
            "internal_forces": None,
            "wrench_capacity": {
                "directions": list(self.wrench_capacity.direction_names),
                "capacity": self.wrench_capacity.capacity.round(5).tolist(),
                "head_weight_n": fl(self.wrench_capacity.head_weight_n),
                "worst_force": [
                    self.wrench_capacity.worst_force[0],
                    fl(self.wrench_capacity.worst_force[1]),
                ],
                "worst_moment": [
                    self.wrench_capacity.worst_moment[0],
                    fl(self.wrench_capacity.worst_moment[1]),
                ],
                "worst_overall": self.wrench_capacity.worst_overall[0],
            },
            "workspace": None,
            "kinematic": {
                "singular_values": self.kinematic.singular_values.round(8).tolist(),
                "yoshikawa": fl(self.kinematic.yoshikawa),
                "unconstrained_by_normals": list(self.unconstrained_by_normals),
            },
        }
        if self.manipulability is not None:
            m = self.manipulability
            fe = self.force_ellipsoid
            assert fe is not None  # built together with the manipulability
            out["manipulability"] = {
                "translational_semi_axes_mm": m.translational_semi_axes_mm.round(6).tolist(),
                "translational_axes": m.translational_axes.T.round(6).tolist(),
                "rotational_semi_axes_deg": m.rotational_semi_axes_deg.round(6).tolist(),
                "rotational_axes": m.rotational_axes.T.round(6).tolist(),
                "singular_values": m.singular_values.round(10).tolist(),
                "yoshikawa": fl(m.yoshikawa),
                "condition_number": fl(m.condition_number),
                "sigma_min": fl(m.sigma_min),
                "uncontrollable_dofs": list(self.uncontrollable_dofs),
                "force_semi_axes_n": fe.force_semi_axes_n.round(6).tolist(),
                "moment_semi_axes_nm": fe.moment_semi_axes_nm.round(6).tolist(),
            }
        if self.internal is not None:
            i = self.internal
            out["internal_forces"] = {
                "null_space_dim": int(i.null_space_dim),
                "controllable_dim": int(i.controllable_dim),
                "squeeze_feasible": bool(i.squeeze_feasible),
                "squeeze_margin": fl(i.squeeze_margin_n),
                "squeeze_pressures_kpa": dict(
                    zip(names, (i.squeeze_pressures_pa / 1e3).round(4).tolist(), strict=False)
                ),
                "controllable_closure_margin": fl(i.controllable_closure_margin),
            }
        if self.workspace is not None:
            w = self.workspace
            reach = w.axis_reach.copy()
            reach[:6] *= 1e3
            reach[6:] = np.degrees(reach[6:])
            out["workspace"] = {
                "directions": list(w.direction_names),
                "axis_reach_mm_or_deg": reach.round(6).tolist(),
                "box_scale": fl(w.box_scale),
                "fits": bool(w.fits),
                "limiting": list(w.limiting),
            }
        if self.requirements is not None:
            operating.update(self._hold_record(names))
            out["requirements"] = self._requirements_record()
        return out

    def _hold_record(self, names: list[str]) -> dict[str, Any]:
        op = self.operating
        skin = op.skin_pressure_pa if op.skin_pressure_pa is not None else op.pressures_pa
        return {
            "objective": str(op.objective),
            "skin_pressure_kpa": dict(zip(names, (skin / 1e3).round(4).tolist(), strict=True)),
            "squeeze_n": round(op.squeeze_n, 5),
        }

    def _requirements_record(self) -> dict[str, Any]:
        assert self.requirements is not None and self.verdict is not None
        out: dict[str, Any] = {"asked": self.requirements.as_record()}
        out.update(self.verdict.as_record())
        out["statement"] = self.verdict.statement()
        r = self.reach
        if r is not None:

            def both(v: FloatArray) -> list[float]:
                return [*(v[:3] * 1e3).round(6).tolist(), *np.degrees(v[3:]).round(6).tolist()]

            out["reach"] = {
                "fraction": _fl(r.fraction),
                "limited_by": r.limited_by,
                "axis_minus_mm_or_deg": both(r.axis_minus),
                "axis_plus_mm_or_deg": both(r.axis_plus),
                "fraction_without": {k: _fl(v) for k, v in r.relaxed.items()},
            }
        st = self.stiffened
        if st is not None:
            out["hold"] = {
                "floor_raised": bool(st.raised),
                "floor_kpa": np.round(st.floor_pa / 1e3, 6).tolist(),
                "stiffness_attainable": bool(st.attainable),
                "gentlest_translation_mm": _fl(st.gentlest_translation_m * 1e3),
                "gentlest_rotation_deg": _fl(np.degrees(st.gentlest_rotation_rad)),
                "firmest_translation_mm": _fl(st.firmest_translation_m * 1e3),
                "firmest_rotation_deg": _fl(np.degrees(st.firmest_rotation_rad)),
            }
        v = self.verification
        if v is not None:
            out["verification"] = {
                "fraction": _fl(v.fraction),
                "vertices": int(v.reached.size),
                "reached": int(np.sum(v.reached)),
                "max_pose_error_mm": _fl(np.max(v.pose_error[:, 0]) * 1e3),
                "max_pose_error_deg": _fl(np.degrees(np.max(v.pose_error[:, 1]))),
                "max_cone_utilisation": _fl(np.max(v.cone_utilisation)),
            }
        return out


def analyze_contacts(
    points_m: FloatArray,
    frames: FloatArray,
    standoff_m: FloatArray,
    model: str,
    mu: float,
    gamma_m: ArrayLike | None,
    actuators: Sequence[ActuatorModel],
    p_min_pa: ArrayLike,
    p_max_pa: ArrayLike,
    head_mass_kg: float,
    correction_box: ArrayLike = DEFAULT_CORRECTION_BOX,
    com_m: ArrayLike | None = None,
    axes: ArrayLike | None = None,
    cone_margin: float = 0.2,
    tangential_ratio: float = TANGENTIAL_RATIO,
    torsion_factor: float = TORSION_FACTOR,
    linearise_when_infeasible: bool = False,
    ids: Sequence[str] | None = None,
    requirements: ClinicalRequirements | None = None,
    actuated: ArrayLike | None = None,
    support_area_m2: ArrayLike | None = None,
    verify: bool = True,
) -> GraspAnalysis:
    """Full grasp analysis of ``n`` contacts.

    Parameters
    ----------
    points_m : ndarray, shape (n, 3)
        Contact points in the head frame [m] (origin = head reference point).
    frames : ndarray, shape (n, 3, 3)
        Contact frames, columns (x tangent, y tangent, z inward normal).
    standoff_m : ndarray, shape (n,)
        IAB mount-to-contact distances at the nominal pose [m].
    model : str
        ``"soft-finger"``, ``"point-with-friction"`` or ``"frictionless"``.
    mu : float
        Friction coefficient.
    gamma_m : float, ndarray (n,) or None
        Torsional friction length [m]; ``None``: γ = 2μc/3 from the patch radius.
    actuators : sequence of ActuatorModel, length n
    p_min_pa, p_max_pa : float or ndarray (n,)
        Gauge pressure limits [Pa].
    head_mass_kg : float
    correction_box : sequence of 6 floats
        Required correction half-widths (x, y, z [m], rx, ry, rz [rad]).
    com_m : ndarray (3,), optional
        Head centre of mass (head frame) [m]; the origin by default.
    axes : ndarray (n, 3), optional
        IAB axes (default: the inward normals): for the grasp classes and the normal contact
        stiffness (:func:`normal_contact_stiffness`).
    cone_margin : float
        Required margin of the operating point (utilisation ≤ 1 − margin).
    tangential_ratio, torsion_factor : float
        Dome stiffness model (:mod:`.linear_model`).
    linearise_when_infeasible : bool
        Also build the linear model, manipulability, internal forces and workspace at the
        best-effort pressures of an infeasible operating point (``operating.feasible`` stays
        False); by default they are ``None`` then.
    ids : sequence of str, optional
        IAB names, used in messages (an infeasible operating point names its IABs).
    requirements : ClinicalRequirements, optional
        Hold by its objective in all its poses with its cone margin and force floor, compute the
        trusted reach of its box, verify it on the nonlinear model and judge (``verdict``);
        without it, the first version's mid-range hold and no verdict.
    actuated : (n,) bool, optional
        False for a passive support: no pressure input (its limits collapse to 0).
    support_area_m2 : (n,), optional
        Contact area of each passive support (NaN for IABs) [m²].
    verify : bool
        Check the claimed box on the nonlinear model (the costly part of the verdict; synthesis
        ranks without it and verifies its best design).

    Returns
    -------
    GraspAnalysis
    """
    check_model(model)
    c = np.asarray(points_m, dtype=float)
    r = np.asarray(frames, dtype=float)
    s = np.asarray(standoff_m, dtype=float)
    n = c.shape[0]
    length = float(characteristic_length_m(c))
    length = length if length > 0 else 1.0
    g = grasp_matrix(c, r, model)
    classes = grasp_classes(g, actuation_jacobian(r, model, axes), length)
    ns = grasp_null_space(g, length)
    plu = plucker_lines(c, r[:, :, 2])
    act = np.ones(n, bool) if actuated is None else np.asarray(actuated, bool)
    p_lo_req = np.where(act, np.broadcast_to(np.asarray(p_min_pa, float), (n,)), 0.0)
    p_hi_req = np.where(act, np.broadcast_to(np.asarray(p_max_pa, float), (n,)), 0.0)
    area = None
    if support_area_m2 is not None and not act.all():
        area = np.where(act, np.nan, np.asarray(support_area_m2, float))
    p_lo, p_hi = usable_pressure_range(actuators, s, p_lo_req, p_hi_req)
    notes = []
    for i in np.flatnonzero(~np.isfinite(p_lo)):
        notes.append(
            f"IAB {i}: the actuator model accepts no pressure in the limits at its "
            f"standoff {s[i] * 1e3:.1f} mm"
        )
    for i in np.flatnonzero(np.isfinite(p_hi) & (p_hi < p_hi_req * (1 - 1e-9))):
        notes.append(
            f"IAB {i}: maximum pressure reduced to {p_hi[i] / 1e3:.2f} kPa (the "
            f"actuator model's domain at standoff {s[i] * 1e3:.1f} mm)"
        )
    for i in np.flatnonzero(np.isfinite(p_lo) & (p_lo > p_lo_req * (1 + 1e-9))):
        notes.append(
            f"IAB {i}: minimum pressure raised to {p_lo[i] / 1e3:.2f} kPa (the "
            f"actuator model's domain)"
        )
    if not np.all(np.isfinite(p_lo)):
        bad = int(np.flatnonzero(~np.isfinite(p_lo))[0])
        raise InputError(notes[0].split(": ", 1)[1], key=f"iabs[{bad}]")
    scale = 0.5 * (p_hi_req - p_lo_req)

    hold: dict[str, Any] = {"ids": ids}
    if requirements is not None:
        cone_margin = requirements.cone_margin
        hold.update(
            min_normal_force_n=requirements.min_normal_force_n,
            objective=requirements.objective,
            gravity_wrenches=pose_gravity_wrenches(requirements, head_mass_kg, com_m),
            skin_area_m2=area,
        )
    op = operating_point(
        c, r, s, model, mu, gamma_m, actuators, p_lo, p_hi, head_mass_kg, com_m, cone_margin,
        **hold,
    )  # fmt: skip
    stiffened = None
    if requirements is not None and HoldObjective(requirements.objective) != (
        HoldObjective.MID_RANGE
    ):
        stiffened = stiffened_hold(
            requirements,
            op,
            lambda floor: operating_point(
                c,
                r,
                s,
                model,
                mu,
                gamma_m,
                actuators,
                floor,
                p_hi,
                head_mass_kg,
                com_m,
                cone_margin,
                **hold,
            ),
            lambda o: _linear_at(
                o, g, model, actuators, s, r, axes, length, tangential_ratio, torsion_factor
            ),
            p_lo,
            p_hi,
            act,
        )
        op = stiffened.operating
    gam = op.gamma_m if gamma_m is None else np.broadcast_to(np.asarray(gamma_m, float), (n,))
    closure = force_closure(
        g, model, mu, gam if model == ContactModel.SOFT_FINGER else None, length
    )
    kin = kinematic_manipulability(plu, length)
    wg = gravity_wrench(head_mass_kg, com_m)
    f_lo = normal_forces_n(actuators, p_lo, s)
    f_hi = normal_forces_n(actuators, p_hi, s)
    cap = wrench_capacity(g, model, f_lo, f_hi, mu, gam, wg, length)

    lin = man = fel = internal = ws = None
    unc: tuple[str, ...] = ()
    if op.feasible or (linearise_when_infeasible and np.all(np.isfinite(op.pressures_pa))):
        p = op.pressures_pa
        lin = (
            stiffened.linear
            if stiffened is not None and stiffened.linear is not None
            else _linear_at(
                op, g, model, actuators, s, r, axes, length, tangential_ratio, torsion_factor
            )
        )
        man = manipulability(lin.manipulation, scale, length)
        fel = force_ellipsoid(lin.blocked_wrench_map, scale)
        unc = uncontrollable_dofs(lin.manipulation, scale, length)
        internal = internal_forces(
            g, model, lin.internal_force_map, op.contact_forces, p, p_lo, p_hi, mu, gam, length
        )
        ws = workspace(lin.manipulation, p, p_lo, p_hi, correction_box)
    extra: dict[str, Any] = {}
    if requirements is not None:
        extra = _judged(
            requirements, op, lin, c, r, s, axes, actuators, model, mu, gam, p_lo, p_hi,
            head_mass_kg, com_m, act, ids, verify, stiffened, area,
        )  # fmt: skip
    return GraspAnalysis(
        model,
        length,
        g,
        classes.rank_g,
        ns,
        classes,
        plu,
        closure,
        op,
        lin,
        man,
        fel,
        kin,
        unc,
        unconstrained_by_normals(plu, length),
        internal,
        cap,
        ws,
        scale,
        p_lo,
        p_hi,
        tuple(notes),
        **extra,
    )


def _judged(
    req: ClinicalRequirements,
    op: OperatingPoint,
    lin: LinearModel | None,
    c: FloatArray,
    r: FloatArray,
    s: FloatArray,
    axes: ArrayLike | None,
    actuators: Sequence[ActuatorModel],
    model: str,
    mu: float,
    gam: FloatArray,
    p_lo: FloatArray,
    p_hi: FloatArray,
    mass: float,
    com: ArrayLike | None,
    act: BoolArray,
    ids: Sequence[str] | None,
    verify: bool = True,
    stiffened: StiffenedHold | None = None,
    area: FloatArray | None = None,
) -> dict[str, Any]:
    """Trusted reach, its nonlinear verification and the verdict (see :func:`analyze_contacts`)."""
    reach = verification = None
    # trusted_workspace annotates its boolean ``actuated`` mask as FloatArray (it converts with
    # np.asarray(actuated, bool)); the ignores go once that annotation is BoolArray.
    if lin is not None:
        reach = reachable_box(
            lin.manipulation, lin.internal_force_map, op.contact_forces, model, mu, gam,
            op.pressures_pa, p_lo, p_hi, req.box_minus, req.box_plus,
            act,  # type: ignore[arg-type]
            req.skin_pressure_max_pa, req.min_normal_force_n, area,
        )  # fmt: skip
        statics = nonlinear_statics(
            c, r, s, actuators, model, op.contact_forces, lin.stiffness_diag, mass, com, axes
        )
        frac = min(reach.fraction, 1.0)
        verification = None if frac <= 0 or not verify else verify_box(
            statics, frac, reach.vertices, reach.pressures_pa, reach.p_lo_pa, reach.p_hi_pa, mu,
            act,  # type: ignore[arg-type]
            op.pressures_pa,
        )  # fmt: skip
    verdict = judge(req, op, lin, reach, verification, mass, ids, stiffened)
    return {
        "requirements": req,
        "reach": reach,
        "verification": verification,
        "verdict": verdict,
        "stiffened": stiffened,
    }


def _linear_at(
    op: OperatingPoint,
    g: FloatArray,
    model: str,
    actuators: Sequence[ActuatorModel],
    s: FloatArray,
    r: FloatArray,
    axes: ArrayLike | None,
    length: float,
    tangential_ratio: float,
    torsion_factor: float,
) -> LinearModel:
    """The linear compliant model at the hold ``op`` (its pressures and standoffs)."""
    p = op.pressures_pa
    kn = normal_contact_stiffness(normal_stiffnesses_n_per_m(actuators, p, s), r[:, :, 2], axes)
    gain = force_gains_n_per_pa(actuators, p, s)
    rad = contact_radii_m(actuators, p, s)
    return linear_model(g, model, kn, gain, rad, length, tangential_ratio, torsion_factor)


def _fl(x: Any) -> float | None:
    v = float(x)
    return v if np.isfinite(v) else None
