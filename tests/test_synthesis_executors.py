"""Executors: identical synthesis results in-process, on local processes and on Dask."""

from __future__ import annotations

import importlib
from dataclasses import replace

import numpy as np
import pytest
from test_synthesis_problem import ellipsoid_problem, head24_sites

from iabcli.synthesis import (
    DaskExecutor,
    ProcessExecutor,
    SerialExecutor,
    make_executor,
    number_synthesis,
)

NAMES = [
    "occiput-low-L",
    "occiput-low-R",
    "forehead-L",
    "forehead-R",
    "temple-high-L",
    "temple-high-R",
    "chin-L",
    "chin-R",
    "neck-high-L",
    "neck-high-R",
    "vertex-mid",
    "forehead-mid",
    "parietal-L",
    "parietal-R",
]


def _problem(mass_kg=5.0, names=NAMES):
    ids = head24_sites()[0]
    prob = ellipsoid_problem([ids.index(x) for x in names], count=(6, 7), keep=4)
    return replace(prob, sites=replace(prob.sites, head_mass_kg=mass_kg))


def _fingerprint(res):
    return (
        res.min_iabs,
        res.screened,
        res.exact_checked,
        [(lay.sites, lay.mirror, lay.score) for lay in res.layouts],
        [(lay.sites, lay.score) for lay in res.pareto],
        [r.as_dict() for r in res.certificate.records],
    )


@pytest.fixture
def small_chunks(monkeypatch):
    # many chunks even for a small problem, so the executors really split the work
    mod = importlib.import_module("iabcli.synthesis.number_synthesis")  # the function shadows it

    monkeypatch.setattr(mod, "CHUNK_SIZE", 97)
    monkeypatch.setattr(mod, "EXACT_BATCH", 3)
    monkeypatch.setattr(mod, "TOP_PER_CHUNK", 1)  # forces the certification pass too
    return mod


def test_serial_process_and_dask_agree(small_chunks):
    distributed = pytest.importorskip("distributed")
    # few layouts hold such a head: cheap certification passes; twelve sites (1,716 subsets in
    # 18 chunks of 97) still take every phase (screening, exact checks, certifying) at 6 IABs
    prob = _problem(mass_kg=62.0, names=NAMES[:12])
    seen = []
    ref = number_synthesis(prob, SerialExecutor(), progress=lambda *a: seen.append(a))
    assert ref.min_iabs == 6 and len(ref.layouts) == 4  # a real answer to agree on
    assert any(label.endswith("screening") for label, _, _ in seen)
    assert any(label.endswith("certifying") for label, _, _ in seen)
    assert seen[-1][1] <= seen[-1][2]
    with ProcessExecutor(2) as ex:
        assert ex.workers == 2
        local = number_synthesis(prob, ex)
    assert _fingerprint(local) == _fingerprint(ref)
    # two threaded workers talking TCP on loopback only
    with (
        distributed.LocalCluster(
            n_workers=2,
            threads_per_worker=1,
            processes=False,
            protocol="tcp://",
            host="127.0.0.1",
            dashboard_address=None,
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        ex = DaskExecutor(client=client)
        assert ex.workers == 2
        on_dask = number_synthesis(prob, ex)
        ex.close()
    assert _fingerprint(on_dask) == _fingerprint(ref)


def test_make_executor_choices():
    assert isinstance(make_executor(1), SerialExecutor)
    ex = make_executor(2)
    assert isinstance(ex, ProcessExecutor) and ex.workers == 2
    ex.close()
    # order of results is the task order whatever the completion order
    with ProcessExecutor(2) as ex:
        out = ex.map(_square, None, list(range(7)))
    assert out == [i * i for i in range(7)]


def _square(_ctx, x):
    return x * x


def test_process_pool_results_keep_floating_point_identity():
    # the same chunk screened in a worker process and here gives bit-identical scores
    mod = importlib.import_module("iabcli.synthesis.number_synthesis")  # the function shadows it

    prob = _problem()
    task = (6, 0, 500, True, 64)
    here = mod.screen_chunk(prob, task)
    with ProcessExecutor(2) as ex:
        there = ex.map(mod.screen_chunk, prob, [task, task])[1]
    assert np.array_equal(here.scores, there.scores) and np.array_equal(here.ranks, there.ranks)
