"""Workspace: zonotope support, pure-axis reach and the required correction box."""

import os

os.environ.setdefault("MPLBACKEND", "Agg")

import numpy as np
import pytest
from scipy.optimize import linprog

from iabcli.grasp.workspace import support_reach, workspace


def test_diagonal_map_reach_and_box_fit():
    # Valve j moves only coordinate j by gain_j per Pa: every reach is gain × pressure room.
    gain = np.array([1e-7, 1e-7, 1e-7, 1e-6, 1e-6, 1e-6])
    m = np.diag(gain)
    p0 = np.full(6, 5e4)
    ws = workspace(m, p0, 2e4, 1e5)
    up, down = gain * 5e4, gain * 3e4
    np.testing.assert_allclose(ws.axis_reach[0::2], up, rtol=1e-9)
    np.testing.assert_allclose(ws.axis_reach[1::2], down, rtol=1e-9)
    np.testing.assert_allclose(ws.support_reach, ws.axis_reach, rtol=1e-9)
    # box: 5 mm vs 3 mm downward reach in translation → scale 0.6, limited by the − directions
    assert ws.box_scale == pytest.approx(
        min(3e-3 / 5e-3, np.radians(1.71887) / np.radians(3)), rel=1e-4
    )
    assert not ws.fits
    assert "−translation along x (left–right)" in ws.limiting
    ws_small = workspace(m, p0, 2e4, 1e5, (0.002, 0.002, 0.002, 0.01, 0.01, 0.01))
    assert ws_small.fits and ws_small.limiting == ()


def test_support_function_matches_lp_and_is_batched():
    rng = np.random.default_rng(13)
    m = rng.normal(size=(5, 6, 8)) * 1e-7
    lo, hi = -rng.uniform(1e4, 3e4, 8), rng.uniform(1e4, 3e4, 8)
    sr = support_reach(m, lo, hi)
    assert sr.shape == (5, 12)
    for k in (0, 4):
        for j in range(12):
            e = np.zeros(6)
            e[j // 2] = 1.0 if j % 2 == 0 else -1.0
            # costs scaled to O(1): HiGHS drops coefficients ~1e-7 as noise
            res = linprog(-1e7 * (e @ m[k]), bounds=list(zip(lo, hi, strict=False)), method="highs")
            assert sr[k, j] == pytest.approx(-res.fun / 1e7, rel=1e-9)


def test_rank_deficient_map_cannot_reach_pure_rotations():
    m = np.zeros((6, 3))
    m[0:3, 0:3] = np.eye(3) * 1e-7
    ws = workspace(m, np.full(3, 5e4), 2e4, 1e5)
    np.testing.assert_allclose(ws.axis_reach[6:], 0.0, atol=1e-15)
    assert ws.box_scale == pytest.approx(0.0, abs=1e-12) and not ws.fits


def test_box_scale_is_the_largest_fitting_fraction():
    rng = np.random.default_rng(14)
    m = rng.normal(size=(6, 8)) * 2e-7
    p0 = np.full(8, 6e4)
    ws = workspace(m, p0, 2e4, 1e5)
    box = np.asarray(ws.required_half_widths)
    s = ws.box_scale
    assert s > 0
    # every vertex of s·C is reachable, and a slightly larger box is not
    verts = np.array(np.meshgrid(*[[-1, 1]] * 6, indexing="ij")).reshape(6, -1).T * box

    def reachable(v):
        res = linprog(
            np.zeros(8), A_eq=m * 4e4 / 1e-3, b_eq=v / 1e-3, bounds=[(-1, 1)] * 8, method="highs"
        )
        return res.status == 0

    assert all(reachable(s * (1 - 1e-6) * v) for v in verts)
    assert not all(reachable(s * 1.01 * v) for v in verts)
