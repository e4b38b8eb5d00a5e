"""The analyze_contacts entry point on a paper-like 8-IAB layout."""

import os

os.environ.setdefault("MPLBACKEND", "Agg")

import numpy as np
import pytest
from test_grasp_fixtures import AnalyticDomeActuator, ellipsoid_contacts, paper_like_ellipsoid

from iabcli.grasp import analyze_contacts

PSI = 6894.757


@pytest.fixture(scope="module")
def analysis():
    pts, fr, s, acts = paper_like_ellipsoid()
    return analyze_contacts(pts, fr, s, "soft-finger", 0.5, None, acts, 3 * PSI, 15 * PSI, 5.0)


def test_full_analysis_is_complete_and_consistent(analysis):
    a = analysis
    assert a.rank_g == 6 and a.closure.force_closure and a.closure.margin > 0
    assert a.null_space.shape == (32, 26)
    assert "graspable" in a.classes.labels
    assert a.operating.feasible
    assert a.linear is not None and a.linear.manipulation.shape == (6, 8)
    assert np.all(a.manipulability.translational_semi_axes_mm > 0.5)
    assert np.all(a.manipulability.rotational_semi_axes_deg > 0.1)
    assert np.isfinite(a.manipulability.condition_number)
    assert a.uncontrollable_dofs == ()
    assert a.internal.squeeze_feasible
    assert a.wrench_capacity.capacity.shape == (12,)
    assert np.all(a.wrench_capacity.capacity > 0)
    assert a.workspace.axis_reach.shape == (12,)
    np.testing.assert_allclose(a.pressure_scale_pa, 6 * PSI)


def test_mirror_symmetric_layout_through_the_whole_pipeline(analysis):
    # paper-like layout is left/right symmetric: translational ellipsoid symmetric under x → −x,
    # the left/right wrench capacities equal, the mirrored IABs at equal pressure.
    a = analysis
    m = a.linear.manipulation * a.pressure_scale_pa
    q = np.diag([-1.0, 1.0, 1.0])
    et = m[:3] @ m[:3].T
    np.testing.assert_allclose(q @ et @ q, et, atol=1e-6 * np.abs(et).max())
    p = a.operating.pressures_pa
    np.testing.assert_allclose(p[0::2], p[1::2], rtol=1e-4)
    cap = a.wrench_capacity.capacity
    assert cap[0] == pytest.approx(cap[1], rel=1e-4)


def test_infeasible_layout_still_reports_geometry_and_reason():
    d = np.array([[0.3, 0.2, 1.0], [-0.3, 0.2, 1.0], [0.0, -0.3, 1.0], [0.2, 0.5, 0.8]])
    pts, fr = ellipsoid_contacts(d)
    a = analyze_contacts(
        pts,
        fr,
        np.full(4, 0.012),
        "point-with-friction",
        0.5,
        None,
        [AnalyticDomeActuator()] * 4,
        3 * PSI,
        15 * PSI,
        5.0,
    )
    assert not a.operating.feasible and a.operating.reason
    assert a.linear is None and a.manipulability is None and a.workspace is None
    assert a.rank_g == 6 and not a.closure.force_closure


def test_summary_is_json_ready_with_the_issue_keys(analysis):
    import json

    ids = [f"iab{i}" for i in range(8)]
    d = json.loads(json.dumps(analysis.as_record(ids)))
    for key in (
        "rank_G",
        "force_closure",
        "force_closure_margin",
        "null_space_dim",
        "grasp_classes",
        "operating_point",
        "manipulability",
        "internal_forces",
        "wrench_capacity",
        "workspace",
    ):
        assert key in d
    assert set(d["operating_point"]["pressures_kpa"]) == set(ids)
    assert d["operating_point"]["feasible"] is True
    for key in (
        "translational_semi_axes_mm",
        "rotational_semi_axes_deg",
        "yoshikawa",
        "condition_number",
        "uncontrollable_dofs",
    ):
        assert key in d["manipulability"]
    for key in ("controllable_dim", "squeeze_feasible", "squeeze_margin"):
        assert key in d["internal_forces"]


def test_linearisation_at_an_infeasible_point_on_request():
    d = np.array(
        [
            [0.3, 0.2, 1.0],
            [-0.3, 0.2, 1.0],
            [0.0, -0.3, 1.0],
            [0.2, 0.5, 0.8],
            [0.0, 0.0, -1.0],
            [0.5, 0.0, 0.0],
            [-0.5, 0.0, 0.0],
        ]
    )
    pts, fr = ellipsoid_contacts(d)
    # 80 kg "head": too heavy for 3–15 psi, but the linear model is still wanted for a report
    a = analyze_contacts(
        pts,
        fr,
        np.full(7, 0.012),
        "soft-finger",
        0.5,
        None,
        [AnalyticDomeActuator()] * 7,
        3 * PSI,
        15 * PSI,
        80.0,
        linearise_when_infeasible=True,
    )
    assert not a.operating.feasible and "kPa" in a.operating.reason
    assert a.linear is not None and a.manipulability is not None and a.workspace is not None
