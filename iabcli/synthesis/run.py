"""The whole synthesis: type table, number synthesis with its certificate, size synthesis of the
best layouts (:func:`synthesize`)."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .executors import SerialExecutor
from .number_synthesis import Layout, NumberSynthesis, number_synthesis, tables_for
from .problem import SynthesisProblem
from .screening import screen
from .size_synthesis import SizedLayout, size_synthesis
from .type_synthesis import TypeRow, type_synthesis


@dataclass(frozen=True)
class SynthesisResult:
    """Everything :func:`synthesize` found.

    Attributes
    ----------
    problem : SynthesisProblem
    types : tuple of TypeRow
    number : NumberSynthesis
    sized : tuple of SizedLayout
        Size synthesis of the first ``size_top`` layouts of ``number.layouts`` (same order).
    elapsed_s : float
    executor : str
        Description of what ran the chunks.
    """

    problem: SynthesisProblem
    types: tuple[TypeRow, ...]
    number: NumberSynthesis
    sized: tuple[SizedLayout, ...]
    elapsed_s: float
    executor: str

    @property
    def min_iabs(self) -> int | None:
        return self.number.min_iabs

    @property
    def evaluated(self) -> int:
        return self.number.evaluated + sum(s.evaluations for s in self.sized) + len(self.types)


def layout_metrics(problem: SynthesisProblem, layout: Layout) -> dict:
    """Screening measures (design pressure) of a layout merged with its exact metrics."""
    t = tables_for(problem)
    sc = screen(problem, t, np.asarray(layout.sites)[None, :])
    out = {
        "rank": int(sc.rank[0]),
        "sigma_min": float(sc.sigma_min[0]),
        "isotropy": float(sc.isotropy[0]),
        "yoshikawa": float(sc.yoshikawa[0]),
        "sigma_trans_mm": float(sc.sigma_trans_m[0] * 1e3),
        "sigma_rot_deg": float(np.degrees(sc.sigma_rot_rad[0])),
        "objective": problem.objective,
        "score": layout.score,
    }
    out.update(layout.metrics)
    return out


def synthesize(
    problem: SynthesisProblem,
    executor=None,
    progress: Callable[[str, int, int], None] | None = None,
    size_top: int | None = None,
    seed: int = 0,
    size_starts: int = 3,
    size_evaluations: int = 400,
    types: bool = True,
) -> SynthesisResult:
    """Type, number and size synthesis of ``problem``.

    Parameters
    ----------
    problem : SynthesisProblem
    executor : optional
        Runs the number-synthesis chunks (:mod:`.executors`); in-process by default.
    progress : callable(label, done, total), optional
    size_top : int, optional
        How many of the ranked layouts get size synthesis (default: all ``keep``; 0: none).
    seed, size_starts, size_evaluations
        Size-synthesis optimiser settings (:func:`~.size_synthesis.size_synthesis`).
    types : bool
        Build the type table.

    Returns
    -------
    SynthesisResult
    """
    t0 = time.perf_counter()
    executor = executor or SerialExecutor()
    tables = tables_for(problem)
    rows = type_synthesis(problem, tables, progress) if types else ()
    num = number_synthesis(problem, executor, progress, tables)
    top = len(num.layouts) if size_top is None else min(int(size_top), len(num.layouts))
    sized = []
    for j, lay in enumerate(num.layouts[:top]):
        sized.append(
            size_synthesis(
                problem,
                lay.sites,
                seed=seed + j,
                starts=size_starts,
                max_evaluations=size_evaluations,
            )
        )
        if progress:
            progress("size synthesis", j + 1, top)
    return SynthesisResult(
        problem,
        rows,
        num,
        tuple(sized),
        time.perf_counter() - t0,
        getattr(executor, "description", "in-process"),
    )
