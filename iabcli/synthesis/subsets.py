"""Subsets of candidate sites: ranking in the combinatorial number system, chunks, mirror images.

A ``k``-subset ``c_1 < … < c_k`` of ``{0 … n−1}`` has the *colex rank* ``Σ_i C(c_i, i)``
(i = 1 … k), a bijection onto ``0 … C(n, k) − 1``. Chunks are rank intervals, so any worker can
generate its chunk from two integers and every executor sees identical chunks.

Mirror pruning: the mirror image of a subset maps every site to its partner. When the problem is
mirror symmetric, a subset and its image have identical metrics, so only the *canonical* member
of each pair (the one with the smaller rank) is evaluated and the other is counted with it; a
self-mirrored subset counts once. No subset is skipped without its image being evaluated.
"""

from __future__ import annotations

from math import comb

import numpy as np


def binomial_table(n: int, k: int) -> np.ndarray:
    """``T[c, i] = C(c, i)`` for ``c < n``, ``i ≤ k`` as int64, shape (n, k + 1)."""
    t = np.zeros((n, k + 1), dtype=np.int64)
    for c in range(n):
        for i in range(k + 1):
            t[c, i] = comb(c, i)
    return t


def unrank(ranks: np.ndarray, n: int, k: int, table: np.ndarray | None = None) -> np.ndarray:
    """Subsets ``(L, k)`` (ascending site indices, int64) of the colex ``ranks`` (L,)."""
    r = np.array(ranks, dtype=np.int64, copy=True)
    t = binomial_table(n, k) if table is None else table
    out = np.empty((r.size, k), dtype=np.int64)
    for i in range(k, 0, -1):
        col = t[:, i]  # nondecreasing in c
        c = np.searchsorted(col, r, side="right") - 1
        out[:, i - 1] = c
        r -= col[c]
    return out


def rank(subsets: np.ndarray, k: int | None = None, table: np.ndarray | None = None) -> np.ndarray:
    """Colex ranks (L,) of ascending subsets ``(L, k)``."""
    s = np.asarray(subsets, dtype=np.int64)
    k = s.shape[1] if k is None else k
    n = int(s.max()) + 1 if s.size else 1
    t = binomial_table(max(n, 1), k) if table is None else table
    return np.sum(t[s, np.arange(1, k + 1)[None, :]], axis=1)


def mirror_subsets(subsets: np.ndarray, mirror: np.ndarray) -> np.ndarray:
    """The mirror images ``(L, k)`` (ascending) of ``subsets`` under the partner map."""
    return np.sort(np.asarray(mirror)[subsets], axis=1)


def canonical_mask(
    subsets: np.ndarray, ranks: np.ndarray, mirror: np.ndarray, table: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Which subsets are canonical, and each canonical subset's orbit size (1 or 2).

    Returns
    -------
    canonical : ndarray of bool, shape (L,)
        ``rank ≤ rank(mirror image)``.
    weight : ndarray of int, shape (L,)
        2 when the image differs from the subset, else 1 (0 where not canonical).
    """
    img = rank(mirror_subsets(subsets, mirror), subsets.shape[1], table)
    canon = ranks <= img
    weight = np.where(canon, np.where(img == ranks, 1, 2), 0)
    return canon, weight


def chunks(total: int, size: int) -> list[tuple[int, int]]:
    """Rank intervals ``[start, stop)`` of at most ``size`` covering ``0 … total − 1``."""
    return [(a, min(a + size, total)) for a in range(0, total, size)]
