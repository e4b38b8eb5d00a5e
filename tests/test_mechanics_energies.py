"""Strain energies (paper eqs 1-4 and 24-25, corrected) and the bundled material library."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from iabcli.mechanics.energies import StrainEnergyError, make_energy

SETS = [
    ("neo-hookean", {"mu": 7.2e4}),
    ("mooney-rivlin", {"c10": 3.0e4, "c01": 5.0e3}),
    ("yeoh", {"c10": 3.6e4, "c20": 250.0, "c30": 23.0}),
    ("ogden", {"mu": [3.5e4, 1.0e3], "alpha": [2.8, -1.5]}),
]


def _num_grad(fun, x, eps=1e-6):
    out = []
    for i in range(3):
        d = np.zeros(3)
        d[i] = eps
        out.append((fun(*(x + d)) - fun(*(x - d))) / (2 * eps))
    return np.array(out)


@pytest.mark.parametrize("model,params", SETS)
@pytest.mark.parametrize("angle", [math.pi / 2, 0.7])
def test_partials_match_finite_differences(model, params, angle):
    e = make_energy(model, params, c4_pa=2.0e5, fibre_angle_rad=angle)
    x = np.array([1.4, 1.15, 0.8])
    (g1, g2, g3), hess = e.partials(*x)
    num = _num_grad(e.energy, x)
    assert np.allclose([g1, g2, g3], num, rtol=1e-7, atol=1e-6)
    h = np.zeros((3, 3))
    h[0, 0], h[1, 1], h[2, 2], h[0, 1], h[0, 2], h[1, 2] = hess
    h = h + np.triu(h, 1).T
    num_h = np.array(
        [_num_grad(lambda a, b, c, i=i: e.partials(a, b, c)[0][i], x) for i in range(3)]
    )
    assert np.allclose(h, num_h, rtol=1e-6, atol=1e-3)


@pytest.mark.parametrize("model,params", SETS)
def test_membrane_and_sphere_derivatives(model, params):
    e = make_energy(model, params, c4_pa=3.0e5)
    eps = 1e-6

    def wm(a, b):
        return e.energy(a, b, 1.0 / (a * b))

    for l1, l2 in [(1.3, 1.05), (2.0, 0.95), (1.01, 1.2)]:
        m1, m2, m11, m12, m22 = e.membrane_derivatives(l1, l2)
        assert m1 == pytest.approx((wm(l1 + eps, l2) - wm(l1 - eps, l2)) / (2 * eps), rel=1e-6)
        assert m2 == pytest.approx((wm(l1, l2 + eps) - wm(l1, l2 - eps)) / (2 * eps), rel=1e-6)
        d = lambda k, a, b: e.membrane_derivatives(a, b)[k]  # noqa: E731
        assert m11 == pytest.approx((d(0, l1 + eps, l2) - d(0, l1 - eps, l2)) / (2 * eps), rel=1e-5)
        assert m12 == pytest.approx(
            (d(0, l1, l2 + eps) - d(0, l1, l2 - eps)) / (2 * eps), rel=1e-5, abs=1e-3
        )
        assert m22 == pytest.approx((d(1, l1, l2 + eps) - d(1, l1, l2 - eps)) / (2 * eps), rel=1e-5)
    lam = np.array([1.05, 1.6, 3.0])

    def ws(v):
        return e.energy(v, v, v**-2)

    assert np.allclose(
        e.sphere_tension(lam), (ws(lam + eps) - ws(lam - eps)) / (2 * eps), rtol=1e-6
    )
    assert np.allclose(
        e.sphere_tension_derivative(lam),
        (e.sphere_tension(lam + eps) - e.sphere_tension(lam - eps)) / (2 * eps),
        rtol=1e-6,
    )


def _chain_rule(e, l1, l2, fibre_scale):
    """(Wm_1, Wm_2, Wm_11, Wm_12, Wm_22) by the generic chain rule through W(l1, l2, l3 = 1/(l1
    l2)) and ``partials``: the reference of the fast paths (the Ogden kernel must equal it bit
    for bit, the invariant kernel to rounding)."""
    l3 = 1.0 / (l1 * l2)
    (w1, w2, w3), (w11, w22, w33, w12, w13, w23) = e.partials(l1, l2, l3, fibre_scale)
    a1 = -l3 / l1  # d l3 / d l1
    a2 = -l3 / l2
    m1 = w1 + w3 * a1
    m2 = w2 + w3 * a2
    m11 = w11 + 2.0 * w13 * a1 + w33 * a1 * a1 + w3 * 2.0 * l3 / (l1 * l1)
    m22 = w22 + 2.0 * w23 * a2 + w33 * a2 * a2 + w3 * 2.0 * l3 / (l2 * l2)
    m12 = w12 + w13 * a2 + w23 * a1 + w33 * a1 * a2 + w3 * l3 / (l1 * l2)
    return m1, m2, m11, m12, m22


@settings(derandomize=True, max_examples=60, deadline=None)
@given(st.floats(0.6, 3.0), st.floats(0.6, 3.0), st.floats(0.0, 1.0), st.floats(0.0, math.pi))
def test_fast_membrane_path_equals_generic_chain_rule(l1, l2, w, angle):
    e = make_energy(
        "yeoh", {"c10": 3.6e4, "c20": 250.0, "c30": 23.0}, c4_pa=1e6, fibre_angle_rad=angle
    )
    e = (
        make_energy("mooney-rivlin", {"c10": 3e4, "c01": 2e3}, c4_pa=1e6, fibre_angle_rad=angle)
        if l1 > 2.5
        else e
    )
    fast = e.membrane_derivatives(np.array(l1), np.array(l2), w)
    slow = _chain_rule(e, np.array(l1), np.array(l2), w)
    scale = max(abs(float(s)) for s in slow)
    for f, s in zip(fast, slow, strict=False):
        assert abs(float(f) - float(s)) <= 1e-12 * scale


@settings(derandomize=True, max_examples=40, deadline=None)
@given(
    st.lists(st.floats(0.6, 3.0), min_size=1, max_size=6),
    st.floats(0.6, 3.0),
    st.sampled_from([0.0, 1e6]),
    st.sampled_from([0.0, 0.4, math.pi / 2]),
    st.sampled_from([1.0, 0.3]),
)
def test_ogden_membrane_path_is_the_chain_rule_bit_for_bit(l1, l2, c4, angle, w):
    # the fast Ogden path must give exactly the chain rule's bits (solved tables, goldens and
    # the ties they break depend on them); one and two terms, with and without rings
    for params in ({"mu": [3.4767e4], "alpha": [2.8584]},
                   {"mu": [3.0e4, -800.0], "alpha": [2.5, -2.0]}):  # fmt: skip
        e = make_energy("ogden", params, c4_pa=c4, fibre_angle_rad=angle)
        a = np.array(l1)
        b = np.full(a.shape, l2)
        fast = e.membrane_derivatives(a, b, w)
        slow = _chain_rule(e, a, b, w)
        for f, s in zip(fast, slow, strict=True):
            assert np.array_equal(f, s)


_KERNEL_ENERGIES = [
    ("ogden", {"mu": [3.4767e4], "alpha": [2.8584]}),
    ("ogden", {"mu": [3.0e4, -800.0], "alpha": [2.5, -2.0]}),
    ("yeoh", {"c10": 3.6e4, "c20": 250.0, "c30": 23.0}),
    ("mooney-rivlin", {"c10": 3.0e4, "c01": 5.0e3}),
    ("neo-hookean", {"mu": 7.2e4}),
]


@pytest.mark.parametrize("model,params", _KERNEL_ENERGIES)
@pytest.mark.parametrize("c4,angle", [(0.0, math.pi / 2), (1e6, math.pi / 2), (3e5, 0.4)])
def test_membrane_kernel_is_membrane_derivatives_bit_for_bit(model, params, c4, angle):
    # the collocation solver's kernel must give exactly membrane_derivatives' first four
    # outputs, also when it reuses the terms of the stretch a finite difference leaves unchanged
    # and for 0-d and scalar inputs (numpy's scalar power may round unlike its array power)
    e = make_energy(model, params, c4_pa=c4, fibre_angle_rad=angle)
    rng = np.random.default_rng(4)
    l1, l2 = rng.uniform(0.6, 3.0, (2, 5, 17))
    w = rng.uniform(0.0, 1.0, (5, 17))

    def same(got, ref):
        assert all(np.array_equal(g, r) for g, r in zip(got[:4], ref[:4], strict=True))

    k = e.membrane_kernel(l1, l2, w)
    same(k, e.membrane_derivatives(l1, l2, w))
    d1, d2 = 1e-7 * np.maximum(l1, 1.0), 1e-7 * np.maximum(l2, 1.0)
    same(e.membrane_kernel(l1 + d1, l2, w, None, k[5]), e.membrane_derivatives(l1 + d1, l2, w))
    same(e.membrane_kernel(l1, l2 + d2, w, k[4], None), e.membrane_derivatives(l1, l2 + d2, w))
    for a, b in ((np.array(1.37), np.array(0.93)), (np.float64(1.37), np.float64(0.93))):
        same(e.membrane_kernel(a, b, 0.7), e.membrane_derivatives(a, b, 0.7))


@pytest.mark.parametrize(
    "model,params,mu",
    [
        ("neo-hookean", {"mu": 7.2e4}, 7.2e4),
        ("mooney-rivlin", {"c10": 3.0e4, "c01": 5.0e3}, 7.0e4),
        ("mooney-rivlin", {"c1": 6.0e4, "c2": 1.0e4}, 7.0e4),
        ("yeoh", {"c10": 3.6e4, "c20": 250.0}, 7.2e4),
        ("ogden", {"mu": [3.4767e4], "alpha": [2.8584]}, 0.5 * 3.4767e4 * 2.8584),
    ],
)
def test_small_strain_uniaxial_modulus_is_three_mu(model, params, mu):
    e = make_energy(model, params)
    assert e.shear_modulus_pa == pytest.approx(mu, rel=1e-12)
    eps = 1e-6
    lam = 1.0 + eps
    # uniaxial: sigma_2 = sigma_3 = 0 fixes the hydrostatic pressure
    s1, s2, _s3 = e.principal_stress_pa(lam, lam**-0.5, lam**-0.5, 0.0)
    assert float(s1 - s2) / eps == pytest.approx(3.0 * mu, rel=1e-5)


def test_paper_c1_c2_equal_c10_c01():
    a = make_energy("mooney-rivlin", {"c1": 6.0e4, "c2": 1.0e4})
    b = make_energy("mooney-rivlin", {"c10": 3.0e4, "c01": 5.0e3})
    x = (1.3, 1.1, 1 / 1.43)
    assert a.energy(*x) == pytest.approx(b.energy(*x), rel=1e-15)


def test_fibre_term_acts_only_in_tension():
    iso = make_energy("neo-hookean", {"mu": 7e4})
    fib = iso.with_fibre(1e6)  # hoop rings
    # hoop stretch < 1: rings slack, same energy and stresses as the bare matrix
    assert fib.energy(1.5, 0.9, 1 / 1.35) == pytest.approx(iso.energy(1.5, 0.9, 1 / 1.35))
    # hoop stretch > 1: extra Cauchy stress 2 C4 (I4 - 1) l2^2 in the hoop direction only
    l1, l2 = 1.1, 1.2
    l3 = 1 / (l1 * l2)
    s_f = fib.principal_stress_pa(l1, l2, l3)
    s_i = iso.principal_stress_pa(l1, l2, l3)
    assert float(s_f[1] - s_i[1]) == pytest.approx(2e6 * (l2**2 - 1) * l2**2, rel=1e-12)
    assert float(s_f[0] - s_i[0]) == pytest.approx(0.0, abs=1e-9)


def test_sphere_integrand_has_no_cancellation_near_one():
    e = make_energy("ogden", {"mu": [3.5e4], "alpha": [2.8]})
    lam = 1.0 + 1e-9
    # limit of Ws'/(lam^3 - 1) at lam -> 1 is 2 sum mu_p alpha_p (= 4 mu_shear)
    assert float(e.sphere_integrand(lam)) == pytest.approx(2 * 3.5e4 * 2.8, rel=1e-7)
    nh = make_energy("neo-hookean", {"mu": 7e4})
    assert float(nh.sphere_integrand(1.0)) == pytest.approx(4 * 7e4, rel=1e-15)


@pytest.mark.parametrize(
    "model,params,message",
    [
        (
            "mooney-rivlin",
            {"c10": 5.0e4, "c01": -1.0e4},
            "mooney-rivlin C01 = -1e+04 Pa < 0 (a uniaxial fit) makes the inflation pressure negative "
            "above an equibiaxial stretch of 2.24; use C01 >= 0 or a yeoh/ogden fit",
        ),
        # the uniaxial MR fit of Dragon Skin 10 (tests/data/materials): |C01| > C10, negative from the start
        (
            "mooney-rivlin",
            {"c10": 75692.0, "c01": -83282.0},
            "mooney-rivlin C01 = -8.328e+04 Pa < 0 (a uniaxial fit) makes the inflation pressure negative "
            "at every stretch (C10 + C01 < 0); use C01 >= 0 or a yeoh/ogden fit",
        ),
        (
            "yeoh",
            {"c10": 3.0e4, "c20": -3.0e3},
            "yeoh C10=3e+04 Pa C20=-3000 Pa C30=0 Pa: inflation pressure is not positive at equibiaxial "
            "stretch 1.99 (expected a positive wall tension up to stretch 6)",
        ),
        (
            "neo-hookean",
            {"mu": -1.0},
            "neo-hookean: the initial shear modulus must be positive (got -1 Pa)",
        ),
        (
            "neo-hookean",
            {"mu": 1.0, "c10": 2.0},
            "unknown parameter(s) c10 for neo-hookean (expected c4, fibre_angle, mu)",
        ),
        ("yeoh", {"c20": 1.0}, "yeoh needs parameter(s) c10"),
        (
            "ogden",
            {"mu": [1e4, 2e3], "alpha": [2.0]},
            "ogden mu and alpha must have the same length (got 2 and 1)",
        ),
        (
            "arruda",
            {"mu": 1.0},
            "unknown material model 'arruda' (expected one of neo-hookean, mooney-rivlin, yeoh, ogden)",
        ),
    ],
)
def test_invalid_sets_are_refused_with_a_clear_message(model, params, message):
    with pytest.raises(StrainEnergyError) as exc:
        make_energy(model, params)
    assert str(exc.value) == message
    assert isinstance(exc.value, ValueError)


def test_uniaxial_mooney_rivlin_fit_of_dragon_skin_is_refused():
    # the tensile-curve MR fit (scripts/fit_materials.py): C10 = 75.7 kPa, C01 = -83.3 kPa
    with pytest.raises(StrainEnergyError, match=r"C01 .* < 0"):
        make_energy("mooney-rivlin", {"c10": 75692.0, "c01": -83281.9})


def test_material_library_entries_are_valid_and_sourced():
    from iabcli.layout.materials import library_material, library_names, material_energy

    names = library_names()
    assert {
        "dragon-skin-10",
        "dragon-skin-10-ogden",
        "dragon-skin-10-sorotoki",
        "ecoflex-00-30",
    } <= set(names)
    for name in names:
        m = library_material(name)
        assert m.source and len(m.source) > 40
        assert m.density_kg_m3 == pytest.approx(1070.0)
        assert material_energy(name).shear_modulus_pa > 0
    # the default is the fit to the measured curve; the former default keeps its own name
    ds = material_energy("dragon-skin-10")
    assert ds == material_energy("dragon-skin-10-ogden")
    assert ds.shear_modulus_pa == pytest.approx(0.5 * 34767.7 * 2.8584)
    old = material_energy("dragon-skin-10-sorotoki")
    assert old.c1_terms == pytest.approx((36000.0, 250.0, 23.0))
    assert old.shear_modulus_pa == pytest.approx(72000.0)
    with pytest.raises(Exception, match="unknown material 'nope'"):
        library_material("nope")


def test_library_ogden_fit_reproduces_the_tensile_curve():
    from pathlib import Path

    from iabcli.layout.materials import material_energy

    # the repo's unchanged ODbL extract (tests/data/materials/README.md); never skipped
    path = Path(__file__).parent / "data" / "materials" / "dragon-skin-10-medium-tensile.csv"
    lines = path.read_text().splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("Time (s)"))
    d = np.array(
        [
            [float(v) for v in r.split(";")[:5]]
            for r in lines[start + 1 :]
            if r.strip() and r.split(";")[0]
        ]
    )
    assert d.shape == (457, 5)
    lam, nominal = 1 + d[:, 3], d[:, 4] * 1e6
    sel = lam <= 4.0
    e = material_energy("dragon-skin-10-ogden")
    # uniaxial nominal stress = (sigma_1 - sigma_2) / lam
    s1, s2, _ = e.principal_stress_pa(lam[sel], lam[sel] ** -0.5, lam[sel] ** -0.5)
    pred = (s1 - s2) / lam[sel]
    r2 = 1 - np.sum((pred - nominal[sel]) ** 2) / np.sum((nominal[sel] - nominal[sel].mean()) ** 2)
    assert r2 > 0.997
