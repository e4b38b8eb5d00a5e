"""The head on its IABs as a mechanical plant: non-linear contact wrench, its derivatives, the
static pose for given pressures, the potential energy and the head's inertia.

One model serves the schedule generator (relinearised each step) and the simulator, so the two
agree by construction. docs/model/dynamics.md derives it; the summary:

Pose ``u = (d; θ)`` — translation [m] and rotation vector [rad] of the head from its nominal pose
(a head point ``x`` moves to ``R(θ) x + d``). Each contact keeps the *nominal* spatial contact frame
``(x_i, y_i, n_i)``: the dome is flat on the scale of a correction and its axis does not turn, so
its push stays along ``n_i`` while the head rolls under it. Locally the head is its osculating
sphere at the contact (radius ``ρ_i = 1/κ_mean``, centre ``o_i = c_i + ρ_i n_i``, a material point
of the head); the point of the sphere facing the dome moves with ``o_i``. With
``Δ_i = R c_i + d − c_i`` and ``Δ_i° = R o_i + d − o_i``:

* standoff ``s_i' = s_i + n_i·Δ_i° / (n_i·a_i)`` (mount-to-head distance along the IAB axis);
* normal force ``F_i(P_i, s_i') n_i`` from the actuator model (non-linear in ``P`` and ``s``), its
  line of action through ``R o_i + d`` (the rolling contact of a sphere: turning the head about
  ``o_i`` changes nothing);
* stuck tangential spring ``f_t0,i − k_t,i (I − n_i n_iᵀ) Δ_i`` at the material point
  ``R c_i + d`` (the patch sticks to the skin; preload from the operating point);
* torsional spring: moment ``(m_0,i − k_τ,i φ_i) ∇φ_i`` with ``φ_i = n_i·e(R)``,
  ``e(R) = ½ vee(R − Rᵀ)`` (= ``n_i·θ`` to first order), ``∇φ_i = ½ (tr R · I − Rᵀ) n_i``;
* gravity ``m g`` (−z) at the head's centre of mass.

Every one of these is the gradient of a potential (:meth:`ContactPlant.potential_energy`), so with
the dampers off the simulated head conserves energy. The linearisation at ``u = 0`` is the grasp
core's ``G K Gᵀ`` model (``k_n`` along ``n_i``, ``k_t``, ``k_τ`` from
:func:`iabcli.grasp.linear_model.contact_stiffness`; ``k_n/(n·a)`` where the axis is oblique),
plus the geometric stiffness of the preloads (rolling of the normal forces, turning of the
tangential and torsional preloads).

Dampers (assumption; docs/control.md): stiffness-proportional, ``β k_n/(n·a)`` on the normal and
``β k_t`` on the tangential velocity of the contact's material point, ``β k_τ`` on the spin about
``n_i``, with ``β = 2ζ/ω_1`` so the
head's slowest elastic mode has damping ratio ``ζ``.

IAB inertia (paper eqs 56/62 made dimensionally consistent, docs/model/dynamics.md): the dome
material moves with the contact patch, an effective mass ``m_iab,i = ρ π a² H / 3`` (the disc's
mass weighted by the squared parabolic mode shape ``(1 − r²/a²)``) rigidly attached at ``c_i``.
It adds inertia, not weight (the dome hangs from its mount).
"""

from __future__ import annotations

import copy
import math
import struct
from collections import OrderedDict
from dataclasses import dataclass, field, fields, is_dataclass, replace
from functools import cache, cached_property
from typing import NamedTuple

import numpy as np

from ..errors import IabError, RuntimeFault
from ..grasp.actuators import force_stiffness_gain
from ..grasp.linear_model import contact_stiffness
from ..grasp.matrix import contact_dim, skew
from ..grasp.operating import GRAVITY_DIRECTION, GRAVITY_M_S2, OperatingPoint, operating_point
from ..mechanism import Mechanism

#: Fraction of the disc mass that moves with the contact (∫(1 − r²/a²)² dA / (π a²)).
IAB_MODAL_MASS_FRACTION = 1.0 / 3.0
#: Largest radius of the osculating sphere used for rolling (flat or concave head regions) [m].
MAX_ROLLING_RADIUS_M = 0.5
#: Default damping ratio of the slowest head mode (assumption; docs/control.md).
DEFAULT_DAMPING_RATIO = 0.3


def disc_modal_mass_kg(density_kg_m3, radius_m, thickness_m):
    """Moving mass of an inflated clamped disc membrane, ``ρ π a² H / 3`` [kg] (broadcasts).

    The membrane's mass is conserved (incompressible); its material moves with the apex speed
    weighted by the mode shape ``(1 − r²/a²)`` of a clamped membrane, and
    ``∫₀ᵃ (1 − r²/a²)² 2π r dr = π a²/3``.
    """
    return (
        IAB_MODAL_MASS_FRACTION
        * np.asarray(density_kg_m3, float)
        * np.pi
        * np.asarray(radius_m, float) ** 2
        * np.asarray(thickness_m, float)
    )


def sphere_shell_modal_mass_kg(density_kg_m3, inner_m, outer_m, apex_m):
    """Generalised mass of the paper's thick hemispherical shell for its inner radius ``a`` [kg].

    The dimensionally consistent form of the paper's eqs 56/88–95: with incompressible radial
    motion ``v(ρ) = ȧ a²/ρ²`` through the deformed shell ``a ≤ ρ ≤ b``,
    ``b³ = a³ + B³ − A³``, the kinetic energy ``½ ∫ ρ_m v² dV`` over the hemisphere is
    ``½ m(a) ȧ²`` with ``m(a) = 2π ρ_m a⁴ (1/a − 1/b)``. Its dependence on ``a`` gives the
    Coriolis term ``½ m'(a) ȧ²`` that the paper's ``C_iab`` stands for.
    """
    a = np.asarray(apex_m, float)
    b = np.cbrt(a**3 + np.asarray(outer_m, float) ** 3 - np.asarray(inner_m, float) ** 3)
    return 2.0 * np.pi * np.asarray(density_kg_m3, float) * a**4 * (1.0 / a - 1.0 / b)


class ControlFault(RuntimeFault, RuntimeError):
    """A numeric failure of the control core at run time (a solver or integrator that did not
    converge); a RuntimeError too, so callers that only know the standard library catch it."""


class PlantError(IabError, ValueError):
    """The layout cannot be modelled as a held head (no operating point, singular stiffness).

    Raised without a file or key: the layout boundary attaches them."""


_I3 = np.eye(3)


