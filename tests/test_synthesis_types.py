"""Type synthesis: region combinations, their controllable twist subspaces, closure and hold."""

from __future__ import annotations

import numpy as np
from test_synthesis_problem import ellipsoid_problem, head24_sites

from iabcli.grasp.matrix import describe_directions
from iabcli.synthesis import controllable_subspace, site_tables, type_synthesis

NAMES = [
    "occiput-low-L",
    "occiput-low-R",
    "occiput-mid",
    "forehead-L",
    "forehead-R",
    "temple-high-L",
    "temple-high-R",
    "chin-mid",
]


def _problem():
    ids = head24_sites()[0]
    return ellipsoid_problem([ids.index(x) for x in NAMES], count=(1, 8))


def test_one_row_per_region_combination_with_its_sites():
    prob = _problem()
    rows = type_synthesis(prob)
    assert len(rows) == 2**4 - 1  # chin, forehead, occiput, temple
    assert [len(r.regions) for r in rows] == sorted(len(r.regions) for r in rows)
    for r in rows:
        assert set(r.sites) == {i for i, g in enumerate(prob.regions) if g in r.regions}
        # every type is its own mirror image: partners share a region
        assert set(prob.mirror[list(r.sites)]) == set(r.sites)
        assert len(r.subspace) == r.rank
        assert set(r.controllable) <= {"x", "y", "z", "rx", "ry", "rz"}
        assert len(r.controllable) <= r.rank
    full = rows[-1]
    assert (
        full.rank == 6
        and full.meets_dofs
        and full.controllable == ("x", "y", "z", "rx", "ry", "rz")
    )
    occiput = next(r for r in rows if r.regions == ("occiput",))
    assert occiput.summary.startswith("occiput only: ")
    assert not occiput.meets_dofs and occiput.rank == 3


def test_mirror_symmetric_type_splits_into_even_and_odd_motions():
    # a left/right-symmetric layout moves the head in the mirror-even twists (y, z, rx) with
    # equal pressures on both sides and in the odd ones (x, ry, rz) with opposite pressures,
    # so its controllable subspace is the sum of an even and an odd part
    prob = _problem()
    t = site_tables(prob)
    rows = type_synthesis(prob, t)
    occ = next(r for r in rows if r.regions == ("occiput",))
    _rank, _ctrl, basis, length = controllable_subspace(
        t, occ.sites, 0.5 * (t.p_max_pa - t.p_min_pa)
    )
    even, odd = [1, 2, 3], [0, 4, 5]
    q, _ = np.linalg.qr(basis * np.array([1 / length] * 3 + [1] * 3)[:, None])
    proj = q @ q.T
    assert np.allclose(proj[np.ix_(even, odd)], 0.0, atol=1e-9)
    assert describe_directions(basis, length) == occ.subspace
