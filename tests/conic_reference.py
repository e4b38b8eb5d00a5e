"""Shared checks of the direct Clarabel programs (iabcli/grasp/conic.py) against cvxpy: the conic
data of a cvxpy problem, bit for bit, as cvxpy's CLARABEL interface hands them over."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp


def bits(a) -> np.ndarray:
    """The IEEE bit patterns of ``a`` (so ``-0.0`` and ``0.0`` differ)."""
    return np.ascontiguousarray(a, dtype=float).view(np.uint64)


def assert_data_equal(problem, program, values) -> None:
    """``program`` gathers from ``values`` exactly the data cvxpy builds for ``problem`` (its
    Parameters set to the same values): ``P`` (upper triangle, as the interface passes it),
    ``q``, ``A``, ``b`` and the cones."""
    data, _, _ = problem.get_problem_data("CLARABEL")
    n = data["c"].size
    p_ref = sp.triu(data["P"] if "P" in data else sp.csc_array((n, n))).tocsc()
    p, q, a, b = program.matrices(np.asarray(values, dtype=float))
    for m_ref, m in ((p_ref, p), (data["A"], a)):
        assert m.shape == m_ref.shape
        assert np.array_equal(m.indptr, m_ref.indptr)
        assert np.array_equal(m.indices, m_ref.indices)
        assert np.array_equal(bits(m.data), bits(m_ref.data))
    assert np.array_equal(bits(b), bits(data["b"]))
    assert np.array_equal(bits(q), bits(data["c"]))
    dims = data["dims"]
    assert program.dims == (dims.zero, dims.nonneg, tuple(dims.soc))