def _skew3(v) -> np.ndarray:
    """``v̂`` of one (3,) vector (the grasp core's ``skew`` is batched; this is the hot path)."""
    x, y, z = float(v[0]), float(v[1]), float(v[2])
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def _rotation_matrix(theta: np.ndarray) -> np.ndarray:
    """``exp(θ̂)`` (Rodrigues), (3,) -> (3, 3)."""
    a = math.sqrt(float(np.dot(theta, theta)))  # = np.linalg.norm, bit for bit
    k = _skew3(theta)
    if a < 1e-8:
        return _I3 + k + 0.5 * k @ k
    return _I3 + (np.sin(a) / a) * k + ((1.0 - np.cos(a)) / (a * a)) * (k @ k)


def _rotation_and_left_jacobian(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(exp(θ̂), J_l(θ))`` sharing ``|θ|``, ``θ̂``, ``θ̂²``, ``sin`` and ``cos``: each the same
    array as :func:`_rotation_matrix` and :func:`left_jacobian` (the same operations)."""
    a = math.sqrt(float(np.dot(theta, theta)))
    k = _skew3(theta)
    kk = k @ k
    if a < 1e-6:
        jl = _I3 + 0.5 * k + kk / 6.0
        if a < 1e-8:
            return _I3 + k + 0.5 * k @ k, jl  # (0.5 k) k, as _rotation_matrix has it
        sin_a, cos_a = np.sin(a), np.cos(a)
    else:
        sin_a, cos_a = np.sin(a), np.cos(a)
        jl = _I3 + ((1.0 - cos_a) / (a * a)) * k + ((a - sin_a) / (a**3)) * kk
    return _I3 + (sin_a / a) * k + ((1.0 - cos_a) / (a * a)) * kk, jl


def left_jacobian(theta: np.ndarray) -> np.ndarray:
    """SO(3) left Jacobian ``J_l(θ)``: spatial angular velocity ``ω = J_l(θ) θ̇``."""
    a = math.sqrt(float(np.dot(theta, theta)))  # = np.linalg.norm, bit for bit
    k = _skew3(theta)
    if a < 1e-6:
        return _I3 + 0.5 * k + (k @ k) / 6.0
    return _I3 + ((1.0 - np.cos(a)) / (a * a)) * k + ((a - np.sin(a)) / (a**3)) * (k @ k)


def left_jacobian_inverse(theta: np.ndarray) -> np.ndarray:
    """``J_l(θ)⁻¹``: ``θ̇ = J_l⁻¹ ω``."""
    a = math.sqrt(float(np.dot(theta, theta)))  # = np.linalg.norm, bit for bit
    k = _skew3(theta)
    if a < 1e-6:
        return _I3 - 0.5 * k + (k @ k) / 12.0
    c = 1.0 / (a * a) - (1.0 + np.cos(a)) / (2.0 * a * np.sin(a))
    return _I3 - 0.5 * k + c * (k @ k)


_NEXT = np.array([1, 2, 0])
_PREV = np.array([2, 0, 1])


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product of (..., 3) arrays (np.cross is slow on tiny arrays).

    ``c_k = a_{k+1} b_{k+2} − a_{k+2} b_{k+1}`` (the same products and difference per component
    as np.cross, so bit-for-bit the same result); one (3,) pair in plain floats (the hot path of
    the simulator's right-hand side)."""
    if a.ndim == 1 and b.ndim == 1:
        a0, a1, a2 = a.tolist()
        b0, b1, b2 = b.tolist()
        return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])
    # take() rather than fancy indexing: 3x faster on these small arrays, the same values
    return a.take(_NEXT, -1) * b.take(_PREV, -1) - a.take(_PREV, -1) * b.take(_NEXT, -1)


#: ``e(R)``'s entries as differences of flat (C-order) entries of R: R21 − R12, R02 − R20, R10 − R01.
_VEE_PLUS = np.array([7, 2, 3])
_VEE_MINUS = np.array([5, 6, 1])


def _vee_skew_part(r: np.ndarray) -> np.ndarray:
    """``e(R) = ½ vee(R − Rᵀ)`` (= sin|θ| θ/|θ|); the same differences as element by element."""
    flat = r.ravel()
    return 0.5 * (flat.take(_VEE_PLUS) - flat.take(_VEE_MINUS))


#: ``v̂``'s six non-zero entries: flat (C-order) positions in the 3×3, the component of v each
#: holds and its sign (``v̂ = [[0, −z, y], [z, 0, −x], [−y, x, 0]]``).
_SKEW_AT = np.array([1, 2, 3, 5, 6, 7])
_SKEW_OF = np.array([2, 1, 2, 0, 1, 0])
_SKEW_SIGN = np.array([-1.0, 1.0, 1.0, -1.0, -1.0, 1.0])
#: The same entries' flat positions in the (3, 6) block ``[I, −v̂]`` of ``L`` (row-major).
_LMAT_AT = np.array([4, 5, 9, 11, 15, 16])


def _skew_rows(v: np.ndarray) -> np.ndarray:
    """``v̂`` of (n, 3) rows -> (n, 3, 3): the array :func:`iabcli.grasp.matrix.skew` builds
    (a sign flip is exact), in one gather instead of six strided writes."""
    out = np.zeros((v.shape[0], 9))
    out[:, _SKEW_AT] = v.take(_SKEW_OF, axis=1) * _SKEW_SIGN
    return out.reshape(-1, 3, 3)


class _LineariseConstants(NamedTuple):
    """The pose-independent pieces of :meth:`ContactPlant.linearise` (arrays of one plant)."""

    nn: np.ndarray  # (n, 3, 3) n nᵀ
    kmat_t: np.ndarray  # (n, 3, 3) tangential stiffness matrices k_t (I − n nᵀ)
    lmat0: np.ndarray  # (n, 3, 6) template of L = [I, −r̂] (the −0.0 diagonal of −r̂ included)
    skew_nrm: np.ndarray  # (n, 3, 3) n̂
    skew_fg: np.ndarray  # (3, 3) (m g)^
    xy: np.ndarray  # (n, 3, 2) the frames' (x, y) (a view, as before)
    xy_t: np.ndarray  # (n, 2, 3) (x, y)ᵀ (a view)
    # the negated constants of the products (a sign flip is exact)
    neg_ktau: np.ndarray  # (n, 1, 1)
    neg_ktau_col: np.ndarray  # (n, 1)
    neg_nrm: np.ndarray  # (n, 3, 1)
    neg_skew_fg: np.ndarray  # (3, 3)


