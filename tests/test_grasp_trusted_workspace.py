"""The trusted workspace: every claimed box vertex is reached on the nonlinear contact model
(the equilibrium the simulator uses), and a box 20 % larger is not."""

from __future__ import annotations

import numpy as np
import pytest
from test_grasp_fixtures import paper_like_ellipsoid

from iabcli.grasp.analysis import analyze_contacts
from iabcli.grasp.operating import HoldObjective, nonlinear_statics
from iabcli.grasp.requirements import ClinicalRequirements
from iabcli.grasp.trusted_workspace import reachable_box, verify_box


@pytest.fixture(scope="module")
def analysed():
    pts, fr, s, acts = paper_like_ellipsoid()
    # the mid-range hold leaves authority both ways (at the gentlest hold the IABs sit on their
    # floor and the box shrinks to nothing: the trade-off the report's curve shows)
    req = ClinicalRequirements(
        skin_pressure_max_pa=80e3, cone_margin=0.3, objective=HoldObjective.MID_RANGE
    )
    a = analyze_contacts(
        pts, fr, s, "soft-finger", 0.5, None, acts, 20e3, 100e3, 5.0, requirements=req
    )
    statics = nonlinear_statics(
        pts, fr, s, acts, "soft-finger", a.operating.contact_forces, a.linear.stiffness_diag, 5.0
    )
    return a, statics


def test_claimed_box_is_reached_on_the_nonlinear_model(analysed):
    a, _ = analysed
    assert a.reach is not None and 0.01 < a.reach.fraction < 1.0
    v = a.verification
    assert v is not None and v.fraction == pytest.approx(a.reach.fraction)
    assert v.reached.all(), v.pose_error
    assert np.max(v.pose_error[:, 0]) <= 1e-4 and np.max(v.cone_utilisation) <= 1.0
    lo, hi = a.reach.p_lo_pa, a.reach.p_hi_pa
    assert np.all(v.pressures_pa >= lo - 1e-6) and np.all(v.pressures_pa <= hi + 1e-6)
    assert np.all(hi <= 80e3 + 1e-6)  # the skin limit caps the IABs' pressures


def test_a_box_20_percent_larger_is_not_reached(analysed):
    a, statics = analysed
    r = a.reach
    big = verify_box(
        statics, 1.2 * r.fraction, r.vertices, r.pressures_pa, r.p_lo_pa, r.p_hi_pa, 0.5,
        stop_on_failure=True,
    )  # fmt: skip
    assert not big.all_reached
    # the early stop refutes exactly where the full check does
    first = int(np.argmin(big.reached))
    full = verify_box(
        statics, 1.2 * r.fraction, r.vertices[:, : first + 1], r.pressures_pa[: first + 1],
        r.p_lo_pa, r.p_hi_pa, 0.5,
    )  # fmt: skip
    assert full.reached[:first].all() and not full.reached[first]


def test_pure_axis_reach_bounds_the_box_and_relaxing_a_limit_never_shrinks_it(analysed):
    a, _ = analysed
    r = a.reach
    need_minus, need_plus = a.requirements.box_minus, a.requirements.box_plus
    # the box fraction cannot exceed any axis's own fraction
    axis_frac = np.minimum(r.axis_minus / need_minus, r.axis_plus / need_plus)
    assert r.fraction <= np.min(axis_frac) * (1 + 1e-6)
    for relaxed in r.relaxed.values():
        assert relaxed >= r.fraction * (1 - 1e-6)


def test_an_unconstrained_lp_matches_the_first_versions_workspace():
    """With no skin limit, no cones (frictionless) and a symmetric box the reach LP is the
    first version's box scale (an independent implementation of the same LP)."""
    from iabcli.grasp.workspace import workspace

    rng = np.random.default_rng(3)
    m = rng.normal(size=(6, 8)) * 1e-7
    p0 = np.full(8, 50e3)
    box = np.array([0.003] * 3 + [0.03] * 3)
    f0 = np.zeros((8, 1))
    f0[:, 0] = 100.0  # frictionless: only the normal-force floor, far away
    r = reachable_box(
        m, np.zeros((8, 8)), f0, "frictionless", 0.5, np.zeros(8), p0, 20e3, 100e3, box, box
    )
    ws = workspace(m, p0, 20e3, 100e3, box)
    assert r.fraction == pytest.approx(ws.box_scale, rel=1e-6)


def test_one_blocked_lp_gives_each_directions_own_reach():
    """The twelve single-axis reaches come from one LP with independent blocks; each equals the
    reach of its own LP."""
    from iabcli.grasp.contact_model import ContactModel
    from iabcli.grasp.trusted_workspace import _Lp

    rng = np.random.default_rng(7)
    n = 8
    m = rng.normal(size=(6, n)) * 1e-7
    f_int = rng.normal(size=(n * 4, n)) * 1e-4
    f0 = np.tile([0.0, 0.0, 5.0, 0.0], n)
    gam = np.full(n, 0.01)
    dirs = np.zeros((6, 12))
    dirs[np.arange(12) // 2, np.arange(12)] = np.where(np.arange(12) % 2 == 0, 1.0, -1.0)
    bounded = _Lp(m, f_int, f0, ContactModel.SOFT_FINGER, 0.5, gam, np.full(n, -5e3),
                  np.full(n, 5e3), 0.1)  # fmt: skip
    each = bounded.max_scale_each(dirs)
    one = np.array([bounded.max_scale(dirs[:, j : j + 1])[0] for j in range(12)])
    np.testing.assert_allclose(each, one, rtol=1e-6, atol=1e-12)
    assert np.all(np.isfinite(each)) and np.all(each > 0)


def test_a_passive_supports_skin_limit_bounds_its_force_at_every_claimed_vertex():
    """A 20 kPa skin limit leaves the bladders room; a headrest area that puts its own cap
    (limit × area) 0.05 % above its hold force makes that cap bind: without the support's row
    the LP's vertices overload it, with the row every vertex keeps it within the cap (checked on
    the LP's pressures through the internal-force map) and the claim shrinks."""
    from pathlib import Path

    from iabcli.workflow import analyze_layout

    a = analyze_layout(Path(__file__).resolve().parents[1] / "mechanisms" / "headrest-8iab.yaml")
    g, mech = a.grasp, a.mechanism
    op, lin, req = g.operating, g.linear, g.requirements
    act = mech.actuated_mask
    (k,) = np.flatnonzero(~act)
    fn0 = op.normal_forces_n[k]
    skin = 20e3
    area = np.where(act, np.nan, 1.0005 * fn0 / skin)
    args = (
        lin.manipulation, lin.internal_force_map, op.contact_forces, mech.contact_model,
        mech.friction, op.gamma_m, op.pressures_pa, g.pressure_min_pa, g.pressure_max_pa,
        req.box_minus, req.box_plus, act, skin, req.min_normal_force_n,
    )  # fmt: skip

    def support_load(reach):
        dp = reach.pressures_pa - op.pressures_pa[None, :]
        fn = fn0 + lin.internal_force_map.reshape(mech.n, 4, mech.n)[k, 2] @ dp.T
        return float(np.max(fn) / (skin * area[k]))

    capped = reachable_box(*args, support_area_m2=area)
    free = reachable_box(*args)
    assert support_load(free) > 1.0 + 1e-4  # the row matters here
    assert support_load(capped) <= 1.0 + 1e-6
    assert 0 < capped.fraction < free.fraction
