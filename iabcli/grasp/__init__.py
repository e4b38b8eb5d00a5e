"""Grasp core: G, closure, compliant model, manipulability, internal forces, wrench capacity,
workspace and contact kinematics (docs/architecture.md, "Modelling decisions"; docs/model/grasp.md).

Pure numeric: numpy / scipy / cvxpy; SI units; batch axes lead.
"""

from .actuators import ActuatorModel, AnalyticDomeActuator
from .analysis import GraspAnalysis, analyze_contacts
from .closure import ClosureProblem, ClosureResult, force_closure, screen_closure
from .contact_model import ContactModel, UnknownContactModelError, check_model
from .linear_model import (
    LinearModel,
    actuation_matrix,
    contact_stiffness,
    linear_model,
    manipulation_map,
    manipulation_map_from_gains,
)
from .manipulability import force_ellipsoid, kinematic_manipulability, manipulability
from .matrix import (
    CONTACT_MODELS,
    describe_directions,
    grasp_classes,
    grasp_matrix,
    plucker_lines,
    selection_matrix,
)
from .operating import nonlinear_statics, operating_point

__all__ = [
    "CONTACT_MODELS",
    "ActuatorModel",
    "AnalyticDomeActuator",
    "ClosureProblem",
    "ClosureResult",
    "ContactModel",
    "GraspAnalysis",
    "LinearModel",
    "UnknownContactModelError",
    "actuation_matrix",
    "analyze_contacts",
    "check_model",
    "contact_stiffness",
    "describe_directions",
    "force_closure",
    "force_ellipsoid",
    "grasp_classes",
    "grasp_matrix",
    "kinematic_manipulability",
    "linear_model",
    "manipulability",
    "manipulation_map",
    "manipulation_map_from_gains",
    "nonlinear_statics",
    "operating_point",
    "plucker_lines",
    "screen_closure",
    "selection_matrix",
]