class ActuatorEvaluator:
    """Per-IAB actuator models evaluated vectorised over the IABs that share one model object.

    The one actuator evaluator of the control core: typed methods, arrays ``(n,) -> (n,)``.
    Equal (hashable, e.g. frozen-dataclass) models share one vectorised call.
    """

    def __init__(self, actuators):
        groups: dict[object, list[int]] = {}
        objs: dict[object, object] = {}
        self.factor = np.ones(len(actuators))
        for i, a in enumerate(actuators):
            # a force-scaled model shares the vectorised call of its base model
            if isinstance(a, ScaledActuator):
                a, self.factor[i] = a.base, a.factor
            try:
                key: object = ("eq", a)
                hash(key)
            except TypeError:
                key = ("id", id(a))
            groups.setdefault(key, []).append(i)
            objs.setdefault(key, a)
        self.groups = [(objs[k], np.array(v, dtype=int)) for k, v in groups.items()]
        self.n = len(actuators)
        self.scaled = bool(np.any(self.factor != 1.0))
        # one model for every contact (its group is then every IAB, in order): called on the
        # arrays as they are (no gather)
        self.single = self.groups[0][0] if len(self.groups) == 1 else None

    def _each(self, pick, pressure_pa, standoff_m, scale: bool = True) -> np.ndarray:
        return self._apply(lambda a, p, s: (pick(a)(p, s),), pressure_pa, standoff_m, scale)[0]

    def _apply(self, call, pressure_pa, standoff_m, scale: bool = True) -> tuple:
        """``call(model, p, s)`` (a tuple of arrays) per model group, gathered to the IABs'
        order, each array times the force factors (``scale``)."""
        p, s = np.asarray(pressure_pa, float), np.asarray(standoff_m, float)
        factor = self.factor if scale and self.scaled else None
        if p.size != self.n:  # (K n,): K poses' worth, IAB-major within each
            shape = p.shape
            p2, s2 = p.reshape(-1, self.n), s.reshape(-1, self.n)
            outs2: list[np.ndarray] = []
            for act, idx in self.groups:
                vals = call(act, p2[:, idx].ravel(), s2[:, idx].ravel())
                if not outs2:
                    outs2 = [np.empty_like(p2) for _ in vals]
                for out2, val in zip(outs2, vals, strict=True):
                    out2[:, idx] = np.asarray(val, dtype=float).reshape(-1, idx.size)
            return tuple((o if factor is None else o * factor).reshape(shape) for o in outs2)
        if self.single is not None:
            outs = [np.array(v, dtype=float).reshape(-1) for v in call(self.single, p, s)]
            return tuple(outs if factor is None else (o * factor for o in outs))
        outs = []
        for act, idx in self.groups:
            vals = call(act, p[idx], s[idx])
            if not outs:
                outs = [np.empty(self.n) for _ in vals]
            for out, val in zip(outs, vals, strict=True):
                out[idx] = np.asarray(val, dtype=float).reshape(-1)
        return tuple(outs if factor is None else (o * factor for o in outs))

    def normal_force_n(self, pressure_pa, standoff_m) -> np.ndarray:
        """Normal forces F_i(P_i, s_i) (n,) [N]."""
        return self._each(lambda a: a.normal_force_n, pressure_pa, standoff_m)

    def force_gain_n_per_pa(self, pressure_pa, standoff_m) -> np.ndarray:
        """∂F_i/∂P_i (n,) [N/Pa]."""
        return self._each(lambda a: a.force_gain_n_per_pa, pressure_pa, standoff_m)

    def normal_stiffness_n_per_m(self, pressure_pa, standoff_m) -> np.ndarray:
        """−∂F_i/∂s_i (n,) [N/m]."""
        return self._each(lambda a: a.normal_stiffness_n_per_m, pressure_pa, standoff_m)

    def force_stiffness_gain(
        self, pressure_pa, standoff_m
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`normal_force_n`, :meth:`normal_stiffness_n_per_m` and
        :meth:`force_gain_n_per_pa` at once (n,) each, bit for bit their values: one combined
        call per model group (:func:`iabcli.grasp.actuators.force_stiffness_gain`)."""
        f, k, g = self._apply(force_stiffness_gain, pressure_pa, standoff_m)
        return f, k, g

    def contact_radius_m(self, pressure_pa, standoff_m) -> np.ndarray:
        """Contact patch radii (n,) [m]."""
        return self._each(lambda a: a.contact_radius_m, pressure_pa, standoff_m, scale=False)


@dataclass(frozen=True)
class ContactState:
    """Contact forces of every IAB at one pose (elastic parts; contact-frame components).

    Attributes
    ----------
    standoff_m : (n,) current standoffs s_i' [m]
    normal_n : (n,) normal forces F_i [N]
    tangential_n : (n, 2) tangential force in the nominal contact frame (x, y) [N]
    torsion_nm : (n,) spring moment about the normal [N·m]
    """

    standoff_m: np.ndarray
    normal_n: np.ndarray
    tangential_n: np.ndarray
    torsion_nm: np.ndarray


@dataclass(frozen=True)
class PlantLinearisation:
    """Everything the schedule QP needs at one state ``(u, P)``.

    Attributes
    ----------
    wrench : (6,) net wrench ``(f [N]; m [N·m])`` about the head origin (nominal position)
    dw_du : (6, 6) ``∂w/∂u`` (pose coordinates ``(d; θ)``)
    dw_dp : (6, n) ``∂w/∂P`` [N/Pa; N·m/Pa]
    contact : ContactState
    dcontact_du : (n, 4, 6) derivatives of ``(f_x, f_y, F_n, m_n)`` w.r.t. ``u``
    dcontact_dp : (n, 4) derivatives of ``(f_x, f_y, F_n, m_n)`` w.r.t. the IAB's own ``P_i``
    """

    wrench: np.ndarray
    dw_du: np.ndarray
    dw_dp: np.ndarray
    contact: ContactState
    dcontact_du: np.ndarray
    dcontact_dp: np.ndarray

    def manipulation(self) -> np.ndarray:
        """Tangent manipulation map ``−(∂w/∂u)⁻¹ ∂w/∂P`` (6, n) [m/Pa; rad/Pa]."""
        return -np.linalg.solve(self.dw_du, self.dw_dp)


@dataclass(frozen=True)
class ContactPlant:
    """The head held by the ``n`` contacts of a :class:`~iabcli.mechanism.Mechanism` (module
    docs). Build with :func:`build_plant`.

    The layout's own data (contacts, frames, axes, standoffs, actuators, contact model, head
    inertia, pressure limits and valve lag) are read from :attr:`mechanism`; the plant adds what
    the dynamics derive from it at the operating point.

    Attributes
    ----------
    mechanism : Mechanism
    rolling_centres_m : (n, 3) centres of the osculating spheres ``o_i = c_i + ρ_i n_i`` [m]
    axis_cos : (n,) ``n_i·a_i``
    gamma_m : (n,) torsional friction lengths γ_i [m]
    tangential_stiffness_n_per_m, torsional_stiffness_nm_per_rad : (n,) k_t, k_τ
    tangential_preload_n : (n, 3) spatial tangential forces at u = 0 [N]
    torsional_preload_nm : (n,) m_0 [N·m]
    normal_stiffness_op_n_per_m : (n,) k_n at the operating point (for the dampers) [N/m]
    damping_beta_s : β [s] (0: dampers off)
    damping_ratio : ζ of the slowest head mode
    iab_mass_kg : (n,) effective moving dome masses [kg]
    operating_pressures_pa : (n,) P_op
    min_normal_force_n : contact floor used by the schedule [N]
    """

    mechanism: Mechanism
    rolling_centres_m: np.ndarray
    axis_cos: np.ndarray
    gamma_m: np.ndarray
    tangential_stiffness_n_per_m: np.ndarray
    torsional_stiffness_nm_per_rad: np.ndarray
    tangential_preload_n: np.ndarray
    torsional_preload_nm: np.ndarray
    normal_stiffness_op_n_per_m: np.ndarray
    damping_beta_s: float
    damping_ratio: float
    iab_mass_kg: np.ndarray
    operating_pressures_pa: np.ndarray
    min_normal_force_n: float
    actuators_eval: ActuatorEvaluator = field(repr=False, compare=False)

    # -- the mechanism's data ------------------------------------------------------------------
    @property
    def ids(self) -> tuple[str, ...]:
        return tuple(self.mechanism.ids)

    @property
    def points_m(self) -> np.ndarray:
        """(n, 3) contact points c_i (head frame = world frame at the nominal pose) [m]."""
        return self.mechanism.points_m

    @property
    def frames(self) -> np.ndarray:
        """(n, 3, 3) nominal contact frames, columns (x, y, n = inward normal)."""
        return self.mechanism.frames

    @property
    def axes(self) -> np.ndarray:
        return self.mechanism.axes

    @property
    def standoff_m(self) -> np.ndarray:
        """(n,) nominal standoffs s_i [m]."""
        return self.mechanism.standoff_m

    @property
    def actuators(self) -> tuple:
        return tuple(self.mechanism.actuators)

    @property
    def model(self) -> str:
        """Contact model name (``soft-finger``, ``point-with-friction``, ``frictionless``)."""
        return str(self.mechanism.contact_model)

    @property
    def friction(self) -> float:
        return float(self.mechanism.friction)

    @property
    def head_mass_kg(self) -> float:
        return float(self.mechanism.head_mass_kg)

    @property
    def head_com_m(self) -> np.ndarray:
        return np.asarray(self.mechanism.head_com_m, float)

    @property
    def head_inertia_kg_m2(self) -> np.ndarray:
        """(3, 3) head inertia about the head origin [kg m²]."""
        return np.asarray(self.mechanism.head_inertia_kg_m2, float)

    @property
    def p_min_pa(self) -> float:
        return float(self.mechanism.p_min_pa)

    @property
    def p_max_pa(self) -> float:
        return float(self.mechanism.p_max_pa)

    @property
    def max_rate_pa_s(self) -> float:
        return float(self.mechanism.max_rate_pa_s)

    @property
    def time_constant_s(self) -> float:
        """First-order lag of a valve [s]."""
        return float(self.mechanism.time_constant_s)

    @cached_property
    def actuated_mask(self) -> np.ndarray:
        """(n,) bool: contacts with a pressure input (False: passive supports; read-only)."""
        out = np.array(self.mechanism.actuated_mask, dtype=bool)
        out.flags.writeable = False
        return out

    # -- derived quantities --------------------------------------------------------------------
    @cached_property
    def n(self) -> int:
        """Number of contacts (computed once per plant)."""
        return len(self.ids)

    @cached_property
    def normals(self) -> np.ndarray:
        """(n, 3) inward contact normals ``n_i`` (computed once per plant; read-only)."""
        out = self.frames[:, :, 2]  # a view, as before (the same memory layout in products)
        out.flags.writeable = False
        return out

    @cached_property
    def length_m(self) -> float:
        """Characteristic length (RMS contact distance from the head origin) [m]."""
        return float(np.sqrt(np.mean(np.sum(self.points_m**2, axis=1))))

    @property
    def inertial_mass_kg(self) -> float:
        """Head plus moving dome mass [kg]."""
        return float(self.head_mass_kg + self.iab_mass_kg.sum())

    @property
    def inertial_com_m(self) -> np.ndarray:
        """Centre of the inertial mass (head + domes), head frame [m]."""
        m = self.inertial_mass_kg
        return (self.head_mass_kg * self.head_com_m + self.iab_mass_kg @ self.points_m) / m

    @property
    def inertia_about_com_kg_m2(self) -> np.ndarray:
        """Inertia of head + domes about :attr:`inertial_com_m`, head axes [kg m²]."""

        def shift(m, r):
            return m * (np.dot(r, r) * np.eye(3) - np.outer(r, r))

        i_o = self.head_inertia_kg_m2 + sum(
            shift(m, c) for m, c in zip(self.iab_mass_kg, self.points_m, strict=False)
        )
        return i_o - shift(self.inertial_mass_kg, self.inertial_com_m)

    def mass_matrix(self) -> np.ndarray:
        """6×6 generalised mass at the nominal pose for twists ``(v_origin; ω)`` [kg, kg m, kg m²]."""
        m, c = self.inertial_mass_kg, self.inertial_com_m
        i_o = self.inertia_about_com_kg_m2 + m * (np.dot(c, c) * np.eye(3) - np.outer(c, c))
        out = np.zeros((6, 6))
        out[:3, :3] = m * np.eye(3)
        out[:3, 3:] = -m * skew(c)
        out[3:, :3] = m * skew(c)
        out[3:, 3:] = i_o
        return out

    # -- forces --------------------------------------------------------------------------------
    def _kinematics(self, u, rot=None):
        u = np.asarray(u, dtype=float)
        d, th = u[:3], u[3:6]
        rot = _rotation_matrix(th) if rot is None else rot
        r = self.points_m @ rot.T  # R c_i
        delta = r + d - self.points_m
        ro = self.rolling_centres_m @ rot.T  # R o_i
        nrm = self.normals
        s1 = self.standoff_m + (nrm * (ro + d - self.rolling_centres_m)).sum(axis=1) / self.axis_cos
        return d, th, rot, r, delta, s1, ro

    def contact_state(self, u, pressures_pa) -> ContactState:
        """Elastic contact forces at pose ``u`` (6,) and pressures (n,)."""
        p = np.asarray(pressures_pa, dtype=float)
        _d, _th, rot, _r, delta, s1, _ro = self._kinematics(u)
        fn = self.actuators_eval.normal_force_n(p, s1)
        ft = self._tangential(delta)
        xy = self.frames[:, :, :2]
        tang = np.einsum("nij,ni->nj", xy, ft)
        phi = self.normals @ _vee_skew_part(rot)
        mn = self.torsional_preload_nm - self.torsional_stiffness_nm_per_rad * phi
        return ContactState(s1, fn, tang, mn)

    def contact_states(self, poses, pressures_pa) -> ContactState:
        """:meth:`contact_state` of many poses at once: poses (N, 6), pressures (N, n) ->
        fields with a leading axis N (one actuator call for all of them)."""
        from scipy.spatial.transform import Rotation

        u = np.atleast_2d(np.asarray(poses, float))
        p = np.atleast_2d(np.asarray(pressures_pa, float))
        rot = Rotation.from_rotvec(u[:, 3:]).as_matrix()  # (N, 3, 3)
        d = u[:, None, :3]
        r = np.einsum("kij,nj->kni", rot, self.points_m)
        ro = np.einsum("kij,nj->kni", rot, self.rolling_centres_m)
        nrm = self.normals
        s1 = self.standoff_m + np.sum(nrm * (ro + d - self.rolling_centres_m), axis=2) / (
            self.axis_cos
        )
        fn = self.actuators_eval.normal_force_n(p.ravel(), s1.ravel()).reshape(s1.shape)
        delta = r + d - self.points_m
        dt = delta - np.sum(delta * nrm, axis=2)[:, :, None] * nrm
        ft = self.tangential_preload_n - self.tangential_stiffness_n_per_m[:, None] * dt
        tang = np.einsum("nij,kni->knj", self.frames[:, :, :2], ft)
        e = 0.5 * np.stack(
            [
                rot[:, 2, 1] - rot[:, 1, 2],
                rot[:, 0, 2] - rot[:, 2, 0],
                rot[:, 1, 0] - rot[:, 0, 1],
            ],
            axis=1,
        )
        mn = self.torsional_preload_nm - self.torsional_stiffness_nm_per_rad * (e @ nrm.T)
        return ContactState(s1, fn, tang, mn)

    def _tangential(self, delta):
        nrm = self.normals
        dt = delta - (delta * nrm).sum(axis=1)[:, None] * nrm
        return self.tangential_preload_n - self._kt_column * dt

    @cached_property
    def _kt_column(self) -> np.ndarray:
        """``k_t`` as a column (n, 1) (computed once per plant)."""
        return self.tangential_stiffness_n_per_m[:, None]

    @cached_property
    def _damper_gains(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The dampers' per-IAB factors (computed once per plant, the same products as written
        out): ``k_n,op/(n·a)``, ``β k_t`` (n, 1) and ``β k_τ``."""
        beta = self.damping_beta_s
        return (
            self.normal_stiffness_op_n_per_m / self.axis_cos,
            beta * self._kt_column,
            beta * self.torsional_stiffness_nm_per_rad,
        )

    def wrench(self, u, pressures_pa, twist=None, rotation=None) -> np.ndarray:
        """Net wrench on the head ``(f [N]; m [N·m])`` about the nominal head origin.

        Parameters
        ----------
        u : (6,) pose ``(d [m]; θ [rad])``
        pressures_pa : (n,) actual IAB pressures [Pa]
        twist : (6,) optional ``(v [m/s]; ω [rad/s])`` — velocity of the head origin point and
            spatial angular velocity; adds the dampers' forces.
        rotation : (3, 3) optional ``R(θ)`` when the caller has it already
        """
        return self._forces(u, pressures_pa, twist, rotation)[0]

    def _forces(self, u, pressures_pa, twist=None, rotation=None):
        p = np.asarray(pressures_pa, dtype=float)
        kin = self._kinematics(u, rotation)
        return self._assemble(kin, self.actuators_eval.normal_force_n(p, kin[5]), twist)

    def _assemble(self, kin, fn, twist=None):
        """The wrench and its parts from the kinematics (:meth:`_kinematics`) and the normal
        forces ``fn`` (n,) at its standoffs."""
        d, _th, rot, r, delta, s1, ro = kin
        nrm = self.normals
        fnv = fn[:, None] * nrm  # acts at o_i'
        ftv = self._tangential(delta)  # acts at c_i'
        e = _vee_skew_part(rot)
        phi = nrm @ e
        gphi = 0.5 * (rot.trace() * nrm - nrm @ rot)  # rows: ½(tr R I − Rᵀ) n_i
        mn = self.torsional_preload_nm - self.torsional_stiffness_nm_per_rad * phi
        if twist is not None and self.damping_beta_s > 0:
            v, w = np.asarray(twist[:3], float), np.asarray(twist[3:6], float)
            # n·(ω × (o − c)) = 0: the normal approach speed is the same at o_i and c_i
            vel = v[None, :] + _cross(w[None, :], r)
            vn = (vel * nrm).sum(axis=1)
            beta = self.damping_beta_s
            kn_axial, beta_kt, beta_ktau = self._damper_gains
            fnv = fnv - beta * (kn_axial * vn)[:, None] * nrm
            vt = vel - vn[:, None] * nrm
            ftv = ftv - beta_kt * vt
            mn = mn - beta_ktau * (gphi @ w)
        opt, cpt = ro + d, r + d
        fg = self._gravity_n
        rc = rot @ self.head_com_m
        com = rc + d
        force = fnv.sum(axis=0) + ftv.sum(axis=0) + fg
        moment = (
            _cross(opt, fnv).sum(axis=0)
            + _cross(cpt, ftv).sum(axis=0)
            + (mn[:, None] * gphi).sum(axis=0)
            + _cross(com, fg)
        )
        # the parts the linearisation reuses (o_i', c_i', R c_com: the same arrays)
        return np.concatenate([force, moment]), (r, s1, ro, opt, cpt, rc, fnv, ftv, e, gphi, mn)

    @cached_property
    def _gravity_n(self) -> np.ndarray:
        """The head's weight ``m g`` (3,) [N] (computed once per plant)."""
        return self.head_mass_kg * GRAVITY_M_S2 * GRAVITY_DIRECTION

    @cached_property
    def _linearise_constants(self) -> _LineariseConstants:
        """The pose-independent pieces of :meth:`linearise` (computed once per plant)."""
        nrm = self.normals
        nn = nrm[:, :, None] * nrm[:, None, :]
        lmat0 = np.zeros((self.n, 3, 6))
        lmat0[:, :, :3] = np.eye(3)
        lmat0[:, :, 3:] = -np.zeros((3, 3))
        xy = self.frames[:, :, :2]
        skew_fg = skew(self._gravity_n)
        ktau = self.torsional_stiffness_nm_per_rad
        return _LineariseConstants(
            nn=nn,
            kmat_t=self.tangential_stiffness_n_per_m[:, None, None] * (np.eye(3)[None] - nn),
            lmat0=lmat0,
            skew_nrm=skew(nrm),
            skew_fg=skew_fg,
            xy=xy,
            xy_t=np.swapaxes(xy, 1, 2),
            neg_ktau=-ktau[:, None, None],
            neg_ktau_col=-ktau[:, None],
            neg_nrm=-nrm[:, :, None],
            neg_skew_fg=-skew_fg,
        )

    def _lmat(self, lmat0: np.ndarray, v: np.ndarray) -> np.ndarray:
        """``L = [I, −v̂]`` (n, 3, 6) for rows ``v`` (n, 3): the array ``lmat0`` with
        ``−skew(v)`` written into its right block."""
        out = lmat0.copy()
        out.reshape(self.n, 18)[:, _LMAT_AT] = v.take(_SKEW_OF, axis=1) * -_SKEW_SIGN
        return out

    def linearise(self, u, pressures_pa) -> PlantLinearisation:
        """Wrench, its analytic derivatives and the contact-force derivatives at ``(u, P)``."""
        p = np.asarray(pressures_pa, dtype=float)
        u = np.asarray(u, dtype=float)
        th = u[3:6]
        rot, jl = _rotation_and_left_jacobian(th)
        kin = self._kinematics(u, rot)
        # force, stiffness and gain at the same states in one call per model
        fn, kn, gain = self.actuators_eval.force_stiffness_gain(p, kin[5])
        w, (r, s1, ro, opt, cpt, rc, fnv, ftv, e, gphi, mn) = self._assemble(kin, fn)
        n = self.n
        nrm = self.normals
        # a passive support's force model ignores pressure: no pressure input there
        gain = np.where(self.actuated_mask, gain, 0.0)
        c = self._linearise_constants
        kn_axial = kn / self.axis_cos
        kmat_n = kn_axial[:, None, None] * c.nn
        # L = [I, −r̂]: displacement of a head point r per world-frame perturbation (δd; δφ)
        lmat = self._lmat(c.lmat0, r)
        lmat_o = self._lmat(c.lmat0, ro)
        dfn = -(kmat_n @ lmat_o)  # (n, 3, 6)
        dft = -(c.kmat_t @ lmat)
        df = dfn + dft
        dm = (_skew_rows(opt) @ dfn - _skew_rows(fnv) @ lmat_o) + (
            _skew_rows(cpt) @ dft - _skew_rows(ftv) @ lmat
        )
        # torsional moment τ_i = mn_i ∇φ_i;  ∂τ/∂φ = −k_τ ∇φ ∇φᵀ + mn (−n eᵀ − ½ Rᵀ n̂)
        dtau = c.neg_ktau * gphi[:, :, None] * gphi[:, None, :] + mn[:, None, None] * (
            c.neg_nrm * e[None, None, :] - 0.5 * (rot.T @ c.skew_nrm)
        )
        jac = np.zeros((6, 6))
        jac[:3] = df.sum(axis=0)
        jac[3:] = dm.sum(axis=0)
        jac[3:, 3:] += dtau.sum(axis=0)
        jac[3:, :3] += c.neg_skew_fg
        jac[3:, 3:] += c.skew_fg @ _skew3(rc)
        # world perturbation -> rotation-vector coordinates (jl = left_jacobian(th), above)
        dw_du = jac.copy()
        dw_du[:, 3:] = jac[:, 3:] @ jl
        dw_dp = np.zeros((6, n))
        dw_dp[:3] = (gain[:, None] * nrm).T
        dw_dp[3:] = (gain[:, None] * _cross(opt, nrm)).T
        # contact components (f_x, f_y, F_n, m_n) and their derivatives
        tang = np.einsum("nij,ni->nj", c.xy, ftv)
        dcon = np.zeros((n, 4, 6))
        dcon[:, 0:2, :] = c.xy_t @ dft  # x·δf (x ⊥ n)
        dcon[:, 2, :] = -kn_axial[:, None] * (nrm[:, None, :] @ lmat_o)[:, 0, :]
        dcon[:, 3, 3:] = c.neg_ktau_col * gphi
        dcon[:, :, 3:] = dcon[:, :, 3:] @ jl
        dconp = np.zeros((n, 4))
        dconp[:, 2] = gain
        state = ContactState(s1, fn, tang, mn)
        return PlantLinearisation(w, dw_du, dw_dp, state, dcon, dconp)

    def potential_energy(self, u, pressures_pa) -> float:
        """Potential of the elastic contacts and gravity at ``u`` for fixed pressures [J].

        ``Σ (n·a) ∫_{s'}^{s} F dσ − f_t0·Δ + ½ k_t |ΠΔ|² + ½ k_τ φ² − m_0 φ`` + ``m g z_com``;
        zero at the nominal pose. The ``F`` integral is by Gauss–Legendre quadrature (the normal
        force is smooth in ``s``).
        """
        p = np.asarray(pressures_pa, dtype=float)
        d, _th, rot, _r, delta, s1, _ro = self._kinematics(u)
        x, wq = np.polynomial.legendre.leggauss(24)
        mid, half = 0.5 * (s1 + self.standoff_m), 0.5 * (self.standoff_m - s1)
        vals = np.array([self.actuators_eval.normal_force_n(p, mid + half * xi) for xi in x])
        v_n = self.axis_cos * half * (wq @ vals)
        nrm = self.normals
        dt = delta - np.sum(delta * nrm, axis=1)[:, None] * nrm
        v_t = -np.sum(
            self.tangential_preload_n * delta, axis=1
        ) + 0.5 * self.tangential_stiffness_n_per_m * np.sum(dt * dt, axis=1)
        phi = nrm @ _vee_skew_part(rot)
        v_tau = 0.5 * self.torsional_stiffness_nm_per_rad * phi**2 - self.torsional_preload_nm * phi
        com = rot @ self.head_com_m + d
        v_g = -self.head_mass_kg * GRAVITY_M_S2 * float(GRAVITY_DIRECTION @ (com - self.head_com_m))
        return float(v_n.sum() + v_t.sum() + v_tau.sum() + v_g)

    # -- statics -------------------------------------------------------------------------------
    def static_pose(
        self, pressures_pa, u0=None, tol: float = 1e-11, max_iter: int = 30
    ) -> np.ndarray:
        """Head pose (6,) with zero net wrench at ``pressures_pa`` (Newton from ``u0``).

        Raises
        ------
        ControlFault
            If Newton's method does not converge (the pressures do not hold the head).
        """
        u = np.zeros(6) if u0 is None else np.array(u0, dtype=float)
        weight = max(self.head_mass_kg * GRAVITY_M_S2, 1e-9)
        scale = np.array([1, 1, 1, 1 / self.length_m, 1 / self.length_m, 1 / self.length_m])
        for _ in range(max_iter):
            lin = self.linearise(u, pressures_pa)
            res = np.max(np.abs(scale * lin.wrench)) / weight
            if res < tol:
                return u
            step = -np.linalg.solve(lin.dw_du, lin.wrench)
            # a crude trust region: no step of more than 5 mm / 3 deg
            big = max(np.max(np.abs(step[:3])) / 5e-3, np.max(np.abs(step[3:])) / 0.05, 1.0)
            u = u + step / big
        lin_res = np.max(np.abs(scale * self.wrench(u, pressures_pa))) / weight
        if lin_res < 1e3 * tol:
            return u
        raise ControlFault(f"static pose did not converge (relative residual {lin_res:.2g})")

    def natural_frequencies_hz(self, pressures_pa=None) -> np.ndarray:
        """Undamped natural frequencies of the head on its contacts at the nominal pose [Hz]."""
        p = self.operating_pressures_pa if pressures_pa is None else pressures_pa
        u = self.static_pose(p)
        k = -self.linearise(u, p).dw_du
        k = 0.5 * (k + k.T)
        from scipy.linalg import eigh

        lam = eigh(k, self.mass_matrix(), eigvals_only=True)
        return np.sqrt(np.maximum(lam, 0.0)) / (2 * np.pi)


