"""Grasp core: G, closure, compliant model, manipulability, internal forces, wrench capacity,
workspace and contact kinematics (DESIGN.md "The model"; docs/model/grasp.md).

Pure numeric: numpy / scipy / cvxpy; SI units; batch axes lead.
"""

from .actuators import ActuatorModel, AnalyticDomeActuator
from .analysis import GraspAnalysis, analysis_summary, analyze_contacts
from .closure import ClosureProblem, ClosureResult, force_closure, screen_closure
from .linear_model import LinearModel, contact_stiffness, actuation_matrix, linear_model, \
    manipulation_map_from_gains, \
    manipulation_map
from .manipulability import manipulability, kinematic_manipulability, force_ellipsoid
from .matrix import (CONTACT_MODELS, grasp_matrix, grasp_classes, plucker_lines,
                     selection_matrix, describe_directions)
from .operating import operating_point, nonlinear_statics

__all__ = [
    "ActuatorModel", "AnalyticDomeActuator", "GraspAnalysis", "analyze_contacts", "analysis_summary",
    "ClosureProblem", "ClosureResult", "force_closure", "screen_closure", "LinearModel",
    "contact_stiffness", "actuation_matrix", "linear_model", "manipulation_map",
    "manipulation_map_from_gains",
    "manipulability", "kinematic_manipulability", "force_ellipsoid", "CONTACT_MODELS",
    "grasp_matrix", "grasp_classes", "plucker_lines", "selection_matrix", "describe_directions",
    "operating_point", "nonlinear_statics",
]
