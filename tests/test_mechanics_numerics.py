"""Generic numerics of the membrane solvers, against closed forms."""

from __future__ import annotations

import math
from itertools import pairwise

import numpy as np
import pytest

from iabcli.mechanics.numerics import (
    damped_newton_banded,
    geometric_continuation,
    illinois,
    illinois_candidate,
    illinois_update,
    lapack_band_blocks,
    lapack_band_index,
    lapack_band_matrix,
    lapack_band_zeros,
    rk4_march,
    rk4_step,
    solve_banded_lapack,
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


def test_stacked_rk4_step_is_the_per_component_formula_bit_for_bit():
    # the stages formed on the components stacked as rows: the textbook per-component updates'
    # numbers (a coupled nonlinear pair, per-member steps)
    def f(x, y):
        return (np.sin(x * y[1]) - y[0] ** 2, y[0] * np.exp(-x) + 0.3 * y[1])

    rng = np.random.default_rng(5)
    x, h = rng.uniform(0.0, 2.0, 9), rng.uniform(0.01, 0.3, 9)
    y = tuple(rng.uniform(-1.0, 1.0, (2, 9)))
    k1 = f(x, y)
    k2 = f(x + 0.5 * h, tuple(a + 0.5 * h * k for a, k in zip(y, k1, strict=True)))
    k3 = f(x + 0.5 * h, tuple(a + 0.5 * h * k for a, k in zip(y, k2, strict=True)))
    k4 = f(x + h, tuple(a + h * k for a, k in zip(y, k3, strict=True)))
    want = [
        a + h / 6.0 * (b1 + 2 * b2 + 2 * b3 + b4)
        for a, b1, b2, b3, b4 in zip(y, k1, k2, k3, k4, strict=True)
    ]
    got = rk4_step(f, x, h, y)
    assert len(got) == 2 and all(np.array_equal(g, w) for g, w in zip(got, want, strict=True))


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
    with pytest.raises(ValueError, match="2 dead values for 1 state components"):
        rk4_march(
            _exp_rhs(1.0), (np.ones(3),), x0, span, np.linspace(0, 1, 3), np.ones(3, dtype=bool),
            healthy=lambda y: y[0] < 3.0, dead=(-1.0, None),
        )  # fmt: skip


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
def _scipy_put(ab, upper, rows, cols, vals):
    """Add ``vals`` (``(B, k)``) at entries ``(rows, cols)`` of ``scipy.linalg.solve_banded``
    storage ``ab`` (main diagonal in row ``upper``): the layout the LAPACK storage is checked
    against."""
    ab[:, upper + rows - cols, cols] += vals


def _lapack_from_entries(batch, m, bands, index, vals):
    # LAPACK storage filled as the membrane solver fills it: zeros, entries stored as 0 + v
    flat = lapack_band_zeros(batch, m, bands)
    flat[:, index] = vals + 0.0
    return lapack_band_matrix(flat, m, bands)


def _bvp_index(n):
    # the pole row, the intervals' left then right 2 x 2 blocks (row 1 + 2 j + i, columns 2 j + k
    # and 2 j + 2 + k), the last row
    m = 2 * n
    j, i, k = np.meshgrid(np.arange(n - 1), np.arange(2), np.arange(2), indexing="ij")
    rows = np.concatenate([[0], (1 + 2 * j + i).ravel(), (1 + 2 * j + i).ravel(), [m - 1]])
    cols = np.concatenate([[0], (2 * j + k).ravel(), (2 * j + 2 + k).ravel(), [m - 2]])
    return lapack_band_index(m, (2, 2), rows, cols)


def _bvp(n, rhs, jac, bc_left, bc_right, guess):
    """Trapezoidal collocation of (y, v)' = (v, rhs(y)) with y(0), y(1) fixed, by banded Newton."""
    x = np.linspace(0.0, 1.0, n)[None, :]
    m = 2 * n

    index = _bvp_index(n)

    def residual(z, rows):
        Y = z.reshape(-1, n, 2)
        f = np.stack([Y[..., 1], rhs(Y[..., 0])], axis=-1)
        d = trapezoid_defects(Y, f, np.broadcast_to(x, (Y.shape[0], n)))
        R = np.concatenate(
            [Y[:, 0, :1] - bc_left, d.reshape(Y.shape[0], -1), Y[:, -1, :1] - bc_right], axis=1
        )
        return R, (Y[..., 0],)

    def banded(z, rows, state):
        (y,) = state
        J = np.zeros((y.shape[0], n, 2, 2))
        J[..., 0, 1] = 1.0
        J[..., 1, 0] = jac(y)
        left, right = trapezoid_blocks(np.diff(x, axis=1), J)
        b = y.shape[0]
        one = np.ones((b, 1))
        vals = np.concatenate([one, left.reshape(b, -1), right.reshape(b, -1), one], axis=1)
        return _lapack_from_entries(b, m, (2, 2), index, vals)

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


# ----------------------------------------------------------------------------------- banded solves
def _random_banded(rng, m, bands, scale=None):
    """A diagonally dominant banded matrix in scipy's solve_banded storage (zeros off the band)."""
    lo, up = bands
    ab = rng.normal(size=(lo + up + 1, m))
    ab[up] += 4.0 * np.sign(ab[up]) + 0.0
    for r in range(up):  # entries above the matrix's first row / below its last are unused
        ab[r, : up - r] = 0.0
    for r in range(up + 1, lo + up + 1):
        ab[r, m - (r - up) :] = 0.0
    if scale is not None:  # rows scaled: a[i, j] *= scale[i]
        i = np.arange(m)[None, :] + np.arange(lo + up + 1)[:, None] - up
        ab *= scale[np.clip(i, 0, m - 1)]
    return ab


def _lapack_of(ab, bands):
    lo, _up = bands
    out = np.zeros((ab.shape[0] + lo, ab.shape[1]), order="F")
    out[lo:] = ab
    return out


def _outcome(fn):
    try:
        return fn()
    except np.linalg.LinAlgError as exc:
        return ("LinAlgError", str(exc))
    except ValueError as exc:
        return ("ValueError", type(exc).__name__)


def _same(a, b):
    if isinstance(a, tuple) or isinstance(b, tuple):
        return a == b
    return a.shape == b.shape and np.array_equal(a.view(np.uint64), b.view(np.uint64))


@pytest.mark.parametrize("bands", [(5, 5), (2, 1), (0, 3), (3, 0)])
def test_direct_lapack_banded_solve_is_solve_banded_bit_for_bit(bands):
    from scipy.linalg import solve_banded

    rng = np.random.default_rng(11)
    cases = [
        _random_banded(rng, 60, bands),
        # rows scaled over 24 decades: badly conditioned, still pivots the same way
        _random_banded(rng, 60, bands, 10.0 ** np.linspace(-12, 12, 60)),
        # a near-singular matrix (one tiny diagonal entry, no dominance)
        _random_banded(rng, 30, bands) * np.where(np.arange(30) == 7, 1e-14, 1.0),
    ]
    for ab in cases:
        b = rng.normal(size=ab.shape[1])
        b0 = b.copy()
        ref = solve_banded(bands, ab, b, check_finite=False)
        got = solve_banded_lapack(bands, _lapack_of(ab, bands), b)
        assert _same(got, ref)
        assert np.array_equal(b, b0)  # the right-hand side is not overwritten


def test_direct_lapack_banded_solve_errors_and_special_cases_match_solve_banded():
    from scipy.linalg import solve_banded

    rng = np.random.default_rng(5)
    bands = (5, 5)
    sing = _random_banded(rng, 40, bands)
    sing[:, 12] = 0.0  # a zero column: exactly singular
    nan = _random_banded(rng, 40, bands)
    nan[5, 3] = np.nan
    inf = _random_banded(rng, 40, bands)
    inf[5, 20] = np.inf
    b = rng.normal(size=40)
    for ab in (sing, nan, inf):
        ref = _outcome(lambda ab=ab: solve_banded(bands, ab, b, check_finite=False))
        got = _outcome(lambda ab=ab: solve_banded_lapack(bands, _lapack_of(ab, bands), b))
        assert isinstance(ref, tuple) == isinstance(got, tuple)
        if isinstance(ref, tuple):
            assert got == ref == ("LinAlgError", "singular matrix")
        else:
            assert got.shape == ref.shape and np.array_equal(got, ref, equal_nan=True)
    # the cases solve_banded answers with other routines are handed to it
    for bb, ab in (((1, 1), _random_banded(rng, 25, (1, 1))), ((2, 2), rng.normal(size=(5, 1)))):
        rhs = rng.normal(size=ab.shape[1])
        assert _same(
            solve_banded_lapack(bb, _lapack_of(ab, bb), rhs),
            solve_banded(bb, ab, rhs, check_finite=False),
        )
    # shapes that do not fit
    with pytest.raises(ValueError, match="does not fit"):
        solve_banded_lapack(bands, np.zeros((15, 40)), b)
    with pytest.raises(ValueError, match="does not fit"):
        solve_banded_lapack(bands, np.zeros((16, 40)), b[:39])


def test_lapack_band_storage_is_solve_banded_storage_shifted_by_the_lower_bandwidth():
    rng = np.random.default_rng(2)
    m, bands = 12, (2, 3)
    rows, cols = np.nonzero(np.abs(np.subtract.outer(np.arange(m), np.arange(m))) <= 2)
    keep = (cols - rows <= 3) & (rows - cols <= 2)
    rows, cols = rows[keep], cols[keep]
    vals = rng.normal(size=(3, rows.size))
    vals[0, 4] = -0.0
    ab = np.zeros((3, 6, m))
    _scipy_put(ab, 3, rows, cols, vals)
    got = _lapack_from_entries(3, m, bands, lapack_band_index(m, bands, rows, cols), vals)
    assert got.shape == (3, 8, m) and np.all(got[:, :2] == 0.0)
    assert np.array_equal(got[:, 2:].view(np.uint64), ab.view(np.uint64))  # also 0 + (-0)
    assert all(got[i].flags.f_contiguous for i in range(3))
    with pytest.raises(ValueError, match="outside the band"):
        lapack_band_index(m, bands, np.array([5]), np.array([9]))
    with pytest.raises(ValueError, match="outside the band"):
        lapack_band_index(m, bands, np.array([12]), np.array([12]))


@pytest.mark.parametrize(("n", "d", "row0", "col0"), [(1, 2, 1, 0), (5, 2, 1, 2), (7, 3, 12, 10)])
def test_band_block_views_are_the_per_entry_positions(n, d, row0, col0):
    # each view element is the storage position lapack_band_index gives its matrix entry, and
    # trapezoid_blocks written through the views store what adding into zeros stores
    m, bands = 40, (5, 5)
    flat = lapack_band_zeros(2, m, bands)
    flat[:] = np.arange(flat.size, dtype=float).reshape(flat.shape) % flat.shape[1]
    view = lapack_band_blocks(flat, m, bands, row0, col0, n, d)
    j, i, k = np.meshgrid(np.arange(n), np.arange(d), np.arange(d), indexing="ij")
    want = lapack_band_index(m, bands, (row0 + d * j + i).ravel(), (col0 + d * j + k).ravel())
    assert view.shape == (2, n, d, d)
    assert np.array_equal(view[1].ravel(), want.astype(float))
    rng = np.random.default_rng(8)
    J = rng.normal(size=(2, n + 1, d, d))
    J[0, 0, 0, 1] = 0.0  # -0 - h/2 * 0 = -0: stored as +0
    h = rng.uniform(0.1, 0.2, (2, n))
    left, right = trapezoid_blocks(h, J)
    assert np.signbit(left[0, 0, 0, 1])  # the -0 the storage must not keep
    rows, cols = (row0 + d * j + i).ravel(), (col0 + d * j + k).ravel()
    for which in range(2):
        flat = lapack_band_zeros(2, m, bands)
        spare = np.empty((2, n, d, d))
        views = lapack_band_blocks(flat, m, bands, row0, col0, n, d)
        trapezoid_blocks(h, J, out=(views, spare) if which == 0 else (spare, views))
        ab = np.zeros((2, 11, m))
        _scipy_put(ab, 5, rows, cols, (left, right)[which].reshape(2, -1))
        got = lapack_band_matrix(flat, m, bands)
        assert np.array_equal(got[:, 5:].view(np.uint64), ab.view(np.uint64))
        assert np.all(got[:, :5] == 0.0)
    with pytest.raises(ValueError, match="outside"):
        lapack_band_blocks(flat, m, bands, 0, 8, 2, 3)  # beyond the upper band
    with pytest.raises(ValueError, match="outside"):
        lapack_band_blocks(flat, m, bands, 30, 30, 4, 3)  # beyond the last row


# ----------------------------------------------------------------------------------- Newton
class _Arctan:
    """A batch of banded systems ``s atan(z_i) + a (z_{i-1} + z_{i+1}) + a/2 z_{i-2} - 0.3 a
    z_{i+2} - c_i = 0`` (per-member ``s``, ``a``, ``c``): full Newton steps overshoot from far,
    so the line search halves; a member with ``s = a = 0`` has a singular Jacobian."""

    bands = (2, 2)

    def __init__(self):
        rng = np.random.default_rng(3)
        b, m = 7, 40
        self.m = m
        self.s = np.array([1.0, 1.0, 0.0, 1.0, 1.0, 2.0, 1.0])[:, None]
        self.a = rng.uniform(0.02, 0.08, (b, 1))
        self.a[2] = 0.0
        self.c = rng.uniform(-0.8, 0.8, (b, m))
        self.z0 = rng.uniform(-1.0, 1.0, (b, m)) * np.array([1, 1, 0, 3, 1, 1, 8])[:, None]
        self.c[1] = 0.0
        self.rows_evaluated = 0
        self.c[1] = self.residual(self.z0[1:2], np.array([1]))[0][0]  # member 1 starts solved
        self.rows_evaluated = 0

    def residual(self, z, rows):
        self.rows_evaluated += rows.size
        a, s = self.a[rows], self.s[rows]
        R = s * np.arctan(z)
        R[:, 1:] += a * z[:, :-1]
        R[:, 2:] += 0.5 * a * z[:, :-2]
        R[:, :-1] += a * z[:, 1:]
        R[:, :-2] -= 0.3 * a * z[:, 2:]
        return R - self.c[rows], (1.0 / (1.0 + z * z),)

    def entries(self, rows, state):
        (d,) = state
        a, s = self.a[rows], self.s[rows]
        m, k = self.m, rows.size
        i = np.arange(m)
        r = np.concatenate([i, i[1:], i[2:], i[:-1], i[:-2]])
        c = np.concatenate([i, i[:-1], i[:-2], i[1:], i[2:]])
        ones = np.ones((k, m))
        vals = np.concatenate(
            [
                s * d,
                (a * ones)[:, 1:],
                (0.5 * a * ones)[:, 2:],
                (a * ones)[:, 1:],
                -(0.3 * a * ones)[:, 2:],
            ],
            axis=1,
        )
        return r, c, vals

    def feasible(self, z):
        return np.all(z > -30.0, axis=1)


def _reference_newton(p, z, tol, maxit, halvings=12):
    """The whole-batch damped Newton loop (every member evaluated at every trial, the residual
    recomputed after each step, scipy's solve_banded): the reference the row-wise loop must equal."""
    from scipy.linalg import solve_banded

    rows = np.arange(z.shape[0])
    lo, up = p.bands
    z = z.copy()
    R, st = p.residual(z, rows)
    norm = np.max(np.abs(R), axis=1)
    conv = norm < tol
    for _ in range(maxit):
        if np.all(conv):
            break
        r, c, vals = p.entries(rows, st)
        ab = np.zeros((z.shape[0], lo + up + 1, p.m))
        _scipy_put(ab, up, r, c, vals)
        step = np.zeros_like(R)
        for i in np.nonzero(~conv)[0]:
            try:
                step[i] = solve_banded(p.bands, ab[i], R[i], check_finite=False)
            except (np.linalg.LinAlgError, ValueError):
                step[i] = np.nan
        step = np.where(np.isfinite(step), step, 0.0)
        t = np.where(conv, 0.0, 1.0)
        for _ls in range(halvings):
            zt = z - t[:, None] * step
            with np.errstate(all="ignore"):
                Rn, _ = p.residual(zt, rows)
            nn = np.max(np.abs(Rn), axis=1)
            ok = np.isfinite(nn) & (nn < norm) & p.feasible(zt)
            ok |= conv
            if np.all(ok):
                break
            t = np.where(ok, t, 0.5 * t)
        accept = ok & ~conv
        z = np.where(accept[:, None], zt, z)
        R, st = p.residual(z, rows)
        norm = np.max(np.abs(R), axis=1)
        conv = norm < tol
        if not np.any(accept):
            break
    return z, norm


@pytest.mark.parametrize("maxit", [3, 40])
def test_row_wise_newton_equals_the_whole_batch_loop_bit_for_bit(maxit):
    # members: ordinary, solved from the start, singular (retired at once), far starts
    # (halvings, then stalls); the row-wise loop evaluates fewer rows and gives the same bits
    p_ref, p_new = _Arctan(), _Arctan()
    z_ref, n_ref = _reference_newton(p_ref, p_ref.z0, 1e-12, maxit)

    def jacobian(z, rows, state):
        r, c, vals = p_new.entries(rows, state)
        return _lapack_from_entries(
            rows.size, p_new.m, p_new.bands, lapack_band_index(p_new.m, p_new.bands, r, c), vals
        )

    z_new, n_new = damped_newton_banded(
        p_new.residual,
        jacobian,
        p_new.z0,
        p_new.bands,
        feasible=p_new.feasible,
        tol=1e-12,
        maxit=maxit,
    )
    assert np.array_equal(z_new.view(np.uint64), z_ref.view(np.uint64))
    assert np.array_equal(n_new.view(np.uint64), n_ref.view(np.uint64))
    if maxit == 40:
        conv = n_ref < 1e-12
        # solved from the start, singular, four solved; the two far starts stall (the line
        # search fails: they are retired, as the whole-batch loop would repeat the same step)
        assert conv[1] and not conv[2] and np.sum(conv) == 4 and not (conv[3] or conv[6])
        assert np.array_equal(z_new[2], p_new.z0[2])  # a singular member never moves
    assert p_new.rows_evaluated < p_ref.rows_evaluated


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
