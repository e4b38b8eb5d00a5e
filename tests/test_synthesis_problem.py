"""Synthesis problem and site tables: per-site blocks reproduce the grasp core's model.

Also the shared builders of the synthesis tests (imported by the other test_synthesis_* files).
"""

from __future__ import annotations

import os

os.environ.setdefault("MPLBACKEND", "Agg")

from functools import cache
from pathlib import Path

import numpy as np
import pytest
import yaml

from iabcli.geometry.contacts import contacts_from_rays
from iabcli.geometry.head import EllipsoidHead
from iabcli.grasp.actuators import AnalyticDomeActuator
from iabcli.grasp.analysis import normal_contact_stiffness
from iabcli.grasp.linear_model import linear_model
from iabcli.grasp.matrix import grasp_matrix
from iabcli.layout.units import parse_quantity
from iabcli.synthesis import (
    Requirements,
    SynthesisProblem,
    mirror_index,
    mirror_symmetric,
    site_tables,
    sites_mechanism,
)
from iabcli.synthesis.screening import manipulation_maps

HEAD24 = Path(__file__).resolve().parent.parent / "mechanisms" / "candidates" / "head-24.yaml"
SEMI_AXES = np.array([0.075, 0.10, 0.095])


@cache
def head24_sites():
    """ids, regions, mounts (n, 3), axes (n, 3) of the bundled candidate set."""
    d = yaml.safe_load(HEAD24.read_text())
    ids = tuple(s["id"] for s in d["sites"])
    regions = tuple(s["region"] for s in d["sites"])
    mounts = np.array([[parse_quantity(v, "length") for v in s["mount"]] for s in d["sites"]])
    axes = np.array([s["axis"] for s in d["sites"]], dtype=float)
    return ids, regions, mounts, axes


def ellipsoid_problem(
    select=None,
    *,
    semi_axes=SEMI_AXES,
    requirements=None,
    count=(6, 6),
    objective="sigma_min",
    keep=5,
    actuators=None,
    **kw,
) -> SynthesisProblem:
    """A synthesis problem on (a selection of) the head-24 sites on an ellipsoid head, with the
    analytic dome actuator (the membrane table is not needed to test the synthesis logic)."""
    ids, regions, mounts, axes = head24_sites()
    idx = np.arange(len(ids)) if select is None else np.asarray(select)
    head = EllipsoidHead(np.asarray(semi_axes, float), np.zeros(3))
    c = contacts_from_rays(head, mounts[idx], axes[idx], [ids[i] for i in idx])
    acts = actuators or [AnalyticDomeActuator() for _ in idx]
    mech = sites_mechanism(
        c.points_m,
        c.frames,
        c.standoff_m,
        acts,
        [ids[i] for i in idx],
        mounts_m=mounts[idx],
        axes=axes[idx],
    )
    return SynthesisProblem(
        mech,
        tuple(regions[i] for i in idx),
        mirror_index(c.points_m, 1e-4),
        count[0],
        count[1],
        requirements or Requirements(),
        objective,
        keep,
        **kw,
    )


def sphere_problem(n_sites=10, radius=0.09, requirements=None, count=(1, 10), seed=3):
    """Sites on a spherical head: every contact normal passes through the centre."""
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(n_sites, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    pts = radius * d
    from iabcli.geometry.contacts import contact_frames

    frames = contact_frames(-d)
    mech = sites_mechanism(
        pts, frames, np.full(n_sites, 0.01), [AnalyticDomeActuator() for _ in range(n_sites)]
    )
    regions = tuple(
        ("occiput", "forehead", "temple", "chin", "neck")[i % 5] for i in range(n_sites)
    )
    return SynthesisProblem(
        mech,
        regions,
        np.arange(n_sites),
        count[0],
        min(count[1], n_sites),
        requirements or Requirements(hold="none"),
        "sigma_min",
        3,
    )


# ---------------------------------------------------------------------------------------------


def test_blocks_reproduce_grasp_core_model():
    prob = ellipsoid_problem(count=(6, 8))
    t = site_tables(prob)
    rng = np.random.default_rng(0)
    for _ in range(5):
        sub = np.sort(rng.choice(prob.n, size=8, replace=False))
        m = prob.sites
        g = grasp_matrix(m.points_m[sub], m.frames[sub], m.contact_model)
        p = np.full(8, prob.pressure_pa)
        acts = [m.actuators[i] for i in sub]
        kn = np.array(
            [
                a.normal_stiffness_n_per_m(pi, si)
                for a, pi, si in zip(acts, p, m.standoff_m[sub], strict=False)
            ]
        )
        gain = np.array(
            [
                a.force_gain_n_per_pa(pi, si)
                for a, pi, si in zip(acts, p, m.standoff_m[sub], strict=False)
            ]
        )
        rad = np.array(
            [
                a.contact_radius_m(pi, si)
                for a, pi, si in zip(acts, p, m.standoff_m[sub], strict=False)
            ]
        )
        kn = normal_contact_stiffness(kn, m.frames[sub][:, :, 2], m.axes[sub])
        length = float(np.sqrt(np.mean(np.sum(m.points_m[sub] ** 2, 1))))
        lin = linear_model(g, m.contact_model, kn, gain, rad, length)
        mm, rank, _ = manipulation_maps(t, sub[None, :])
        np.testing.assert_allclose(
            t.h_blocks[sub].sum(0),
            lin.head_stiffness,
            rtol=1e-12,
            atol=1e-9 * np.abs(lin.head_stiffness).max(),
        )
        np.testing.assert_allclose(
            mm[0], lin.manipulation, rtol=1e-7, atol=1e-9 * np.abs(lin.manipulation).max()
        )
        assert rank[0] == lin.stiffness_rank == 6


def test_mirror_symmetry_detected_and_broken():
    prob = ellipsoid_problem()
    assert mirror_symmetric(prob, atol_m=1e-4)
    # an off-centre head mass breaks the symmetry: no pruning may be used
    from dataclasses import replace

    shifted = replace(prob, sites=replace(prob.sites, head_com_m=np.array([0.01, 0.0, 0.0])))
    assert not mirror_symmetric(shifted, atol_m=1e-4)


def test_restricted_problem_remaps_mirror_partners():
    prob = ellipsoid_problem()
    ids = prob.sites.ids
    keep = [i for i, s in enumerate(ids) if s not in ("neck-low-R", "vertex-mid")]
    sub = prob.restricted(keep)
    assert sub.n == prob.n - 2
    j = sub.sites.ids.index("neck-low-L")
    assert sub.mirror[j] == j  # partner gone: self-mirror
    a, b = sub.sites.ids.index("chin-L"), sub.sites.ids.index("chin-R")
    assert sub.mirror[a] == b and sub.mirror[b] == a


def test_problem_rejects_bad_input():
    prob = ellipsoid_problem(select=range(8))
    from dataclasses import replace

    with pytest.raises(ValueError, match="involution"):
        replace(prob, mirror=np.array([1, 2, 0, 3, 4, 5, 6, 7]))
    with pytest.raises(ValueError, match="count"):
        replace(prob, count_max=9)
    with pytest.raises(ValueError, match="hold"):
        Requirements(hold="grip")