#: Cone margins tried, in order, for the controller's operating point (the first feasible wins).
OPERATING_CONE_MARGINS = (0.3, 0.2, 0.1)

#: Operating points solved in this process, by their inputs (least recently used first). The
#: solve is a pure function of them (0.04 s for paper-8iab), and every ``iab schedule`` / ``simulate``
#: run of a layout (the workflows, the tests) builds the same layout's plant again.
_OPERATING_MEMO: OrderedDict[object, tuple[tuple, OperatingPoint]] = OrderedDict()
_OPERATING_MEMO_SIZE = 16


@cache
def _value_keyed() -> tuple[type, ...]:
    """The actuator models keyed by their fields (frozen closed forms and wrappers: equal
    fields, equal forces); any other object (a table) by identity."""
    from ..grasp.actuators import AnalyticDomeActuator, PassiveSupport
    from .pneumatics import TissueCompliantActuator

    return (AnalyticDomeActuator, PassiveSupport, ScaledActuator, TissueCompliantActuator)


def _memo_key(value: object) -> object:
    """A hashable key equal only for inputs that give the same result bit for bit: arrays by
    dtype, shape and bytes, floats by their bits (−0.0 ≠ 0.0), value-keyed models by type and
    fields, anything else by identity (the memo keeps the object alive, so its id stays its)."""
    if isinstance(value, np.ndarray):
        return ("array", value.dtype.str, value.shape, value.tobytes())
    if isinstance(value, np.generic):
        return ("scalar", value.dtype.str, value.tobytes())
    if isinstance(value, float):
        return ("float", struct.pack("<d", value))
    if value is None or isinstance(value, (bool, int, str)):
        return (type(value).__qualname__, value)
    if isinstance(value, (tuple, list)):
        return (type(value).__qualname__, tuple(_memo_key(v) for v in value))
    if type(value) in _value_keyed():
        assert is_dataclass(value)
        return (
            type(value).__qualname__,
            tuple(_memo_key(getattr(value, f.name)) for f in fields(value)),
        )
    return ("object", id(value))


