"""The synthesis problem (candidate sites, requirements, objective) and its per-site tables.

A synthesis problem is a :class:`~iabcli.mechanism.Mechanism` with one IAB at every candidate
site, plus each site's anatomical region and mirror partner, and what a layout must achieve.
Everything the screening needs is reduced once to per-site arrays (:class:`SiteTables`), so that
the linearised model of *any* subset of sites is a sum of per-site blocks (docs/synthesis.md,
"Screening"):

    H(S) = Σ_{i∈S} G_i K_i G_iᵀ  (6 × 6),     G S (S) = [b_i]_{i∈S},  b_i = g_i (n_i; c_i × n_i),

where ``G_i`` is contact ``i``'s block of the grasp matrix (paper eqs 66–67), ``K_i`` its contact
stiffness and ``g_i = ∂F_n/∂P`` its actuation gain, all at the *design pressure* (mid-range by
default) — the linearisation point synthesis ranks layouts at. Holding the head under gravity is
decided exactly, over the whole pressure range (:mod:`.exact`).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..grasp.analysis import normal_contact_stiffness
from ..grasp.contact_model import ContactModel
from ..grasp.linear_model import contact_stiffness
from ..grasp.matrix import contact_dim, grasp_matrix, normal_index
from ..grasp.operating import gravity_wrench
from ..mechanism import Mechanism
from .batched import evaluate_grouped

DOF_NAMES = ("x", "y", "z", "rx", "ry", "rz")
HOLD_MODES = ("closure", "gravity", "both", "none")
OBJECTIVES = ("sigma_min", "isotropy", "peak_pressure", "yoshikawa")

#: Directions (commensurate wrench space) on which the necessary hold / closure bounds are
#: tested: the 12 ± axes and 52 fixed pseudo-random unit directions (seeded, so every run and
#: every worker tests the same ones).
N_BOUND_DIRECTIONS = 64


def bound_directions() -> np.ndarray:
    """Unit test directions ``(U, 6)`` in the commensurate wrench space ``(f; m/L)``."""
    axes = np.vstack([np.eye(6), -np.eye(6)])
    rng = np.random.default_rng(20240601)
    extra = rng.normal(size=(N_BOUND_DIRECTIONS - 12, 6))
    extra /= np.linalg.norm(extra, axis=1, keepdims=True)
    return np.vstack([axes, extra])


@dataclass(frozen=True)
class Requirements:
    """What a layout must achieve.

    Attributes
    ----------
    dofs : tuple of int
        Head DOFs (0..5 = x, y, z, rx, ry, rz) the valves must be able to move along on their own,
        i.e. each unit twist ``e_j`` lies in the range of ``M``.
    hold : str
        ``"gravity"`` (pressures within the limits hold the head's weight with every contact
        inside its friction cone by ``cone_margin``), ``"closure"`` (force closure),
        ``"both"`` or ``"none"``.
    min_sigma_m : float
        Smallest semi-axis of the translational manipulability ellipsoid over the required
        translations [m] (pressure changes of half the range per valve).
    min_sigma_rad : float
        Same for the required rotations [rad].
    workspace : bool
        The correction box must be reachable from the design pressures.
    correction_box : ndarray, shape (6,)
        Half-widths (m, m, m, rad, rad, rad).
    cone_margin : float
        Required friction-cone margin ρ of the gravity hold (as :func:`iabcli.grasp.operating_point`).
    min_normal_force_n : float
        Every IAB keeps at least this normal force when holding [N].
    """

    dofs: tuple[int, ...] = (0, 1, 2, 3, 4, 5)
    hold: str = "gravity"
    min_sigma_m: float = 0.0
    min_sigma_rad: float = 0.0
    workspace: bool = False
    correction_box: np.ndarray = field(
        default_factory=lambda: np.array([0.005] * 3 + [np.radians(3.0)] * 3)
    )
    cone_margin: float = 0.2
    min_normal_force_n: float = 0.1

    def __post_init__(self):
        if self.hold not in HOLD_MODES:
            raise ValueError(f"hold must be one of {HOLD_MODES}, got {self.hold!r}")
        if not self.dofs or any(d not in range(6) for d in self.dofs):
            raise ValueError(f"dofs must be a non-empty subset of 0..5, got {self.dofs!r}")
        object.__setattr__(self, "dofs", tuple(sorted({int(d) for d in self.dofs})))

    @property
    def needs_gravity(self) -> bool:
        return self.hold in ("gravity", "both")

    @property
    def needs_closure(self) -> bool:
        return self.hold in ("closure", "both")

    @property
    def all_dofs(self) -> bool:
        return len(self.dofs) == 6


@dataclass(frozen=True)
class SynthesisProblem:
    """Candidate sites and what synthesis must find.

    Attributes
    ----------
    sites : Mechanism
        One IAB at every candidate site (``n`` sites), at its nominal standoff and type.
    regions : tuple of str, length n
        Anatomical region of each site.
    mirror : ndarray of int, shape (n,)
        Index of each site's mirror partner (x → −x); its own index for a site on the
        mid-sagittal plane.
    count_min, count_max : int
        IAB numbers to search.
    requirements : Requirements
    objective : str
        ``"sigma_min"`` | ``"isotropy"`` | ``"yoshikawa"`` (maximised) | ``"peak_pressure"``
        (minimised).
    keep : int
        How many ranked layouts to return at the smallest count.
    radius_range_m, thickness_range_m : (float, float)
        Size-synthesis ranges of the disc radius and the wall thickness [m].
    standoff_range_m : (float, float) or None
        Standoff range [m] if sites may move along their axes.
    ring_c4_range_pa : (float, float) or None
        Ring-stiffness range [Pa] if size synthesis chooses it (one value for the layout: one
        fabric mesh for every IAB); needs ``ring_family``.
    pressure_min_range_pa, pressure_max_range_pa : (float, float) or None
        Ranges [Pa] of the regulator's pressure floor / ceiling if size synthesis chooses them
        (the same for every IAB); need ``ring_family`` (its tables reach low pressures).
    ring_family : RingFamily or None
        Actuator tables of the sites' material at several ring stiffnesses
        (:mod:`.ring_stiffness`), over a pressure range covering every size in the ranges.
    site_ring_c4_pa : ndarray (n,) or None
        Each site's nominal ring stiffness [Pa] (with ``ring_family``).
    design_pressure_pa : float or None
        Linearisation pressure of every IAB (default: mid-range).
    name : str
    """

    sites: Mechanism
    regions: tuple[str, ...]
    mirror: np.ndarray
    count_min: int
    count_max: int
    requirements: Requirements = field(default_factory=Requirements)
    objective: str = "sigma_min"
    keep: int = 5
    radius_range_m: tuple[float, float] = (0.0225, 0.035)
    thickness_range_m: tuple[float, float] = (0.002, 0.003)
    standoff_range_m: tuple[float, float] | None = None
    design_pressure_pa: float | None = None
    name: str = "candidates"
    ring_c4_range_pa: tuple[float, float] | None = None
    pressure_min_range_pa: tuple[float, float] | None = None
    pressure_max_range_pa: tuple[float, float] | None = None
    ring_family: Any = None
    site_ring_c4_pa: np.ndarray | None = None

    def __post_init__(self):
        n = self.sites.n
        mirror = np.asarray(self.mirror, dtype=int)
        if (
            mirror.shape != (n,)
            or np.any(mirror < 0)
            or np.any(mirror >= n)
            or np.any(mirror[mirror] != np.arange(n))
        ):
            raise ValueError("mirror must be an involution on the site indices")
        object.__setattr__(self, "mirror", mirror)
        if len(self.regions) != n:
            raise ValueError("one region per site")
        if not 1 <= self.count_min <= self.count_max <= n:
            raise ValueError(f"need 1 <= count_min <= count_max <= {n}")
        if self.objective not in OBJECTIVES:
            raise ValueError(f"objective must be one of {OBJECTIVES}")
        for name in ("ring_c4_range_pa", "pressure_min_range_pa", "pressure_max_range_pa"):
            rng = getattr(self, name)
            if rng is not None and not (0 < rng[0] <= rng[1]):
                raise ValueError(f"{name} must satisfy 0 < min <= max, got {rng}")
        if self.sizes_ring_or_pressure and (
            self.ring_family is None or self.site_ring_c4_pa is None
        ):
            raise ValueError("sizing the ring stiffness or the pressure range needs ring_family")
        if self.site_ring_c4_pa is not None:
            c4 = np.asarray(self.site_ring_c4_pa, dtype=float)
            if c4.shape != (n,):
                raise ValueError("one nominal ring stiffness per site")
            object.__setattr__(self, "site_ring_c4_pa", c4)

    @property
    def n(self) -> int:
        return self.sites.n

    @property
    def sizes_ring_or_pressure(self) -> bool:
        """Whether size synthesis chooses the ring stiffness or the pressure range."""
        return any(
            r is not None
            for r in (self.ring_c4_range_pa, self.pressure_min_range_pa, self.pressure_max_range_pa)
        )

    def restricted(self, keep) -> SynthesisProblem:
        """The same problem on the sites ``keep`` only (a site whose partner is dropped becomes
        its own mirror, so mirror pruning is then not used for it)."""
        from dataclasses import replace

        idx = np.asarray(sorted(int(i) for i in keep), dtype=int)
        pos = {int(i): j for j, i in enumerate(idx)}
        mirror = np.array([pos.get(int(self.mirror[i]), j) for j, i in enumerate(idx)])
        return replace(
            self,
            sites=self.sites.subset(idx),
            regions=tuple(self.regions[i] for i in idx),
            site_ring_c4_pa=None if self.site_ring_c4_pa is None else self.site_ring_c4_pa[idx],
            mirror=mirror,
            count_min=min(self.count_min, idx.size),
            count_max=min(self.count_max, idx.size),
        )

    @property
    def pressure_pa(self) -> float:
        """Design (linearisation) pressure [Pa]."""
        m = self.sites
        return (
            0.5 * (m.p_min_pa + m.p_max_pa)
            if self.design_pressure_pa is None
            else float(self.design_pressure_pa)
        )

    @property
    def key(self) -> str:
        """A fingerprint of the problem (workers cache solver objects under it)."""
        m = self.sites
        h = hashlib.sha256()
        for a in (
            m.points_m,
            m.frames,
            m.standoff_m,
            m.disc_radius_m,
            m.thickness_m,
            self.mirror,
            self.requirements.correction_box,
        ):
            h.update(np.ascontiguousarray(a, dtype=float).tobytes())
        h.update(
            repr(
                (
                    self.regions,
                    self.count_min,
                    self.count_max,
                    self.requirements.dofs,
                    self.requirements.hold,
                    self.requirements.min_sigma_m,
                    self.requirements.min_sigma_rad,
                    self.requirements.workspace,
                    self.objective,
                    self.keep,
                    m.contact_model,
                    m.friction,
                    m.torsional_friction_m,
                    m.p_min_pa,
                    m.p_max_pa,
                    m.head_mass_kg,
                    tuple(m.head_com_m),
                    self.design_pressure_pa,
                )
            ).encode()
        )
        # the force models too: the same sites with other actuators are another problem
        h.update(repr(tuple((type(a).__qualname__, repr(a)) for a in m.actuators)).encode())
        return h.hexdigest()[:16]


@dataclass(frozen=True)
class SiteTables:
    """Per-site arrays from which any subset's screening quantities are sums or gathers.

    Attributes
    ----------
    model : str
        Contact model; ``mc`` force components per contact.
    points_m : ndarray (n, 3)
    normals : ndarray (n, 3)
    r2_m2 : ndarray (n,)
        ``|c_i|²`` (the characteristic length of a subset is the RMS of ``|c_i|``) [m²].
    g_blocks : ndarray (n, 6, mc)
        ``G_i`` [1; m].
    k_diag : ndarray (n, mc)
        Contact stiffness at the design pressure [N/m …].
    h_blocks : ndarray (n, 6, 6)
        ``G_i K_i G_iᵀ``.
    b_cols : ndarray (n, 6)
        ``G_i S_i`` [N/Pa; N·m/Pa].
    gain_n_per_pa, kn_n_per_m, patch_radius_m : ndarray (n,)
        At the design pressure.
    f_lo_n, f_hi_n : ndarray (n,)
        Normal-force range over ``[P_min, P_max]`` (``f_lo`` raised to the minimum normal force).
    reaches : ndarray of bool (n,)
        ``F(P_max) ≥`` the minimum normal force (the IAB can keep contact at all).
    gamma_lo_m, gamma_hi_m, gamma_design_m : ndarray (n,)
        Torsional friction length at ``P_min``, ``P_max`` and the design pressure [m].
    hold_support : ndarray (n, U)
        Largest ``uᵀ w_i`` contact ``i`` can apply within its cone (margin ρ, ``γ_hi``) and its
        force range, per bound direction ``u`` [N].
    hold_rhs : ndarray (U,)
        ``−uᵀ w_g``: what the contacts together must reach along ``u`` [N].
    closure_kappa : ndarray (n, U)
        ``max uᵀ w_i`` per unit normal force with no margin (> 0: contact ``i`` can push along
        ``u``) [–].
    length_scale_m : float
        The fixed length that makes the bound directions commensurate (RMS over all sites).
    wg : ndarray (6,)
        Gravity wrench [N; N·m].
    pressure_pa, p_min_pa, p_max_pa : float
    """

    model: str
    mc: int
    points_m: np.ndarray
    normals: np.ndarray
    r2_m2: np.ndarray
    g_blocks: np.ndarray
    k_diag: np.ndarray
    h_blocks: np.ndarray
    b_cols: np.ndarray
    gain_n_per_pa: np.ndarray
    kn_n_per_m: np.ndarray
    patch_radius_m: np.ndarray
    f_lo_n: np.ndarray
    f_hi_n: np.ndarray
    reaches: np.ndarray
    gamma_lo_m: np.ndarray
    gamma_hi_m: np.ndarray
    gamma_design_m: np.ndarray
    hold_support: np.ndarray
    hold_rhs: np.ndarray
    closure_kappa: np.ndarray
    length_scale_m: float
    wg: np.ndarray
    pressure_pa: float
    p_min_pa: float
    p_max_pa: float


def _torsion_lengths(mech, c_patch: np.ndarray) -> np.ndarray:
    if mech.torsional_friction_m is not None:
        return np.full(mech.n, float(mech.torsional_friction_m))
    return 2.0 * mech.friction * np.asarray(c_patch, dtype=float) / 3.0


def _support_kappa(points, normals, dirs, length, mu, gamma, model):
    """``max_{f∈cone, f_n=1} uᵀ (f; c×f + m_n n)`` per site and direction: (n, U)."""
    a = dirs[:, :3]  # force part
    b = dirs[:, 3:] / length  # moment part (commensurate u = (a; b/L))
    # uᵀ(f; c×f) = f·(a + b×c)
    v = a[None, :, :] + np.cross(b[None, :, :], points[:, None, :])  # (n, U, 3)
    vn = np.einsum("nuj,nj->nu", v, normals)
    kappa = vn.copy()
    if model != ContactModel.FRICTIONLESS:
        vt = np.linalg.norm(v - vn[..., None] * normals[:, None, :], axis=-1)
        kappa += mu[:, None] * vt
    if model == ContactModel.SOFT_FINGER:
        kappa += gamma[:, None] * np.abs(np.einsum("uj,nj->nu", b, normals))
    return kappa


class SiteModelError(ValueError):
    """A site's actuator model cannot be evaluated where synthesis needs it.

    Attributes
    ----------
    index : int
        The site.
    """

    def __init__(self, index: int, site_id: str, message: str):
        self.index = index
        self.site_id = site_id
        super().__init__(f"site {site_id!r}: {message}")


def _evaluate_sites(ids, acts, method, p, s):
    try:
        return evaluate_grouped(acts, method, p, s)
    except ValueError:
        for i, a in enumerate(acts):  # find the first site that fails and say why
            try:
                evaluate_grouped([a], method, p[i : i + 1], s[i : i + 1])
            except ValueError as exc:
                raise SiteModelError(
                    i,
                    ids[i],
                    f"actuator model fails at {p[i] / 1e3:.1f} kPa, "
                    f"standoff {s[i] * 1e3:.2f} mm: {exc}",
                ) from None
        raise


def site_tables(problem: SynthesisProblem, actuators=None, standoff_m=None) -> SiteTables:
    """Reduce the candidate sites to per-site screening tables.

    Parameters
    ----------
    problem : SynthesisProblem
    actuators : sequence of ActuatorModel, optional
        Override the sites' actuators (size synthesis).
    standoff_m : ndarray (n,), optional
        Override the standoffs [m] (size synthesis).

    Returns
    -------
    SiteTables
    """
    m = problem.sites
    req = problem.requirements
    model = m.contact_model
    mc, ni = contact_dim(model), normal_index(model)
    acts = m.actuators if actuators is None else tuple(actuators)
    s = m.standoff_m if standoff_m is None else np.asarray(standoff_m, dtype=float)
    n = m.n
    p = np.full(n, problem.pressure_pa)
    # k_n along the normal from −∂F/∂s along the axis, as the grasp analysis does
    kn = normal_contact_stiffness(
        _evaluate_sites(m.ids, acts, "normal_stiffness_n_per_m", p, s),
        np.asarray(m.frames)[:, :, 2],
        m.axes,
    )
    gain = _evaluate_sites(m.ids, acts, "force_gain_n_per_pa", p, s)
    cpatch = _evaluate_sites(m.ids, acts, "contact_radius_m", p, s)
    pts = np.asarray(m.points_m, dtype=float)
    frames = np.asarray(m.frames, dtype=float)
    g = grasp_matrix(pts[:, None, :], frames[:, None, :, :], model)  # (n, 6, mc)
    k = contact_stiffness(kn[:, None], cpatch[:, None], model).reshape(n, mc)
    h = np.einsum("nik,nk,njk->nij", g, k, g)
    b = g[:, :, ni] * gain[:, None]
    f_lo = _evaluate_sites(m.ids, acts, "normal_force_n", np.full(n, m.p_min_pa), s)
    f_hi = _evaluate_sites(m.ids, acts, "normal_force_n", np.full(n, m.p_max_pa), s)
    fmin = req.min_normal_force_n
    reaches = f_hi >= fmin
    f_lo_eff = np.maximum(f_lo, fmin)
    gam_lo = _torsion_lengths(
        m, _evaluate_sites(m.ids, acts, "contact_radius_m", np.full(n, m.p_min_pa), s)
    )
    gam_hi = _torsion_lengths(
        m, _evaluate_sites(m.ids, acts, "contact_radius_m", np.full(n, m.p_max_pa), s)
    )
    gam_design = _torsion_lengths(m, cpatch)
    normals = frames[:, :, 2]
    length = float(np.sqrt(np.mean(np.sum(pts * pts, axis=1)))) or 1.0
    dirs = bound_directions()
    rho = req.cone_margin
    mu = np.full(n, m.friction)
    kap = _support_kappa(
        pts, normals, dirs, length, (1 - rho) * mu, (1 - rho) * np.maximum(gam_hi, gam_lo), model
    )
    support = np.where(kap > 0, f_hi[:, None] * kap, f_lo_eff[:, None] * kap)
    support = np.where(reaches[:, None], support, -np.inf)
    wg = gravity_wrench(m.head_mass_kg, m.head_com_m)
    wg_s = np.concatenate([wg[:3], wg[3:] / length])
    rhs = -(dirs @ wg_s)
    kap0 = _support_kappa(pts, normals, dirs, length, mu, gam_design, model)
    return SiteTables(
        model,
        mc,
        pts,
        normals,
        np.sum(pts * pts, axis=1),
        g,
        k,
        h,
        b,
        gain,
        kn,
        cpatch,
        f_lo_eff,
        f_hi,
        reaches,
        gam_lo,
        gam_hi,
        gam_design,
        support,
        rhs,
        kap0,
        length,
        wg,
        float(problem.pressure_pa),
        float(m.p_min_pa),
        float(m.p_max_pa),
    )


def mirror_symmetric(
    problem: SynthesisProblem,
    tables: SiteTables | None = None,
    atol_m: float = 1e-6,
    rtol: float = 1e-6,
) -> bool:
    """Whether the whole problem is invariant under the mirror x → −x with the site pairing.

    Pruning by mirror symmetry is only used when this holds: each site's contact point, normal,
    standoff, size, actuator response and region equal its partner's mirrored, and the gravity
    wrench (head centre of mass) is itself mirror symmetric.
    """
    m = problem.sites
    t = site_tables(problem) if tables is None else tables
    j = problem.mirror
    flip = np.array([-1.0, 1.0, 1.0])
    if not np.any(j != np.arange(m.n)):
        return True
    if abs(m.head_com_m[0]) > atol_m:
        return False
    checks = [
        np.allclose(m.points_m * flip, m.points_m[j], atol=atol_m),
        np.allclose(t.normals * flip, t.normals[j], atol=1e-6),
        np.allclose(m.standoff_m, m.standoff_m[j], atol=atol_m),
        np.allclose(m.disc_radius_m, m.disc_radius_m[j], rtol=rtol),
        np.allclose(m.thickness_m, m.thickness_m[j], rtol=rtol),
        np.allclose(t.kn_n_per_m, t.kn_n_per_m[j], rtol=rtol),
        np.allclose(t.gain_n_per_pa, t.gain_n_per_pa[j], rtol=rtol),
        np.allclose(t.patch_radius_m, t.patch_radius_m[j], rtol=rtol),
        np.allclose(t.f_lo_n, t.f_lo_n[j], rtol=rtol),
        np.allclose(t.f_hi_n, t.f_hi_n[j], rtol=rtol),
        all(problem.regions[i] == problem.regions[j[i]] for i in range(m.n)),
    ]
    return bool(all(checks))


def sites_mechanism(
    points_m,
    frames,
    standoff_m,
    actuators,
    ids=None,
    *,
    mounts_m=None,
    axes=None,
    contact_model: str = ContactModel.SOFT_FINGER,
    friction: float = 0.5,
    torsional_friction_m: float | None = None,
    p_min_pa: float = 20684.0,
    p_max_pa: float = 103421.0,
    head_mass_kg: float = 5.0,
    head_com_m=None,
    disc_radius_m=0.0275,
    thickness_m=0.0025,
    correction_box=None,
    name: str = "sites",
):
    """A :class:`~iabcli.mechanism.Mechanism` with one IAB per candidate site, from arrays.

    Parameters
    ----------
    points_m : (n, 3) contact points [m]; frames : (n, 3, 3) contact frames (columns x, y,
    inward normal); standoff_m : (n,) [m]; actuators : n actuator models; ids : n names.
    mounts_m, axes : (n, 3), optional
        Default: ``points − standoff · normal`` and the inward normals.
    The rest are the layout-wide parameters in SI (defaults: the paper's 3–15 psi, μ = 0.5,
    a 5 kg head, 2.75 cm × 2.5 mm discs).
    """
    from ..mechanism import Mechanism

    pts = np.asarray(points_m, dtype=float)
    fr = np.asarray(frames, dtype=float)
    n = pts.shape[0]
    s = np.broadcast_to(np.asarray(standoff_m, dtype=float), (n,)).copy()
    nrm = fr[:, :, 2]
    ax = nrm.copy() if axes is None else np.asarray(axes, dtype=float)
    mounts = pts - s[:, None] * ax if mounts_m is None else np.asarray(mounts_m, dtype=float)
    box = (
        np.array([0.005] * 3 + [np.radians(3.0)] * 3)
        if correction_box is None
        else np.asarray(correction_box, dtype=float)
    )
    return Mechanism(
        name=name,
        ids=tuple(ids) if ids is not None else tuple(f"s{i}" for i in range(n)),
        mounts_m=mounts,
        axes=ax,
        points_m=pts,
        frames=fr,
        standoff_m=s,
        curvatures_per_m=np.zeros((n, 2)),
        actuators=tuple(actuators),
        disc_radius_m=np.broadcast_to(np.asarray(disc_radius_m, float), (n,)).copy(),
        thickness_m=np.broadcast_to(np.asarray(thickness_m, float), (n,)).copy(),
        contact_model=contact_model,
        friction=float(friction),
        torsional_friction_m=torsional_friction_m,
        p_min_pa=float(p_min_pa),
        p_max_pa=float(p_max_pa),
        max_rate_pa_s=68947.6,
        time_constant_s=0.05,
        head_mass_kg=float(head_mass_kg),
        head_inertia_kg_m2=np.eye(3) * 0.02,
        head_com_m=np.zeros(3) if head_com_m is None else np.asarray(head_com_m, float),
        correction_box=box,
        valves=np.arange(n),
        iab_density_kg_m3=np.full(n, 1070.0),
    )


def mirror_index(points_m, atol_m: float = 1e-6) -> np.ndarray:
    """Pair each site with the site at its mirrored position (x → −x); itself if none."""
    pts = np.asarray(points_m, dtype=float)
    flip = pts * np.array([-1.0, 1.0, 1.0])
    d = np.linalg.norm(flip[:, None, :] - pts[None, :, :], axis=2)
    j = np.argmin(d, axis=1)
    return np.where(d[np.arange(len(pts)), j] <= atol_m, j, np.arange(len(pts)))
