"""Generic numerics of the membrane solvers, against closed forms."""

from __future__ import annotations

import math
from itertools import pairwise

import numpy as np
import pytest

from iabcli.mechanics.numerics import (
    banded_put,
    damped_newton_banded,
    geometric_continuation,
    illinois,
    illinois_candidate,
    illinois_update,
    rk4_march,
    rk4_step,
    trapezoid_blocks,
    trapezoid_defects,
)


# ----------------------------------------------------------------------------------- RK4
def _exp_rhs(lam):
    return lambda x, y: (lam * y[0],)


@pytest.mark.parametrize("lam", [-2.0, 0.7, 1.5])
def test_rk4_is_fourth_order_on_linear_growth(lam):
    errs = []
    for n in (10, 20, 40):
        nodes = np.linspace(0.0, 1.0, n + 1)
        (y,), alive = rk4_march(
            _exp_rhs(lam),
            (np.ones(1),),
            np.zeros(1),
            np.ones(1),
            nodes,
            np.ones(1, dtype=bool),
            healthy=lambda y: np.ones(1, dtype=bool),
            dead=(None,),
        )
        assert alive[0]
        errs.append(abs(y[0] - math.exp(lam)))
    ratios = [errs[i] / errs[i + 1] for i in range(2)]
    assert all(14.0 < r < 18.0 for r in ratios), ratios  # 2^4 = 16


def test_rk4_step_single_step_matches_taylor_to_fifth_order():
    h = np.array([0.1])
    (y,) = rk4_step(_exp_rhs(1.0), np.zeros(1), h, (np.ones(1),))
    taylor4 = 1 + 0.1 + 0.1**2 / 2 + 0.1**3 / 6 + 0.1**4 / 24  # RK4 is exact to h^4 here
    assert y[0] == pytest.approx(taylor4, rel=1e-15)


def test_rk4_march_batch_members_own_grids_and_retirement():
    # members on [0, 1], [0, 2] and a masked-out member; y' = y retired once y > 3
    x0 = np.zeros(3)
    span = np.array([1.0, 2.0, 1.0])
    mask = np.array([True, True, False])
    (y,), alive = rk4_march(
        _exp_rhs(1.0),
        (np.ones(3),),
        x0,
        span,
        np.linspace(0, 1, 201),
        np.ones(3, dtype=bool),
        healthy=lambda y: y[0] < 3.0,
        dead=(-1.0,),
        mask=mask,
    )
    assert y[0] == pytest.approx(math.e, rel=1e-9) and alive[0]
    assert not alive[1] and y[1] == -1.0  # e^2 > 3: retired, set to the dead value
    assert alive[2] and y[2] == 1.0  # masked: untouched


# ----------------------------------------------------------------------------------- Illinois
def test_illinois_finds_roots_of_a_batch():
    targets = np.array([2.0, 5.0, 10.0])

    def fun(x, idx):
        g = x**3 - targets[idx]
        return g, (g, idx.astype(float))

    lo, hi = np.zeros(3), np.full(3, 4.0)
    x, (g, who) = illinois(fun, lo, hi, -targets, 64.0 - targets, 1e-14)
    np.testing.assert_allclose(x, np.cbrt(targets), rtol=1e-13)
    np.testing.assert_allclose(g, 0.0, atol=1e-11)
    assert list(who) == [0.0, 1.0, 2.0]


def test_illinois_transcendental_root_and_few_evaluations():
    calls = []

    def fun(x, idx):
        calls.append(x.size)
        g = np.cos(x) - x
        return g, (g,)

    x, _ = illinois(fun, np.zeros(1), np.ones(1), np.ones(1), np.array([math.cos(1) - 1]), 1e-15)
    assert x[0] == pytest.approx(0.7390851332151607, abs=1e-14)  # the Dottie number
    assert len(calls) < 15  # superlinear: plain regula falsi needs about twice as many


def test_illinois_update_halves_the_kept_end_after_two_same_side_replacements():
    lo, hi, glo, ghi, side = (np.array([v]) for v in (0.0, 1.0, -1.0, 1.0, 0.0))
    lo, hi, glo, ghi, side, at_hi = illinois_update(
        lo, hi, glo, ghi, side, np.array([0.8]), np.array([0.5])
    )
    assert at_hi[0] and hi[0] == 0.8 and ghi[0] == 0.5 and glo[0] == -1.0
    lo, hi, glo, ghi, side, at_hi = illinois_update(
        lo, hi, glo, ghi, side, np.array([0.6]), np.array([0.2])
    )
    assert at_hi[0] and glo[0] == -0.5  # same end twice: the other end's residual halved
    assert (
        illinois_candidate(np.array([0.0]), np.array([1.0]), np.array([-1.0]), np.array([1.0]))[0]
        == 0.5
    )
    # a secant point outside the bracket falls back to the midpoint
    assert (
        illinois_candidate(np.array([0.0]), np.array([1.0]), np.array([1.0]), np.array([1.0]))[0]
        == 0.5
    )


