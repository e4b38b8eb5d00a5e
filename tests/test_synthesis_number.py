"""Number synthesis: certificate against brute force, cases known by construction, pruning."""

from __future__ import annotations

import itertools
from dataclasses import dataclass, replace
from math import comb

import numpy as np
import pytest
from test_synthesis_problem import ellipsoid_problem, head24_sites, sphere_problem

from iabcli.grasp.analysis import normal_contact_stiffness
from iabcli.grasp.linear_model import linear_model
from iabcli.grasp.manipulability import manipulability
from iabcli.grasp.matrix import grasp_matrix
from iabcli.grasp.operating import operating_point
from iabcli.synthesis import Requirements, number_synthesis, type_synthesis
from iabcli.synthesis.exact import peak_pressure
from iabcli.synthesis.number_synthesis import tables_for
from iabcli.synthesis.screening import screen

EIGHT = [
    "occiput-low-L",
    "occiput-low-R",
    "forehead-L",
    "forehead-R",
    "temple-high-L",
    "temple-high-R",
    "chin-L",
    "chin-R",
]


def _select(names):
    ids = head24_sites()[0]
    return [ids.index(x) for x in names]


def _brute_force(prob):
    """Per count: (subsets, full-rank subsets, subsets held by the grasp core's SCP)."""
    m = prob.sites
    out = {}
    for k in range(1, prob.count_max + 1):
        n_rank = n_hold = 0
        for sub in itertools.combinations(range(prob.n), k):
            sub = np.array(sub)
            s, acts = m.standoff_m[sub], [m.actuators[i] for i in sub]
            p = np.full(k, prob.pressure_pa)

            def ev(meth, acts=acts, p=p, s=s):  # bound now: used this iteration
                return np.array(
                    [getattr(a, meth)(pi, si) for a, pi, si in zip(acts, p, s, strict=False)]
                )

            g = grasp_matrix(m.points_m[sub], m.frames[sub], m.contact_model)
            kn = normal_contact_stiffness(
                ev("normal_stiffness_n_per_m"), m.frames[sub][:, :, 2], m.axes[sub]
            )
            length = float(np.sqrt(np.mean(np.sum(m.points_m[sub] ** 2, 1))))
            lin = linear_model(
                g, m.contact_model, kn, ev("force_gain_n_per_pa"), ev("contact_radius_m"), length
            )
            man = manipulability(
                lin.manipulation, np.full(k, 0.5 * (m.p_max_pa - m.p_min_pa)), length
            )
            if not man.singular_values[5] > 1e-6 * man.singular_values[0]:
                continue
            n_rank += 1
            op = operating_point(
                m.points_m[sub],
                m.frames[sub],
                s,
                m.contact_model,
                m.friction,
                None,
                acts,
                m.p_min_pa,
                m.p_max_pa,
                m.head_mass_kg,
                m.head_com_m,
                prob.requirements.cone_margin,
                prob.requirements.min_normal_force_n,
            )
            n_hold += bool(op.feasible)
        out[k] = (comb(prob.n, k), n_rank, n_hold)
    return out


def test_certificate_verified_by_brute_force():
    # A heavy head makes some layouts unable to hold it: the certificate has to rely on the
    # hold bound and on the SOCP, and every count must be classified completely.
    prob = ellipsoid_problem(_select(EIGHT), count=(1, 8), keep=1000)
    prob = replace(prob, sites=replace(prob.sites, head_mass_kg=44.0))
    res = number_synthesis(prob)
    brute = _brute_force(prob)
    first = min((k for k, v in brute.items() if v[2] > 0), default=None)
    assert res.min_iabs == first == 6
    for rec in res.certificate.records:
        total, n_rank, n_hold = brute[rec.count]
        assert rec.complete and rec.subsets == total
        assert sum(rec.excluded.values()) + rec.feasible == total
        assert rec.feasible == n_hold
        if rec.bound:
            assert n_rank == 0 and rec.count < 6
        else:
            assert rec.excluded.get("dofs", 0) == total - n_rank
    # the holds were decided by both the numpy bound and the SOCP at 6 IABs
    six = res.certificate.records[5]
    assert six.excluded["hold-bound"] > 0 and six.excluded["hold-socp"] > 0


def test_sphere_no_number_of_iabs_controls_rotation():
    prob = sphere_problem(n_sites=10)
    res = number_synthesis(prob)
    assert res.min_iabs is None
    assert "span only 3 directions" in res.certificate.global_bound
    assert all(r.bound for r in res.certificate.records)
    types = type_synthesis(prob)
    assert all(not ({"rx", "ry", "rz"} & set(t.controllable)) for t in types)
    assert max(t.rank for t in types) == 3
    # a single rotation is not controllable either: every subset is examined and excluded
    one = replace(prob, requirements=Requirements(dofs=(3,), hold="none"), count_max=10)
    res1 = number_synthesis(one)
    assert res1.min_iabs is None
    for rec in res1.certificate.records:
        assert rec.complete and rec.feasible == 0
        assert rec.excluded == {"dofs": comb(10, rec.count)}


@dataclass(frozen=True)
class OutOfReach:
    """An IAB whose dome cannot reach the head within the pressure range: no force, no gain."""

    def normal_force_n(self, p, s):
        return np.zeros(np.broadcast(p, s).shape)

    force_gain_n_per_pa = normal_stiffness_n_per_m = contact_radius_m = normal_force_n


