"""Mechanism synthesis: type, number and size synthesis of IAB layouts (docs/synthesis.md).

Pure numeric core (numpy / scipy / cvxpy): a :class:`SynthesisProblem` (candidate sites as a
:class:`~iabcli.mechanism.Mechanism`, regions, mirror partners, requirements, objective) in,
frozen result dataclasses out. Progress is a callback ``progress(label, done, total)``.
"""

from .executors import DaskExecutor, ProcessExecutor, SerialExecutor, default_workers, make_executor
from .number_synthesis import (
    Certificate,
    CountRecord,
    Layout,
    NumberSynthesis,
    count_bound,
    evaluate_count,
    number_synthesis,
)
from .problem import (
    DOF_NAMES,
    HOLD_MODES,
    OBJECTIVES,
    Requirements,
    SiteModelError,
    SiteTables,
    SynthesisProblem,
    mirror_index,
    mirror_symmetric,
    site_tables,
    sites_mechanism,
)
from .ring_stiffness import PressureBandedActuator, RingFamily, RingInterpolatedActuator
from .run import SynthesisResult, layout_metrics, synthesize
from .screening import STATUS_NAMES, Screen, screen
from .size_synthesis import ScaledActuator, SizedLayout, scaled_actuator, size_synthesis
from .type_synthesis import TypeRow, controllable_subspace, type_synthesis

__all__ = [
    "DOF_NAMES",
    "HOLD_MODES",
    "OBJECTIVES",
    "STATUS_NAMES",
    "Certificate",
    "CountRecord",
    "DaskExecutor",
    "Layout",
    "NumberSynthesis",
    "PressureBandedActuator",
    "ProcessExecutor",
    "Requirements",
    "RingFamily",
    "RingInterpolatedActuator",
    "ScaledActuator",
    "Screen",
    "SerialExecutor",
    "SiteModelError",
    "SiteTables",
    "SizedLayout",
    "SynthesisProblem",
    "SynthesisResult",
    "TypeRow",
    "controllable_subspace",
    "count_bound",
    "default_workers",
    "evaluate_count",
    "layout_metrics",
    "make_executor",
    "mirror_index",
    "mirror_symmetric",
    "number_synthesis",
    "scaled_actuator",
    "screen",
    "site_tables",
    "sites_mechanism",
    "size_synthesis",
    "synthesize",
    "type_synthesis",
]
