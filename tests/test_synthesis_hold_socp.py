"""The gravity-hold SOCP handed to Clarabel directly against its cvxpy statement.

Two kinds of check. *Identity* (tied to the installed cvxpy, 1.9): the conic data equal, bit for
bit, what cvxpy builds for the same Parameter values, and the statuses and forces of whole solve
sequences are equal (``np.array_equal``) — so the exact tests, and every golden, cannot move.
*Agreement* (holds for any cvxpy version): the two agree within the solver's tolerance, and the
direct solutions satisfy the program's constraints.
"""

from __future__ import annotations

import os

os.environ.setdefault("MPLBACKEND", "Agg")

from dataclasses import replace

import numpy as np
import pytest
from conic_reference import assert_data_equal, bits
from test_synthesis_exact import _six

import iabcli.synthesis.exact as exact
from iabcli.synthesis import site_tables
from iabcli.synthesis.hold_socp import CvxpyHoldProblem, HoldProblem

MODELS = {1: "frictionless", 3: "point-with-friction", 4: "soft-finger"}


def _instance(rng, k, mc, feasible=True, flat=False):
    """Hold data of ``k`` random contacts: a known feasible force (or a random gravity)."""
    ni = 2 if mc > 1 else 0
    g = rng.normal(size=(6, k * mc))
    lo = rng.uniform(0.0, 2.0, k)
    hi = lo + rng.uniform(0.0, 3.0, k)
    if flat:  # hi == lo: the normal forces are fixed (span floor 1e-6 in the scaling)
        hi[: max(1, k // 2)] = lo[: max(1, k // 2)]
    f = np.zeros((k, mc))
    f[:, ni] = rng.uniform(lo, hi)
    mu = rng.uniform(0.3, 0.7, k)
    gamma = rng.uniform(0.0, 0.02, k)
    if mc > 1:
        f[:, :2] = rng.normal(size=(k, 2)) * (0.3 * mu * f[:, ni])[:, None]
    if mc == 4:
        f[:, 3] = rng.uniform(-0.5, 0.5, k) * gamma * f[:, ni]
    wg = -(g @ f.reshape(-1)) if feasible else 100.0 * rng.normal(size=6)
    centre = rng.uniform(lo, hi)
    return g, wg, lo, hi, centre, mu, gamma, float(rng.uniform(10.0, 60.0))


def _objective(f, args, ni):
    _, _, lo, hi, centre, _, _, weight = args
    inv_span = 1.0 / np.maximum(hi - lo, 1e-6)
    main = np.sum((inv_span * f[:, ni] - centre * inv_span) ** 2)
    return main + 1e-2 / weight**2 * np.sum(f[:, :2] ** 2) if ni else main


def _same(a, b) -> bool:
    (s1, f1), (s2, f2) = a, b
    if s1 != s2 or (f1 is None) != (f2 is None):
        return False
    return f1 is None or (np.array_equal(bits(f1), bits(f2)) and f1.shape == f2.shape)


@pytest.mark.parametrize("mc", [1, 3, 4])
def test_conic_data_are_cvxpys_bit_for_bit(mc):
    rng = np.random.default_rng(10 + mc)
    for k in (1, 2, 3, 5, 8, 12):
        mine, ref = HoldProblem(k, MODELS[mc]), CvxpyHoldProblem(k, MODELS[mc])
        for trial in range(3):
            args = _instance(rng, k, mc, feasible=trial != 1, flat=trial == 2)
            if trial == 2:
                args[1][0] = 0.0  # a zero parameter keeps its stored entry (fixed pattern)
            ref.set_values(*args)
            assert_data_equal(ref.problem, mine.program, mine.parameter_vector(*args))


@pytest.mark.parametrize("mc", [1, 3, 4])
def test_solve_sequences_equal_cvxpys_bit_for_bit(mc):
    # one problem object each, solved in turn: the solver re-use (first-solve equilibration)
    # must match too
    rng = np.random.default_rng(20 + mc)
    statuses = set()
    for k in (1, 3, 6, 12):
        mine, ref = HoldProblem(k, MODELS[mc]), CvxpyHoldProblem(k, MODELS[mc])
        for trial in range(6):
            args = _instance(rng, k, mc, feasible=trial % 3 != 1, flat=trial % 3 == 2)
            a, b = ref.solve(*args), mine.solve(*args)
            assert _same(a, b), (k, trial, a[0], b[0])
            statuses.add(a[0])
    assert {"optimal", "infeasible"} <= statuses


@pytest.mark.parametrize("mc", [1, 3, 4])
def test_solutions_agree_within_tolerance_and_satisfy_the_program(mc):
    rng = np.random.default_rng(30 + mc)
    ni = 2 if mc > 1 else 0
    for k in (2, 4, 7):
        mine, ref = HoldProblem(k, MODELS[mc]), CvxpyHoldProblem(k, MODELS[mc])
        for trial in range(4):
            args = _instance(rng, k, mc, feasible=trial != 3, flat=trial == 2)
            (s1, f1), (s2, f2) = ref.solve(*args), mine.solve(*args)
            ok = ("optimal", "optimal_inaccurate")
            assert (s1 in ok) == (s2 in ok)
            if trial == 3:  # a random gravity wrench with bounded forces: no hold
                assert s2 == "infeasible"
            if f2 is None:
                continue
            g, wg, lo, hi, _, mu, gamma, _ = args
            # the normal forces and the optimum are determined; the tangential forces only
            # weakly (their weight is ~1e-5) and the torsion not at all, so they are checked
            # against the constraints alone
            scale = 1.0 + np.abs(f1).max()
            np.testing.assert_allclose(f2[:, ni], f1[:, ni], atol=1e-5 * scale)
            np.testing.assert_allclose(
                _objective(f2, args, ni), _objective(f1, args, ni), rtol=1e-6, atol=1e-7
            )
            tol = 1e-6 * scale
            assert np.linalg.norm(g @ f2.reshape(-1) + wg) <= 1e-5 * (1 + np.abs(wg).max())
            assert np.all(f2[:, ni] >= lo - tol) and np.all(f2[:, ni] <= np.maximum(hi, lo) + tol)
            if mc > 1:
                assert np.all(np.linalg.norm(f2[:, :2], axis=1) <= mu * f2[:, ni] + tol)
            if mc == 4:
                assert np.all(np.abs(f2[:, 3]) <= gamma * f2[:, ni] + tol)


@pytest.mark.parametrize("mc", [1, 3, 4])
def test_the_calls_hold_exact_makes_give_cvxpys_results(mc, monkeypatch):
    """Record every solve of the exact hold test and the peak-pressure bisection on the head
    layout (each contact model), then replay the sequence on the cvxpy statement."""
    prob = _six()
    prob = replace(prob, sites=replace(prob.sites, contact_model=MODELS[mc]))
    t = site_tables(prob)
    calls = []

    class Recording(HoldProblem):
        def solve(self, *args):
            out = super().solve(*args)
            calls.append((self.k, args, out))
            return out

    monkeypatch.setattr(exact, "HoldProblem", Recording)
    monkeypatch.setattr(exact, "_LOCAL", type(exact._LOCAL)())  # fresh problems
    for sub in (np.arange(6), np.array([0, 1, 2, 3]), np.array([0, 2, 4])):
        if exact.hold_exact(prob, t, sub).feasible:
            exact.peak_pressure(prob, t, sub, t.p_min_pa)
    statuses = [out[0] for _, _, out in calls]
    assert len(calls) >= 3 and "infeasible" in statuses
    if mc > 1:  # the head is held with friction: the bisection solves many caps
        assert len(calls) > 20 and "optimal" in statuses
    refs: dict[int, CvxpyHoldProblem] = {}
    for k, args, out in calls:
        ref = refs.setdefault(k, CvxpyHoldProblem(k, MODELS[mc]))
        assert _same(ref.solve(*args), out)


def test_refuses_what_cvxpy_refuses():
    rng = np.random.default_rng(5)
    g, wg, lo, hi, centre, mu, gamma, w = _instance(rng, 3, 4)
    hp, ref = HoldProblem(3, "soft-finger"), CvxpyHoldProblem(3, "soft-finger")
    for bad in (
        (g, wg, lo, hi, centre, -mu, gamma, w),  # negative friction coefficient
        (g, wg, lo, hi, centre, mu, gamma - 1.0, w),
        (g, np.full(6, np.nan), lo, hi, centre, mu, gamma, w),
        (g[:, :6], wg, lo, hi, centre, mu, gamma, w),  # wrong shape
        (g, wg, lo, hi, centre, np.full(3, np.inf), gamma, w),  # an infinity in A
    ):
        with pytest.raises(ValueError):
            ref.solve(*bad)
        with pytest.raises(ValueError):
            hp.solve(*bad)


def test_an_infinite_bound_is_accepted_as_by_cvxpy():
    # infinities are allowed in b (hi = inf: no upper bound, the span's scaling 1/inf = 0)
    rng = np.random.default_rng(6)
    for mc in (1, 3, 4):
        args = list(_instance(rng, 3, mc))
        args[3] = args[3].copy()
        args[3][1] = np.inf
        mine, ref = HoldProblem(3, MODELS[mc]), CvxpyHoldProblem(3, MODELS[mc])
        out = mine.solve(*args)
        assert _same(ref.solve(*args), out) and out[0] == "optimal"
