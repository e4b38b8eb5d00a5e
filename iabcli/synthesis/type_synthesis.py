"""Type synthesis: which combinations of anatomical regions can control which head DOFs.

A *type* is a set of regions; its representative layout puts an IAB at every candidate site of
those regions (the largest layout of the type: the actuation wrenches of any smaller layout of
the type span a subspace of its span). Because mirror partners share a region (the candidates
file enforces it), every type is its own mirror image — types are counted up to mirror symmetry
by construction. For each type: the controllable twist subspace (the range of ``M`` at the design
pressure, named anatomically), which coordinate DOFs lie in it, force closure and whether the
gravity-loaded head can be held within the pressure limits.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import combinations

import numpy as np

from ..grasp.matrix import describe_directions
from .exact import closure_exact, hold_exact
from .problem import DOF_NAMES, SiteTables, SynthesisProblem, site_tables
from .screening import RANK_RTOL, manipulation_maps


@dataclass(frozen=True)
class TypeRow:
    """One arrangement type.

    Attributes
    ----------
    regions : tuple of str
    sites : tuple of int
        The representative layout (all sites of the regions).
    rank : int
        Dimension of the controllable twist subspace.
    controllable : tuple of str
        Coordinate DOFs (``x`` … ``rz``) the valves can move along on their own.
    subspace : tuple of str
        Anatomical names of a basis of the controllable subspace
        (:func:`iabcli.grasp.matrix.describe_directions`).
    meets_dofs : bool
        All required DOFs are controllable.
    closure : bool
    closure_margin : float
    gravity_hold : bool or None
        ``None`` when undecided.
    """

    regions: tuple[str, ...]
    sites: tuple[int, ...]
    rank: int
    controllable: tuple[str, ...]
    subspace: tuple[str, ...]
    meets_dofs: bool
    closure: bool
    closure_margin: float
    gravity_hold: bool | None

    @property
    def label(self) -> str:
        return " + ".join(self.regions)

    @property
    def summary(self) -> str:
        """Short form, e.g. ``"occiput only: z, rx, ry"``."""
        dofs = ", ".join(self.controllable) if self.controllable else "none"
        extra = self.rank - len(self.controllable)
        more = f" (+{extra} coupled)" if extra > 0 else ""
        return f"{self.label if len(self.regions) > 1 else self.label + ' only'}: {dofs}{more}"

    def as_dict(self, site_ids=None) -> dict:
        return {
            "regions": list(self.regions),
            "summary": self.summary,
            "sites": [site_ids[i] for i in self.sites] if site_ids else list(self.sites),
            "rank": self.rank,
            "controllable": list(self.controllable),
            "subspace": list(self.subspace),
            "meets_dofs": self.meets_dofs,
            "closure": self.closure,
            "closure_margin": self.closure_margin,
            "gravity_hold": self.gravity_hold,
        }


def controllable_subspace(tables: SiteTables, subset, dp_pa: float):
    """Rank, controllable coordinate DOFs and a physical twist basis (6, r) of range(M)."""
    idx = np.asarray(subset, dtype=int)
    m, _, length = manipulation_maps(tables, idx[None, :])
    a = m[0] * dp_pa
    a_s = a.copy()
    a_s[:3] /= length[0]
    u, s, _ = np.linalg.svd(a_s, full_matrices=True)
    s6 = np.zeros(6)
    s6[: min(6, s.size)] = s[:6]
    keep = s6 > RANK_RTOL * max(s6[0], 1e-300)
    basis_s = u[:, keep]
    proj = basis_s @ basis_s.T
    ctrl = tuple(DOF_NAMES[j] for j in range(6) if proj[j, j] >= 1.0 - 1e-6)
    basis = basis_s.copy()
    basis[:3] *= length[0]  # back to (v [m]; ω [rad])
    return int(keep.sum()), ctrl, basis, float(length[0])


def type_synthesis(
    problem: SynthesisProblem, tables: SiteTables | None = None, progress=None
) -> tuple[TypeRow, ...]:
    """Every non-empty combination of the candidate regions, as a :class:`TypeRow`.

    Returns
    -------
    tuple of TypeRow
        Ordered by number of regions, then region names.
    """
    t = site_tables(problem) if tables is None else tables
    regions = sorted(set(problem.regions))
    combos = [c for r in range(1, len(regions) + 1) for c in combinations(regions, r)]
    dp = 0.5 * (t.p_max_pa - t.p_min_pa)
    req = problem.requirements
    rows = []
    for j, combo in enumerate(combos):
        sites = tuple(i for i, reg in enumerate(problem.regions) if reg in combo)
        rank, ctrl, basis, length = controllable_subspace(t, sites, dp)
        names = describe_directions(basis, length, "twist") if rank else ()
        need = {DOF_NAMES[d] for d in req.dofs}
        cl = closure_exact(problem, t, sites) if len(sites) >= 2 else None
        hold = hold_exact(problem, t, sites)
        rows.append(
            TypeRow(
                tuple(combo),
                sites,
                rank,
                ctrl,
                tuple(names),
                need <= set(ctrl),
                bool(cl.force_closure) if cl else False,
                float(cl.margin) if cl else float("nan"),
                hold.feasible,
            )
        )
        if progress:
            progress("type synthesis", j + 1, len(combos))
    return tuple(rows)
