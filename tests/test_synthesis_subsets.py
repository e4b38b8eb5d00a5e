"""Subset ranking (combinatorial number system), chunks and mirror canonicalisation."""

from __future__ import annotations

from itertools import combinations
from math import comb

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from iabcli.synthesis.subsets import (
    binomial_table,
    canonical_mask,
    chunks,
    mirror_subsets,
    rank,
    unrank,
)


@settings(derandomize=True, max_examples=40, deadline=None)
@given(st.integers(1, 14), st.data())
def test_unrank_is_a_bijection_onto_all_subsets(n, data):
    k = data.draw(st.integers(1, n))
    t = binomial_table(n, k)
    subs = unrank(np.arange(comb(n, k)), n, k, t)
    assert len({tuple(s) for s in subs}) == comb(n, k)
    assert np.all(np.diff(subs, axis=1) > 0) and subs.min() >= 0 and subs.max() < n
    assert np.array_equal(rank(subs, k, t), np.arange(comb(n, k)))
    assert {tuple(s) for s in subs} == set(combinations(range(n), k))


def test_chunks_cover_every_rank_once():
    parts = chunks(1000, 97)
    assert parts[0] == (0, 97) and parts[-1][1] == 1000
    assert sum(b - a for a, b in parts) == 1000
    assert all(parts[i][1] == parts[i + 1][0] for i in range(len(parts) - 1))
    assert chunks(0, 5) == []


@settings(derandomize=True, max_examples=25, deadline=None)
@given(st.integers(2, 7), st.integers(0, 3), st.data())
def test_mirror_representatives_account_for_every_subset(pairs, singles, data):
    n = 2 * pairs + singles
    mirror = np.arange(n)
    for p in range(pairs):
        mirror[2 * p], mirror[2 * p + 1] = 2 * p + 1, 2 * p
    k = data.draw(st.integers(1, n))
    t = binomial_table(n, k)
    ranks = np.arange(comb(n, k))
    subs = unrank(ranks, n, k, t)
    canon, weight = canonical_mask(subs, ranks, mirror, t)
    assert weight.sum() == comb(n, k)
    # every subset is either canonical or the image of a canonical one
    images = {tuple(s) for s in mirror_subsets(subs[canon], mirror)}
    assert {tuple(s) for s in subs} == {tuple(s) for s in subs[canon]} | images
    self_mirrored = np.all(mirror_subsets(subs, mirror) == subs, axis=1)
    assert np.array_equal(weight[canon] == 1, self_mirrored[canon])
