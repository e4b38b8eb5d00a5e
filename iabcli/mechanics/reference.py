"""Independent reference solutions of the membrane problem (used by the tests and benchmarks).

Each re-solves :mod:`.membrane`'s equations (or their small-deflection limit) by a different
method, so agreement checks the production solvers:

- :func:`shoot_free_scalar` -- adaptive shooting (``solve_ivp`` DOP853 + ``brentq``), one state;
- :func:`solve_free_bvp` -- ``scipy.integrate.solve_bvp`` with its own adaptive mesh;
- :func:`foppl_hencky_apex`, :func:`foppl_hencky_volume` -- the Föppl--Hencky small-deflection
  apex height and enclosed volume.
"""

from __future__ import annotations

import numpy as np
from scipy import integrate, optimize

from .errors import SolverError
from .membrane import _EPS, ClampedMembrane
from .numerics import FloatArray

__all__ = ["foppl_hencky_apex", "foppl_hencky_volume", "shoot_free_scalar", "solve_free_bvp"]


def shoot_free_scalar(
    membrane: ClampedMembrane, pole_stretch: float, *, rtol: float = 1e-10
) -> tuple[float, float, float]:
    """Free inflation by adaptive shooting (``solve_ivp`` DOP853 + ``brentq``), one state.

    Returns
    -------
    (pressure_pa, apex_height_m, volume_m3)
    """
    lam0 = float(pole_stretch)

    def rhs(x: float, y: FloatArray, pbar: float) -> list[float]:
        l1, l2, psi, _z, _v = y
        d = membrane.free_rhs(np.array(x), np.array(l1), np.array(l2), np.array(psi), pbar)
        return [float(t) for t in d]

    def run(pbar: float) -> tuple[float, object]:
        m1, m2, _, _, _ = membrane._derivs(np.array(lam0), np.array(lam0), np.array(_EPS))
        psi0 = pbar * lam0**2 * _EPS / float(m1 + m2)

        def curl(x: float, y: FloatArray, pbar: float) -> float:
            return float(min(y[0] - 0.05, y[1] - 0.05, 3.0 - abs(y[2])))

        curl.terminal = True  # type: ignore[attr-defined]
        sol = integrate.solve_ivp(
            rhs,
            (_EPS, 1.0),
            [lam0, lam0, psi0, 0.0, 0.0],
            method="DOP853",
            rtol=rtol,
            atol=rtol * 1e-2,
            args=(pbar,),
            events=curl,
        )
        if sol.status == 1:
            return -1.0, sol
        return float(sol.y[1, -1] - 1.0), sol

    hi = 1.0
    while run(hi)[0] > 0.0:
        hi *= 2.0
    pbar = float(optimize.brentq(lambda p: run(p)[0], 0.0, hi, xtol=1e-14, rtol=1e-13))
    _, sol = run(pbar)
    a = membrane.radius_m
    y = sol.y  # type: ignore[attr-defined]
    return pbar * membrane.pressure_scale_pa, float(y[3, -1] * a), float(y[4, -1] * a**3)


def solve_free_bvp(
    membrane: ClampedMembrane, pressure_pa: float, *, perturb: float = 0.02, tol: float = 1e-8
) -> tuple[float, float]:
    """Free inflation at a given pressure by ``scipy.integrate.solve_bvp`` (4th-order collocation
    with its own adaptive mesh), independent of the production solvers.

    Unknowns: ``(l1, l2, psi, z)`` on ``[x0, 1]``, ``x0 = 1e-3``; boundary conditions ``l1 = l2``
    and the pole series ``psi = p l1 l2 x0 / (Wm_1 + Wm_2)`` at ``x0``, ``l2 = 1`` and ``z = 0`` at
    the rim. The initial guess is the trapezoidal-collocation solution distorted by
    ``perturb`` (stretches scaled by ``1 + perturb``, slopes by ``1 - perturb``), so
    ``solve_bvp`` must find the equilibrium itself.

    Returns
    -------
    (pole_stretch, apex_height_m)
    """
    pbar = pressure_pa / membrane.pressure_scale_pa
    x0 = 1e-3
    _C, F, _out = membrane.solve_free(np.array([pbar]))
    _, _, xf = membrane._meshes(np.zeros(1))
    xs = xf[0]
    fz = membrane.free_rhs(xs, F[0, :, 0], F[0, :, 1], F[0, :, 2], pbar)[3]
    drop = np.concatenate([[0.0], np.cumsum(0.5 * np.diff(xs) * (fz[1:] + fz[:-1]))])
    x = np.concatenate([np.geomspace(x0, 0.05, 15, endpoint=False), np.linspace(0.05, 1.0, 80)])
    y = np.vstack(
        [
            np.interp(x, xs, F[0, :, 0]) * (1 + perturb),
            1.0 + (np.interp(x, xs, F[0, :, 1]) - 1.0) * (1 + perturb),
            np.interp(x, xs, F[0, :, 2]) * (1 - perturb),
            np.interp(x, xs, drop[-1] - drop) * (1 - perturb),
        ]
    )

    def fun(xx: FloatArray, yy: FloatArray) -> FloatArray:
        l1, l2, psi, _ = yy
        d = membrane.free_rhs(xx, l1, l2, psi, pbar)
        return np.vstack([d[0], d[1], d[2], -d[3]])

    def bc(ya: FloatArray, yb: FloatArray) -> FloatArray:
        m1, m2, _, _, _ = membrane._derivs(np.array(ya[0]), np.array(ya[1]), np.array(x0))
        return np.array(
            [ya[0] - ya[1], ya[2] - pbar * ya[0] * ya[1] * x0 / float(m1 + m2), yb[1] - 1.0, yb[3]]
        )

    with np.errstate(all="ignore"):
        sol = integrate.solve_bvp(fun, bc, x, y, tol=tol, max_nodes=50000)
    if not sol.success:
        raise SolverError(f"solve_bvp failed: {sol.message}")
    return float(sol.y[0, 0]), float(sol.y[3, 0] * membrane.radius_m)