def _memo_operating_point(*args, **kwargs) -> OperatingPoint:
    """:func:`~iabcli.grasp.operating.operating_point` of these arguments, solved once per
    process (a copy of the first solution: bit for bit the values a new solve gives)."""
    key = _memo_key((args, tuple(sorted(kwargs.items()))))
    hit = _OPERATING_MEMO.get(key)
    if hit is None:
        result = operating_point(*args, **kwargs)
        # the arguments stay referenced with the result: no object keyed by id is freed
        _OPERATING_MEMO[key] = hit = ((args, kwargs), copy.deepcopy(result))
        while len(_OPERATING_MEMO) > _OPERATING_MEMO_SIZE:
            _OPERATING_MEMO.popitem(last=False)
    else:
        _OPERATING_MEMO.move_to_end(key)
    return copy.deepcopy(hit[1])


def build_plant(
    mechanism,
    operating: OperatingPoint | None = None,
    *,
    damping_ratio: float = DEFAULT_DAMPING_RATIO,
    cone_margin: float | None = None,
    min_normal_force_n: float = 0.5,
) -> ContactPlant:
    """The :class:`ContactPlant` of a :class:`~iabcli.mechanism.Mechanism` at its operating point.

    Parameters
    ----------
    mechanism : Mechanism
    operating : OperatingPoint, optional
        Gravity-holding pressures and contact forces (computed with
        :func:`iabcli.grasp.operating.operating_point` when omitted).
    damping_ratio : float
        ζ of the slowest head mode (0: no dampers).
    cone_margin : float, optional
        Cone margin required of the operating point (when it is computed here). By default the
        first feasible of :data:`OPERATING_CONE_MARGINS`: the schedule moves the head away from
        the operating point with the contacts stuck, so it needs room inside the cones there
        (the grasp analysis asks 0.2 for feasibility; the controller prefers 0.3).
    min_normal_force_n : float
        Normal-force floor of the schedule's contacts [N].

    Raises
    ------
    PlantError
        No feasible operating point, or a head not held elastically in every direction.
    """
    mech = mechanism
    n = mech.n
    model = mech.contact_model
    if operating is None:
        margins = OPERATING_CONE_MARGINS if cone_margin is None else (cone_margin,)
        for margin in margins:
            operating = _memo_operating_point(
                mech.points_m,
                mech.frames,
                mech.standoff_m,
                model,
                mech.friction,
                mech.torsional_friction_m,
                mech.actuators,
                mech.p_min_pa,
                mech.p_max_pa,
                mech.head_mass_kg,
                mech.head_com_m,
                cone_margin=margin,
                min_normal_force_n=min(min_normal_force_n, 0.1),
            )
            if operating.feasible:
                break
    if operating is None or not operating.feasible:
        why = "none computed" if operating is None else operating.reason
        raise PlantError(f"no operating point holds the head: {why}")
    evaluator = ActuatorEvaluator(mech.actuators)
    p_op = np.asarray(operating.pressures_pa, dtype=float)
    s = np.asarray(mech.standoff_m, dtype=float)
    kn = evaluator.normal_stiffness_n_per_m(p_op, s)
    c = evaluator.contact_radius_m(p_op, s)
    mc = contact_dim(model)
    kdiag = contact_stiffness(kn, c, model).reshape(n, mc)
    f = np.asarray(operating.contact_forces, dtype=float).reshape(n, mc)
    frames = np.asarray(mech.frames, dtype=float)
    if mc > 1:
        kt = kdiag[:, 0]
        ft = np.einsum("nij,nj->ni", frames[:, :, :2], f[:, 0:2])
    else:
        kt, ft = np.zeros(n), np.zeros((n, 3))
    ktau = kdiag[:, 3] if mc == 4 else np.zeros(n)
    m0 = f[:, 3] if mc == 4 else np.zeros(n)
    axes = np.asarray(mech.axes, dtype=float)
    cosines = np.sum(axes * frames[:, :, 2], axis=1)
    if np.any(cosines < 0.2):
        raise PlantError("an IAB axis is nearly tangent to the head (n·a < 0.2)")
    rho = (
        np.asarray(mech.iab_density_kg_m3, float)
        if np.size(mech.iab_density_kg_m3)
        else np.zeros(n)
    )
    m_iab = disc_modal_mass_kg(rho, mech.disc_radius_m, mech.thickness_m)
    gam = (
        np.asarray(operating.gamma_m, dtype=float) if operating.gamma_m is not None else np.zeros(n)
    )
    if mech.torsional_friction_m is not None:
        gam = np.full(n, float(mech.torsional_friction_m))
    # osculating sphere of the head at each contact (mean curvature), clamped where the head is
    # flat or concave there (the rolling centre then sits MAX_ROLLING_RADIUS_M inside)
    kappa = np.mean(np.asarray(mech.curvatures_per_m, dtype=float).reshape(n, 2), axis=1)
    radius = 1.0 / np.maximum(np.nan_to_num(kappa, nan=0.0), 1.0 / MAX_ROLLING_RADIUS_M)
    pts = np.asarray(mech.points_m, float)
    centres = pts + radius[:, None] * frames[:, :, 2]
    plant = ContactPlant(
        mechanism=mech,
        rolling_centres_m=centres,
        axis_cos=cosines,
        gamma_m=np.broadcast_to(gam, (n,)).copy(),
        tangential_stiffness_n_per_m=kt,
        torsional_stiffness_nm_per_rad=ktau,
        tangential_preload_n=ft,
        torsional_preload_nm=m0,
        normal_stiffness_op_n_per_m=kn,
        damping_beta_s=0.0,
        damping_ratio=0.0,
        iab_mass_kg=m_iab,
        operating_pressures_pa=p_op,
        min_normal_force_n=float(min_normal_force_n),
        actuators_eval=evaluator,
    )
    k = -plant.linearise(np.zeros(6), p_op).dw_du
    k = 0.5 * (k + k.T)
    from scipy.linalg import eigh

    lam = eigh(k, plant.mass_matrix(), eigvals_only=True)
    if lam.min() <= 1e-9 * max(lam.max(), 1e-300):
        raise PlantError(
            f"the contacts do not hold the head elastically in every direction "
            f"(contact model {model!r}); the simulator needs a stable grasp"
        )
    return with_damping(plant, damping_ratio)


