"""Direct Clarabel programs: hand-solved problems, cvxpy's status names, the gathered data, the
parameter-vector layout."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from iabcli.grasp.conic import (
    ONE,
    SOLUTION_PRESENT,
    STATUS_MAP,
    ZERO,
    ConicProgram,
    Entries,
    Layout,
    check_values,
)


def _projection(c: float):
    """min ‖x − (c, 0)‖² over the cone ‖x₁‖ ≤ x₀ written as  min xᵀx − 2c x₀  with the SOC
    ``(x₀, x₁)`` and the bound ``x₀ ≤ 1`` (parameter slot 2 holds c, slot 3 the bound)."""
    a = Entries.of([(0, 0, ONE, -1.0), (1, 0, ONE, 1.0), (2, 1, ONE, 1.0)])
    p = Entries.of([(0, 0, ONE, 2.0), (1, 1, ONE, 2.0)])
    return ConicProgram(2, a, [(0, 3, 1.0)], p, 0, 1, [2], q=[(0, 2, -2.0)])


def test_projection_onto_a_cone_with_a_bound_is_the_hand_solution():
    prog = _projection(0.0)
    for c, x0 in ((0.4, 0.4), (2.5, 1.0), (-1.0, 0.0)):  # inside, clipped by the bound, apex
        status, x = prog.solve([1.0, 0.0, c, 1.0])
        assert status == "optimal"
        np.testing.assert_allclose(x, [x0, 0.0], atol=1e-7)


def test_an_infeasible_program_has_cvxpys_status_and_no_solution():
    # x₀ = 1 and x₀ ≤ values[2] = 0.5
    a = Entries.of([(0, 0, ONE, -1.0), (1, 0, ONE, -1.0)])
    prog = ConicProgram(
        1, a, [(0, ONE, 1.0), (1, 2, 1.0)], Entries.of([(0, 0, ONE, 2.0)]), 1, 1, []
    )
    assert prog.solve([1.0, 0.0, 0.5]) == ("infeasible", None)
    status, x = prog.solve([1.0, 0.0, 2.0])  # the same solver, updated
    assert status == "optimal" and x is not None
    np.testing.assert_allclose(x, [1.0], atol=1e-8)


def test_the_solver_is_built_once_and_updated_after():
    prog = _projection(0.0)
    prog.solve([1.0, 0.0, 0.4, 1.0])
    first = prog._solver
    prog.solve([1.0, 0.0, 2.0, 1.0])
    assert prog._solver is first


def test_status_names_are_cvxpys():
    from cvxpy import settings as s
    from cvxpy.reductions.solvers.conic_solvers.clarabel_conif import CLARABEL

    assert dict(CLARABEL.STATUS_MAP) == STATUS_MAP
    assert set(SOLUTION_PRESENT) == set(s.SOLUTION_PRESENT)


def test_data_are_a_sparse_product_of_the_parameter_vector_bit_for_bit():
    # the reference: the (entries × slots) matrix times the values, as cvxpy's tensor product;
    # zeros keep their stored entry, the signs of zeros agree
    rng = np.random.default_rng(3)
    trip = [(r, c, int(rng.integers(0, 6)), float(rng.choice([-1.0, 1.0])))
            for r in range(4) for c in range(3) if (r + c) % 2 == 0]  # fmt: skip
    a = Entries.of(trip)
    prog = ConicProgram(3, a, [(1, 4, -1.0)], Entries.of([(0, 0, 5, 2.0)]), 2, 2, [])
    values = np.array([1.0, 0.0, -0.0, 0.0, 2.5, -3.0])
    p, q, am, b = prog.matrices(values)
    order = np.lexsort((a.rows, a.cols))
    tensor = sp.csr_array(
        (a.coef[order], (np.arange(order.size), a.src[order])), shape=(order.size, 6)
    )
    ref = -(tensor @ values)
    assert np.array_equal(am.data.view(np.uint64), ref.view(np.uint64))
    assert np.array_equal(am.indices, a.rows[order])  # every triplet stored, zeros too
    assert np.array_equal(np.diff(am.indptr), np.bincount(a.cols, minlength=3))
    assert am.nnz == len(trip) and am.has_canonical_format
    assert b.tolist() == [0.0, -2.5, 0.0, 0.0] and np.array_equal(q, np.zeros(3))
    assert p.toarray()[0, 0] == -6.0 and p.nnz == 1


def test_duplicate_entries_are_refused():
    a = Entries.of([(0, 0, ONE, 1.0), (0, 0, ZERO, 1.0)])
    with pytest.raises(ValueError, match="duplicate"):
        ConicProgram(1, a, [], Entries.of([(0, 0, ONE, 2.0)]), 1, 0, [])


def test_values_cvxpy_refuses_are_refused():
    check_values(np.array([1.0, 0.0, -2.0, -1e-11]), slice(3, 4))  # within cvxpy's tolerance
    for bad in ([1.0, 0.0, np.nan, 1.0], [1.0, 0.0, 1.0, -1e-9]):
        with pytest.raises(ValueError):
            check_values(np.array(bad), slice(3, 4))


def test_a_layout_places_values_column_major_after_one_and_zero():
    lay = Layout({"c": (2,), "g": (2, 3), "w": ()}, nonneg=("w",), constant=("c",))
    assert [lay.slots[n] for n in ("c", "g", "w")] == [slice(2, 4), slice(4, 10), slice(10, 11)]
    assert lay.slot("g", 1) == 5 and lay.size == 11
    lay.set_constant("c", [-7.0, np.nan])  # constants are not Parameters: not checked
    g = np.arange(6.0).reshape(2, 3)
    v = lay.vector({"g": g, "w": 0.5})
    assert v[:3].tolist() == [1.0, 0.0, -7.0] and np.isnan(v[3])
    assert v[4:10].tolist() == [0.0, 3.0, 1.0, 4.0, 2.0, 5.0] and v[10] == 0.5
    assert lay.base[4:].tolist() == [0.0] * 7  # the base is not written by vector
    for bad in ({"g": g.T}, {"w": [0.5]}):  # cvxpy's shape check: no broadcasting
        with pytest.raises(ValueError, match="Invalid dimensions"):
            lay.vector(bad)
    for bad in ({"w": -1e-9}, {"g": np.full((2, 3), np.nan)}):  # sign, NaN of Parameters
        with pytest.raises(ValueError):
            lay.vector(bad)
    assert lay.vector({"g": -g, "w": -1e-11})[10] == -1e-11  # within cvxpy's tolerance


def test_a_layout_refuses_scattered_nonnegative_values_and_trailing_constants():
    with pytest.raises(ValueError, match="consecutive"):
        Layout({"a": (1,), "b": (2,), "c": (1,)}, nonneg=("a", "c"))
    with pytest.raises(ValueError, match="lead"):
        Layout({"a": (1,), "b": (2,)}, constant=("b",))


def test_data_are_validated_as_cvxpy_validates_them():
    prog = _projection(0.0)
    with pytest.raises(ValueError, match="contains NaN or Inf"):  # q = (−2c, 0) infinite
        prog.solve([1.0, 0.0, np.inf, 1.0])
    with pytest.raises(ValueError, match=r"contains NaN\. "):  # b: the bound
        prog.solve([1.0, 0.0, 0.4, np.nan])
    status, x = prog.solve([1.0, 0.0, 0.4, np.inf])  # an infinite bound is no bound
    assert status == "optimal"
    np.testing.assert_allclose(x, [0.4, 0.0], atol=1e-7)