def _foppl_hencky_shape(poisson: float) -> tuple[FloatArray, FloatArray]:
    """Dimensionless Föppl--Hencky deflection ``omega(x)`` on ``x`` in ``[1e-6, 1]`` (4001 nodes).

    With ``r = a x``, ``N = E h (P a/(E h))^(2/3) n(x)`` and ``w = a (P a/(E h))^(1/3) omega(x)``
    the Föppl membrane equations become::

        x d/dx[(1/x) d(x^2 n)/dx] = -(1/2) (x/(2 n))^2,    omega' = -x/(2 n)

    regular at the centre, with zero hoop strain at the rim, ``(x n)' - nu n = 0``. Solved by
    shooting on ``n(0)``; ``omega`` integrates from the rim (``omega(1) = 0``).
    """

    def rhs(x: float, y: FloatArray) -> list[float]:
        n, m = y  # m = (1/x) d(x^2 n)/dx = 2 n + x n'
        dn = (m - 2.0 * n) / x
        dm = -0.5 * (x / (2.0 * n)) ** 2 / x
        return [dn, dm]

    def run(n0: float) -> tuple[float, object]:
        x0 = 1e-6
        sol = integrate.solve_ivp(
            rhs, (x0, 1.0), [n0, 2.0 * n0], rtol=1e-12, atol=1e-14, dense_output=True
        )
        n1, m1 = sol.y[:, -1]
        # hoop strain at rim: N_theta - nu N_r = 0 with N_theta = d(x n)/dx = m - n
        return float((m1 - n1) - poisson * n1), sol

    n0 = float(optimize.brentq(lambda v: run(v)[0], 0.05, 5.0, xtol=1e-14))
    _, sol = run(n0)
    xs = np.linspace(1e-6, 1.0, 4001)
    slope = xs / (2.0 * sol.sol(xs)[0])  # type: ignore[attr-defined]
    # omega(x) = int_x^1 t / (2 n(t)) dt (trapezoid from the rim inwards)
    seg = 0.5 * np.diff(xs) * (slope[1:] + slope[:-1])
    omega = np.concatenate([np.cumsum(seg[::-1])[::-1], [0.0]])
    return xs, omega


def foppl_hencky_apex(
    pressure_pa: float,
    radius_m: float,
    thickness_m: float,
    youngs_modulus_pa: float,
    poisson: float = 0.5,
) -> float:
    """Small-deflection (Föppl–Hencky) apex deflection of a clamped circular membrane (m).

    ``w0 = omega(0) a (P a / E h)^(1/3)`` (:func:`_foppl_hencky_shape`). Independent of the
    finite-strain model; its limit as ``P -> 0`` (Hencky 1915: ``w0 = A(nu) a (P a / E h)^(1/3)``,
    ``A(0.3) = 0.662``).
    """
    _xs, omega = _foppl_hencky_shape(poisson)
    scale = (pressure_pa * radius_m / (youngs_modulus_pa * thickness_m)) ** (1.0 / 3.0)
    return float(omega[0] * radius_m * scale)


def foppl_hencky_volume(
    pressure_pa: float,
    radius_m: float,
    thickness_m: float,
    youngs_modulus_pa: float,
    poisson: float = 0.5,
) -> float:
    """Small-deflection (Föppl–Hencky) volume under a clamped circular membrane (m^3).

    ``V = 2 pi a^3 (P a / E h)^(1/3) int_0^1 omega(x) x dx`` (:func:`_foppl_hencky_shape`);
    so ``V ~ P^(1/3)`` and ``dV/dP = V / (3 P)`` in this limit.
    """
    xs, omega = _foppl_hencky_shape(poisson)
    moment = float(integrate.trapezoid(omega * xs, xs))
    scale = (pressure_pa * radius_m / (youngs_modulus_pa * thickness_m)) ** (1.0 / 3.0)
    return float(2.0 * np.pi * radius_m**3 * scale * moment)