def with_damping(plant: ContactPlant, damping_ratio: float) -> ContactPlant:
    """The same plant with dampers giving the slowest head mode the damping ratio ``ζ``."""
    if damping_ratio <= 0:
        return replace(plant, damping_beta_s=0.0, damping_ratio=0.0)
    w1 = 2 * np.pi * float(np.min(plant.natural_frequencies_hz()))
    return replace(
        plant, damping_beta_s=2.0 * damping_ratio / w1, damping_ratio=float(damping_ratio)
    )


@dataclass(frozen=True)
class ScaledActuator:
    """An actuator model whose forces (and so gain and stiffness) are ``factor`` times another's:
    a simulated head whose IABs push harder or softer than the model believes."""

    base: object
    factor: float

    def normal_force_n(self, pressure_pa, standoff_m):
        return self.factor * np.asarray(self.base.normal_force_n(pressure_pa, standoff_m))

    def force_gain_n_per_pa(self, pressure_pa, standoff_m):
        return self.factor * np.asarray(self.base.force_gain_n_per_pa(pressure_pa, standoff_m))

    def normal_stiffness_n_per_m(self, pressure_pa, standoff_m):
        return self.factor * np.asarray(self.base.normal_stiffness_n_per_m(pressure_pa, standoff_m))

    def force_stiffness_gain(self, pressure_pa, standoff_m):
        """The three scaled values from the base model's combined evaluation."""
        f, k, g = force_stiffness_gain(self.base, pressure_pa, standoff_m)
        return self.factor * np.asarray(f), self.factor * np.asarray(k), self.factor * np.asarray(g)

    def contact_radius_m(self, pressure_pa, standoff_m):
        return self.base.contact_radius_m(pressure_pa, standoff_m)


def with_force_error(plant: ContactPlant, factor: float | np.ndarray) -> ContactPlant:
    """The plant with every IAB's normal force scaled by ``factor`` (the contact springs and
    preloads of the model are kept): a "true" head for testing the closed loop on model error.

    ``factor`` is a scalar (every IAB alike) or an (n,) array (one factor per IAB)."""
    factors = np.broadcast_to(np.asarray(factor, dtype=float), (plant.n,))
    if np.all(factors == 1.0):
        return plant
    acts = tuple(
        ScaledActuator(a, float(f)) if act else a
        for a, f, act in zip(plant.actuators, factors, plant.actuated_mask, strict=True)
    )
    mech = replace(plant.mechanism, actuators=acts)
    return replace(plant, mechanism=mech, actuators_eval=ActuatorEvaluator(acts))