# ----------------------------------------------------------------------------------- collocation
def _bvp(n, rhs, jac, bc_left, bc_right, guess):
    """Trapezoidal collocation of (y, v)' = (v, rhs(y)) with y(0), y(1) fixed, by banded Newton."""
    x = np.linspace(0.0, 1.0, n)[None, :]
    m = 2 * n

    def residual(z, with_jac):
        Y = z.reshape(1, n, 2)
        f = np.stack([Y[..., 1], rhs(Y[..., 0])], axis=-1)
        d = trapezoid_defects(Y, f, x)
        R = np.concatenate(
            [Y[:, 0, :1] - bc_left, d.reshape(1, -1), Y[:, -1, :1] - bc_right], axis=1
        )
        J = np.zeros((1, n, 2, 2))
        J[..., 0, 1] = 1.0
        J[..., 1, 0] = jac(Y[..., 0])
        return R, J

    def banded(J):
        lo, up = 2, 2
        ab = np.zeros((1, lo + up + 1, m))
        left, right = trapezoid_blocks(np.diff(x, axis=1), J)
        banded_put(ab, up, np.array([0]), np.array([0]), np.ones((1, 1)))
        for j in range(n - 1):
            for i in range(2):
                r = 1 + 2 * j + i
                banded_put(ab, up, np.full(2, r), 2 * j + np.arange(2), left[:, j, i, :])
                banded_put(ab, up, np.full(2, r), 2 * j + 2 + np.arange(2), right[:, j, i, :])
        banded_put(ab, up, np.array([m - 1]), np.array([m - 2]), np.ones((1, 1)))
        return ab

    z0 = np.stack([guess(x[0]), np.zeros(n)], axis=-1).reshape(1, -1)
    z, norm = damped_newton_banded(
        residual,
        banded,
        z0,
        (2, 2),
        feasible=lambda z: np.ones(1, dtype=bool),
        tol=1e-12,
        maxit=30,
    )
    return x[0], z.reshape(n, 2), norm[0]


def test_linear_bvp_collocation_is_second_order():
    # y'' = y, y(0) = 0, y(1) = 1:  y = sinh(x) / sinh(1)
    errs = []
    for n in (11, 21, 41):
        x, Y, norm = _bvp(n, lambda y: y, np.ones_like, 0.0, 1.0, lambda x: x)
        assert norm < 1e-12
        errs.append(np.max(np.abs(Y[:, 0] - np.sinh(x) / math.sinh(1.0))))
    assert all(3.8 < errs[i] / errs[i + 1] < 4.2 for i in range(2)), errs


def test_nonlinear_bvp_newton_converges_to_closed_form():
    # y'' = 1.5 y^2, y(0) = 4, y(1) = 1:  y = 4 / (1 + x)^2
    x, Y, norm = _bvp(
        201, lambda y: 1.5 * y**2, lambda y: 3.0 * y, 4.0, 1.0, lambda x: 4.0 - 3.0 * x
    )
    assert norm < 1e-12
    np.testing.assert_allclose(Y[:, 0], 4.0 / (1.0 + x) ** 2, rtol=2e-4)
    np.testing.assert_allclose(Y[:, 1], -8.0 / (1.0 + x) ** 3, rtol=2e-3)


# ----------------------------------------------------------------------------------- continuation
def test_continuation_stops_at_a_fold_to_the_requested_resolution():
    # x^2 = 2 - p has real solutions only for p <= 2: the branch folds at p = 2
    def solve(p, prev, n):
        return math.sqrt(2.0 - p) if p <= 2.0 else None

    params, _, limited = geometric_continuation(
        solve, 1e-3, math.sqrt(2 - 1e-3), 100.0, done=lambda s: False
    )
    assert limited
    assert 2.0 * (1 - 2e-5) <= params[-1] <= 2.0
    assert all(b > a for a, b in pairwise(params))
    assert max(b / a for a, b in pairwise(params)) <= 1.25 + 1e-12


def test_continuation_reaches_the_end_or_stops_when_done():
    params, sols, limited = geometric_continuation(
        lambda p, s, n: p, 1.0, 1.0, 10.0, done=lambda s: False
    )
    assert not limited and params[-1] == 10.0 and sols == params
    params, _, limited = geometric_continuation(
        lambda p, s, n: p, 1.0, 1.0, 10.0, done=lambda s: s > 3.0
    )
    assert not limited and 3.0 < params[-1] <= 3.0 * 1.25