def test_exactly_one_full_rank_six_subset_is_found():
    # A set with exactly one basis (6-subset of full rank) is that basis plus sites with zero
    # actuation wrench (matroid exchange), here IABs whose domes cannot reach the head.
    from iabcli.grasp.actuators import AnalyticDomeActuator

    names = [
        "occiput-low-L",
        "occiput-low-R",
        "forehead-L",
        "forehead-R",
        "temple-high-L",
        "temple-high-R",
        "chin-L",
        "chin-R",
        "neck-low-L",
        "vertex-mid",
    ]
    reach = {"occiput-low-L", "forehead-R", "temple-high-L", "chin-R", "neck-low-L", "vertex-mid"}
    acts = [AnalyticDomeActuator() if n in reach else OutOfReach() for n in names]
    prob = ellipsoid_problem(
        _select(names), count=(1, 10), actuators=acts, requirements=Requirements(hold="none")
    )
    res = number_synthesis(prob)
    assert res.min_iabs == 6
    ids = prob.sites.ids
    assert [{ids[i] for i in lay.sites} for lay in res.layouts] == [reach]
    six = res.certificate.records[5]
    assert six.complete and six.feasible == 1 and six.excluded == {"dofs": comb(10, 6) - 1}


def test_removing_the_best_layout_makes_the_result_worse():
    prob = ellipsoid_problem(count=(6, 6), keep=1)
    best = number_synthesis(prob)
    lay = best.layouts[0]
    gone = set(lay.sites) | set(lay.mirror or ())  # the mirror image is equally good
    rest = prob.restricted([i for i in range(prob.n) if i not in gone])
    again = number_synthesis(rest)
    assert (
        again.min_iabs is None or again.min_iabs > 6 or again.layouts[0].score < lay.score - 1e-12
    )


def test_mirror_pruning_changes_nothing():
    names = [*EIGHT, "neck-high-L", "neck-high-R", "vertex-mid", "forehead-mid"]
    prob = ellipsoid_problem(_select(names), count=(6, 7), keep=6)
    a = number_synthesis(prob, mirror_pruning=True)
    b = number_synthesis(prob, mirror_pruning=False)
    assert a.certificate.mirror_pruning and not b.certificate.mirror_pruning
    assert a.min_iabs == b.min_iabs
    assert a.screened < b.screened

    # the pruned run's layouts stand for themselves and their images: same orbits, same order
    def orbits(res):
        out = []
        for lay in res.layouts:
            o = min(lay.sites, lay.mirror or lay.sites)
            if o not in [x for x, _ in out]:
                out.append((o, lay.score))
        return out

    oa, ob = orbits(a), orbits(b)
    assert [o for o, _ in oa[: len(ob)]] == [o for o, _ in ob]
    np.testing.assert_allclose([v for _, v in oa[: len(ob)]], [v for _, v in ob], rtol=1e-12)
    # every subset is accounted for in both runs, with identical totals per count
    for ra, rb in zip(a.certificate.records, b.certificate.records, strict=False):
        assert ra.subsets == rb.subsets
        if ra.complete and rb.complete:
            assert ra.excluded == rb.excluded and ra.feasible == rb.feasible


def test_peak_pressure_objective_is_ranked_exactly():
    prob = ellipsoid_problem(_select(EIGHT), count=(6, 6), objective="peak_pressure", keep=3)
    res = number_synthesis(prob)
    t = tables_for(prob)
    subs = np.array(list(itertools.combinations(range(prob.n), 6)))
    sc = screen(prob, t, subs)
    mirror = prob.mirror
    canon = {min(tuple(s), tuple(sorted(mirror[s]))) for s in subs}
    peaks = sorted(
        (peak_pressure(prob, t, s, -b), tuple(s))
        for s, b in zip(subs, sc.score, strict=False)
        if tuple(s) in canon
    )
    got = [-lay.score for lay in res.layouts]
    np.testing.assert_allclose(got, [p for p, _ in peaks[:3]], atol=60.0)
    # the screening bound never exceeds the exact peak (it is a lower bound)
    lb = {tuple(s): -b for s, b in zip(subs, sc.score, strict=False)}
    assert all(lb[s] <= p + 1e-6 for p, s in peaks)


def test_requirements_beyond_the_reach_of_six_iabs():
    # a quality threshold above what any 6 IABs reach, but not 5 mm: no layout qualifies
    prob = ellipsoid_problem(
        _select(EIGHT), count=(1, 8), requirements=Requirements(min_sigma_m=0.5, hold="none")
    )
    res = number_synthesis(prob)
    assert res.min_iabs is None
    assert all(r.complete and r.feasible == 0 for r in res.certificate.records)
    assert sum(r.excluded.get("quality", 0) for r in res.certificate.records) > 0
    with pytest.raises(ValueError):
        Requirements(dofs=(7,))


def test_bounded_top_lists_and_certification_pass_change_nothing(monkeypatch):
    # Chunks return only their best survivor; when that is not enough to be certain, every
    # chunk checks its own remaining survivors. The result must equal the unbounded run's.
    import importlib

    mod = importlib.import_module("iabcli.synthesis.number_synthesis")
    prob = ellipsoid_problem(_select(EIGHT), count=(1, 7), keep=4)
    prob = replace(prob, sites=replace(prob.sites, head_mass_kg=44.0))
    ref = number_synthesis(prob)
    monkeypatch.setattr(mod, "CHUNK_SIZE", 5)
    monkeypatch.setattr(mod, "TOP_PER_CHUNK", 1)
    seen = []
    small = number_synthesis(prob, progress=lambda label, d, t: seen.append(label))
    assert any(label.endswith("certifying") for label in seen)
    assert small.min_iabs == ref.min_iabs == 6
    assert [(lay.sites, lay.score) for lay in small.layouts] == [
        (lay.sites, lay.score) for lay in ref.layouts
    ]
    for a, b in zip(small.certificate.records, ref.certificate.records, strict=False):
        if a.complete and b.complete:
            assert (a.excluded, a.feasible) == (b.excluded, b.feasible)
