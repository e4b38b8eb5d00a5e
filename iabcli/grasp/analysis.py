"""One entry point for the full grasp analysis of a layout's contacts (issue 2 items 4–5, issue 4).

:func:`analyze_contacts` chains: grasp matrix and classes → force closure → operating point under
gravity → linearised compliant model at that point → manipulability (compliant, force, kinematic)
→ internal forces and best squeeze → wrench capacity → workspace.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from .actuators import ActuatorModel, evaluate
from .closure import ClosureResult, force_closure
from .internal import InternalForces, internal_forces
from .linear_model import (TANGENTIAL_RATIO, TORSION_FACTOR, LinearModel, linear_model)
from .manipulability import (ForceEllipsoid, KinematicManipulability, Manipulability,
                             force_ellipsoid, kinematic_manipulability, manipulability,
                             unconstrained_by_normals, uncontrollable_dofs)
from .matrix import (GraspClasses, actuation_jacobian, characteristic_length_m, check_model,
                     grasp_classes, grasp_matrix, grasp_null_space, plucker_lines)
from .operating import OperatingPoint, gravity_wrench, operating_point
from .workspace import DEFAULT_CORRECTION_BOX, Workspace, workspace
from .wrench import WrenchCapacity, wrench_capacity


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
        ``None`` when the operating point is infeasible (no point to linearise about).
    manipulability : Manipulability or None
    force_ellipsoid : ForceEllipsoid or None
    kinematic : KinematicManipulability
    uncontrollable_dofs : tuple of str
    unconstrained_by_normals : tuple of str
    internal : InternalForces or None
    wrench_capacity : WrenchCapacity
    workspace : Workspace or None
    pressure_scale_pa : ndarray (n,)
        ``ΔP`` used for the manipulability (half the pressure range).
    """

    model: str
    length_m: float
    grasp_matrix: np.ndarray
    rank_g: int
    null_space: np.ndarray
    classes: GraspClasses
    plucker: np.ndarray
    closure: ClosureResult
    operating: OperatingPoint
    linear: LinearModel | None
    manipulability: Manipulability | None
    force_ellipsoid: ForceEllipsoid | None
    kinematic: KinematicManipulability
    uncontrollable_dofs: tuple
    unconstrained_by_normals: tuple
    internal: InternalForces | None
    wrench_capacity: WrenchCapacity
    workspace: Workspace | None
    pressure_scale_pa: np.ndarray


def analyze_contacts(points_m: np.ndarray, frames: np.ndarray, standoff_m: np.ndarray,
                     model: str, mu: float, gamma_m, actuators: Sequence[ActuatorModel],
                     p_min_pa, p_max_pa, head_mass_kg: float,
                     correction_box=DEFAULT_CORRECTION_BOX, com_m=None, axes=None,
                     cone_margin: float = 0.2,
                     tangential_ratio: float = TANGENTIAL_RATIO,
                     torsion_factor: float = TORSION_FACTOR) -> GraspAnalysis:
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
        IAB axes (default: the inward normals) — for the grasp classes.
    cone_margin : float
        Required margin of the operating point (utilisation ≤ 1 − margin).
    tangential_ratio, torsion_factor : float
        Dome stiffness model (:mod:`.linear_model`).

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
    p_lo = np.broadcast_to(np.asarray(p_min_pa, float), (n,)).copy()
    p_hi = np.broadcast_to(np.asarray(p_max_pa, float), (n,)).copy()
    scale = 0.5 * (p_hi - p_lo)

    op = operating_point(c, r, s, model, mu, gamma_m, actuators, p_lo, p_hi, head_mass_kg,
                         com_m, cone_margin)
    gam = op.gamma_m if gamma_m is None else np.broadcast_to(np.asarray(gamma_m, float), (n,))
    closure = force_closure(g, model, mu, gam if model == "soft-finger" else None, length)
    kin = kinematic_manipulability(plu, length)
    wg = gravity_wrench(head_mass_kg, com_m)
    f_lo = evaluate(actuators, "normal_force_n", p_lo, s)
    f_hi = evaluate(actuators, "normal_force_n", p_hi, s)
    cap = wrench_capacity(g, model, f_lo, f_hi, mu, gam, wg, length)

    lin = man = fel = internal = ws = None
    unc: tuple = ()
    if op.feasible:
        p = op.pressures_pa
        kn = evaluate(actuators, "normal_stiffness_n_per_m", p, s)
        gain = evaluate(actuators, "force_gain_n_per_pa", p, s)
        rad = evaluate(actuators, "contact_radius_m", p, s)
        lin = linear_model(g, model, kn, gain, rad, length, tangential_ratio, torsion_factor)
        man = manipulability(lin.manipulation, scale, length)
        fel = force_ellipsoid(lin.blocked_wrench_map, scale)
        unc = uncontrollable_dofs(lin.manipulation, scale, length)
        internal = internal_forces(g, model, lin.internal_force_map, op.contact_forces, p, p_lo,
                                   p_hi, mu, gam, length)
        ws = workspace(lin.manipulation, p, p_lo, p_hi, correction_box)
    return GraspAnalysis(model, length, g, classes.rank_g, ns, classes, plu, closure, op, lin,
                         man, fel, kin, unc, unconstrained_by_normals(plu, length), internal, cap,
                         ws, scale)
