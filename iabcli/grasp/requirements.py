"""Clinical requirements of a head holder and the verdict of one analysed layout (issue 13).

A :class:`ClinicalRequirements` states what the clinic needs: the correction box (per axis, ± or
asymmetric), the head poses to hold (couch tilts, each a gravity direction), the sustained skin
pressure limit, the squeeze limit ``Σ F_n / weight``, and the holding-stiffness floor (the largest
displacement a given disturbance force and moment may cause). :func:`judge` compares an analysis
with them and returns a :class:`Verdict`: one row per requirement with its value, limit, pass or
fail and what limits it. Defaults and their clinical sources: docs/requirements.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .operating import GRAVITY_M_S2, HoldObjective

__all__ = [
    "DEFAULT_REQUIREMENTS",
    "ClinicalRequirements",
    "Pose",
    "Verdict",
    "VerdictRow",
    "gravity_direction",
    "judge",
    "pose_gravity_wrenches",
    "worst_displacement",
]

FloatArray = NDArray[np.float64]


def gravity_direction(couch_pitch_rad: float, couch_roll_rad: float) -> FloatArray:
    """Head-frame direction of gravity with the couch tilted (IEC 61217 head frame, supine).

    Both are right-handed rotations of the couch: pitch about the patient's left–right axis x
    (head end up for a positive pitch), roll about the superior axis y (the patient's left side
    down for a positive roll). The head is fixed to the couch, so in its frame gravity turns
    the other way: ``ĝ = R_y(−roll) R_x(−pitch) (0, 0, −1)``.

    Returns
    -------
    (3,) unit vector
    """
    cp, sp = math.cos(couch_pitch_rad), math.sin(couch_pitch_rad)
    cr, sr = math.cos(couch_roll_rad), math.sin(couch_roll_rad)
    g = np.array([0.0, -sp, -cp])  # R_x(−pitch) (0, 0, −1)
    return np.array([cr * g[0] - sr * g[2], g[1], sr * g[0] + cr * g[2]])


@dataclass(frozen=True)
class Pose:
    """A head pose to hold: a couch tilt (0, 0 is supine on a level couch)."""

    name: str = "supine"
    couch_pitch_rad: float = 0.0
    couch_roll_rad: float = 0.0

    @property
    def gravity_direction(self) -> FloatArray:
        return gravity_direction(self.couch_pitch_rad, self.couch_roll_rad)


def _default_box() -> FloatArray:
    return np.array([0.003, 0.003, 0.003, *np.radians([2.0, 2.0, 2.0])])


@dataclass(frozen=True)
class ClinicalRequirements:
    """What the clinic needs of a holder (SI units).

    Attributes
    ----------
    box_minus, box_plus : (6,) arrays
        Required reach in the − and + direction of x, y, z [m] and rx, ry, rz [rad] (both ≥ 0).
    poses : tuple of Pose
        The poses the same hold must keep (the first is the nominal pose).
    skin_pressure_max_pa : float
        Sustained skin pressure limit [Pa].
    squeeze_max : float
        Largest ``Σ F_n / (m g)``.
    disturbance_force_n, disturbance_moment_nm : float
        The disturbance the hold must resist [N, N·m].
    max_translation_m, max_rotation_rad : float
        Largest head displacement that disturbance may cause [m, rad].
    objective : HoldObjective
        What the operating point minimises (peak skin pressure by default).
    cone_margin : float
        Friction-cone margin of the hold (utilisation ≤ 1 − margin).
    min_normal_force_n : float
        Normal-force floor of every contact [N].
    """

    box_minus: FloatArray = field(default_factory=_default_box)
    box_plus: FloatArray = field(default_factory=_default_box)
    poses: tuple[Pose, ...] = (Pose(),)
    skin_pressure_max_pa: float = 10e3
    squeeze_max: float = 3.0
    disturbance_force_n: float = 5.0
    disturbance_moment_nm: float = 0.25
    max_translation_m: float = 1e-3
    max_rotation_rad: float = math.radians(1.0)
    objective: HoldObjective = HoldObjective.PEAK_SKIN_PRESSURE
    cone_margin: float = 0.2
    min_normal_force_n: float = 0.1

    @property
    def box_half_widths(self) -> FloatArray:
        """Symmetric half-widths covering the box (the larger side per axis)."""
        return np.maximum(np.asarray(self.box_minus), np.asarray(self.box_plus))

    def box_vertices(self) -> FloatArray:
        """(6, K) vertices of the box (axes of zero width collapse)."""
        lo, hi = -np.asarray(self.box_minus, float), np.asarray(self.box_plus, float)
        pick = np.array(np.meshgrid(*[[0, 1]] * 6, indexing="ij")).reshape(6, -1)
        verts = np.where(pick == 1, hi[:, None], lo[:, None])
        return np.asarray(np.unique(verts.T, axis=0).T, dtype=float)

    def as_record(self) -> dict[str, Any]:
        m, p = np.asarray(self.box_minus), np.asarray(self.box_plus)
        return {
            "correction_box": {
                "minus_mm_or_deg": [*(m[:3] * 1e3).round(6), *np.degrees(m[3:]).round(6)],
                "plus_mm_or_deg": [*(p[:3] * 1e3).round(6), *np.degrees(p[3:]).round(6)],
            },
            "poses": [
                {
                    "name": q.name,
                    "couch_pitch_deg": round(math.degrees(q.couch_pitch_rad), 6),
                    "couch_roll_deg": round(math.degrees(q.couch_roll_rad), 6),
                }
                for q in self.poses
            ],
            "skin_pressure_max_kpa": self.skin_pressure_max_pa / 1e3,
            "squeeze_max": self.squeeze_max,
            "disturbance_force_n": self.disturbance_force_n,
            "disturbance_moment_nm": self.disturbance_moment_nm,
            "max_translation_mm": self.max_translation_m * 1e3,
            "max_rotation_deg": math.degrees(self.max_rotation_rad),
            "objective": str(self.objective),
            "cone_margin": self.cone_margin,
            "min_normal_force_n": self.min_normal_force_n,
        }


#: The bundled requirements (docs/requirements.md).
DEFAULT_REQUIREMENTS = ClinicalRequirements()


def pose_gravity_wrenches(
    req: ClinicalRequirements, head_mass_kg: float, com_m: Any = None
) -> FloatArray:
    """(K, 6) weight wrench ``(f; m)`` about the head origin in every required pose."""
    c = np.zeros(3) if com_m is None else np.asarray(com_m, dtype=float)
    out = []
    for pose in req.poses:
        f = head_mass_kg * GRAVITY_M_S2 * pose.gravity_direction
        out.append(np.concatenate([f, np.cross(c, f)]))
    return np.array(out)


def worst_displacement(
    compliance: FloatArray, force_n: float, moment_nm: float
) -> tuple[float, float]:
    """Largest translation [m] and rotation [rad] any disturbance with ``‖f‖ ≤ force_n`` and
    ``‖m‖ ≤ moment_nm`` causes through the head compliance ``C`` (6, 6).

    Notes
    -----
    ``δ = C_tf f + C_tm m`` so ``max ‖δ‖ = force_n ‖C_tf‖₂ + moment_nm ‖C_tm‖₂`` when the two
    worst directions can be taken together (they can: f and m are independent); the same for θ.
    """
    c = np.asarray(compliance, dtype=float)
    t = force_n * np.linalg.norm(c[:3, :3], 2) + moment_nm * np.linalg.norm(c[:3, 3:], 2)
    r = force_n * np.linalg.norm(c[3:, :3], 2) + moment_nm * np.linalg.norm(c[3:, 3:], 2)
    return float(t), float(r)


@dataclass(frozen=True)
class VerdictRow:
    """One requirement: its value, limit, pass or fail, and what limits it.

    ``margin`` is the relative slack, positive when passing: ``(limit − value)/limit`` for an
    upper limit, ``(value − limit)/limit`` for a lower one.
    """

    requirement: str
    value: float
    limit: float
    unit: str
    upper: bool
    passed: bool
    limited_by: str

    @property
    def margin(self) -> float:
        if not math.isfinite(self.value):
            return -math.inf if self.upper else -1.0
        scale = abs(self.limit) if self.limit else 1.0
        return (
            (self.limit - self.value) / scale if self.upper else (self.value - self.limit) / scale
        )

    def as_record(self) -> dict[str, Any]:
        def fl(x: float) -> float | None:
            return round(x, 6) if math.isfinite(x) else None

        return {
            "requirement": self.requirement,
            "value": fl(self.value),
            "limit": fl(self.limit),
            "unit": self.unit,
            "comparison": "<=" if self.upper else ">=",
            "passed": self.passed,
            "margin": fl(self.margin),
            "limited_by": self.limited_by,
        }


@dataclass(frozen=True)
class Verdict:
    """The requirements verdict of one layout."""

    rows: tuple[VerdictRow, ...]

    @property
    def passed(self) -> bool:
        return all(r.passed for r in self.rows)

    @property
    def failing(self) -> tuple[VerdictRow, ...]:
        return tuple(r for r in self.rows if not r.passed)

    def row(self, requirement: str) -> VerdictRow:
        return next(r for r in self.rows if r.requirement == requirement)

    def as_record(self) -> dict[str, Any]:
        return {"passed": self.passed, "rows": [r.as_record() for r in self.rows]}

    def statement(self) -> str:
        """``meets the requirements`` only when every row passes; else what fails, by how much."""
        if self.passed:
            return "meets the requirements"
        parts = [
            f"{r.requirement} {r.value:.3g} {r.unit} vs {'≤' if r.upper else '≥'} "
            f"{r.limit:.3g} {r.unit} ({abs(r.margin) * 100:.0f} % short; {r.limited_by})"
            for r in self.failing
        ]
        return "does NOT meet the requirements: " + "; ".join(parts)


def _names(ids: Any, n: int) -> list[str]:
    return list(ids) if ids is not None else [str(i) for i in range(n)]


def judge(
    req: ClinicalRequirements,
    op: Any,
    lin: Any,
    reach: Any,
    verification: Any,
    head_mass_kg: float,
    ids: Any = None,
    stiffened: Any = None,
) -> Verdict:
    """The verdict of one hold against ``req``.

    Parameters
    ----------
    req : ClinicalRequirements
    op : OperatingPoint
        The hold (with ``skin_pressure_pa``).
    lin : LinearModel or None
        Its linear model (``None`` when no hold was found).
    reach : BoxReach or None
    verification : BoxVerification or None
    head_mass_kg : float
    ids : sequence of str, optional
    stiffened : StiffenedHold, optional
        How the hold met the holding-stiffness floor (:mod:`.hold_stiffness`): named in the
        stiffness rows (a raised floor, or the firmest admissible hold's stiffness).

    Returns
    -------
    Verdict
        Rows: hold in every pose, skin pressure, squeeze, correction box, holding stiffness
        (translation, rotation).
    """
    n = op.pressures_pa.shape[0]
    names = _names(ids, n)
    weight = head_mass_kg * GRAVITY_M_S2
    poses = ", ".join(p.name for p in req.poses)
    util = np.nan_to_num(np.asarray(op.cone_utilisation, float), nan=np.inf)
    tight = names[int(np.argmax(util))] if util.size else "—"
    rows = [
        VerdictRow(
            f"hold in every pose ({poses})",
            float(op.cone_margin),
            req.cone_margin,
            "cone margin",
            False,
            bool(op.feasible),
            op.reason or f"tightest friction cone at {tight}",
        )
    ]
    skin = np.asarray(op.skin_pressure_pa if op.skin_pressure_pa is not None else op.pressures_pa)
    k = int(np.argmax(skin))
    rows.append(
        VerdictRow(
            "sustained skin pressure",
            float(skin[k]) / 1e3,
            req.skin_pressure_max_pa / 1e3,
            "kPa",
            True,
            bool(skin[k] <= req.skin_pressure_max_pa * (1 + 1e-9)),
            f"{names[k]}",
        )
    )
    sq = float(np.sum(op.normal_forces_n)) / max(weight, 1e-12)
    rows.append(
        VerdictRow(
            "squeeze Σ F_n / weight",
            sq,
            req.squeeze_max,
            "×",
            True,
            sq <= req.squeeze_max,
            f"largest F_n {np.max(op.normal_forces_n):.1f} N at "
            f"{names[int(np.argmax(op.normal_forces_n))]}",
        )
    )
    rows.append(_box_row(reach, verification))
    rows += _stiffness_rows(req, lin, stiffened)
    return Verdict(tuple(rows))


def _box_row(reach: Any, verification: Any) -> VerdictRow:
    name = "correction box fraction reached"
    if reach is None:
        return VerdictRow(name, 0.0, 1.0, "of the box", False, False, "no hold, no reach")
    frac = float(reach.fraction)
    limited = reach.limited_by
    ok = frac >= 1.0 - 1e-9
    if verification is not None and not verification.all_reached:
        miss = int(np.sum(~verification.reached))
        total = verification.reached.size
        limited = (
            f"{miss} of {total} vertices at {verification.fraction:.3g} × the box not reached "
            f"on the nonlinear model; {limited}"
        )
        ok = False
    return VerdictRow(name, frac, 1.0, "of the box", False, ok, limited)


def _stiffness_rows(req: ClinicalRequirements, lin: Any, stiffened: Any = None) -> list[VerdictRow]:
    dist = f"under {req.disturbance_force_n:g} N / {req.disturbance_moment_nm:g} N·m"
    if lin is None or lin.stiffness_rank < 6:
        why = "no hold" if lin is None else "the head is not held elastically in every direction"
        t = r = math.inf
    else:
        t, r = worst_displacement(
            lin.head_compliance, req.disturbance_force_n, req.disturbance_moment_nm
        )
        why = ""
    if not why and stiffened is not None:
        why = _stiffening_note(stiffened)
    return [
        VerdictRow(
            f"holding stiffness: translation {dist}",
            t * 1e3,
            req.max_translation_m * 1e3,
            "mm",
            True,
            t <= req.max_translation_m,
            why or "head compliance (contact stiffness at the hold)",
        ),
        VerdictRow(
            f"holding stiffness: rotation {dist}",
            math.degrees(r),
            math.degrees(req.max_rotation_rad),
            "deg",
            True,
            r <= req.max_rotation_rad,
            why or "head compliance (contact stiffness at the hold)",
        ),
    ]


def _stiffening_note(st: Any) -> str:
    """What the stiffness search did, for the stiffness rows' "limited by"."""
    base = "head compliance (contact stiffness at the hold)"
    if st.raised:
        floor = float(np.max(st.floor_pa)) / 1e3
        return (
            f"{base}; IAB floor raised to {floor:.2f} kPa for it (the gentlest hold: "
            f"{st.gentlest_translation_m * 1e3:.3g} mm / "
            f"{math.degrees(st.gentlest_rotation_rad):.3g} deg)"
        )
    if not st.attainable:
        if math.isinf(st.firmest_translation_m):
            return f"{base}; no firmer hold within the skin-pressure limit"
        return (
            f"{base}; even the firmest hold within the skin-pressure limit gives "
            f"{st.firmest_translation_m * 1e3:.3g} mm / "
            f"{math.degrees(st.firmest_rotation_rad):.3g} deg"
        )
    return base
