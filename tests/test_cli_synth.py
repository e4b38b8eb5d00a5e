"""``iab synth``: JSON and report outputs, layouts that load as layouts, options, bad input.

The IAB force model is replaced by the analytic dome (fast, defined at every standoff) so these
tests exercise the command, not the membrane tables.
"""

from __future__ import annotations

import json
import os

os.environ.setdefault("MPLBACKEND", "Agg")

from pathlib import Path

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from iabcli.cli import app
from iabcli.grasp.actuators import AnalyticDomeActuator

runner = CliRunner()
HEAD24 = Path(__file__).resolve().parent.parent / "mechanisms" / "candidates" / "head-24.yaml"
TEN = [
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
]


def _analytic(monkeypatch):
    import iabcli.layout.model as model

    monkeypatch.setattr(
        model, "make_actuator", lambda t, m, *a, **k: AnalyticDomeActuator(disc_radius_m=t.radius_m)
    )


@pytest.fixture(autouse=True)
def analytic_actuators(monkeypatch):
    _analytic(monkeypatch)


def _candidates(tmp_path, names=TEN, name="ten", **changes) -> Path:
    d = yaml.safe_load(HEAD24.read_text())
    d["name"] = name
    d["sites"] = [s for s in d["sites"] if s["id"] in names]
    d["count"] = {"min": 6, "max": 7}
    d["keep"] = 2
    for key, value in changes.items():
        d[key] = value
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(d, sort_keys=False))
    return path


# a small size-synthesis budget: the sized layout's files, not the optimum, are tested here
# (tests/test_synthesis_size.py tests the optimiser)
JSON_ARGS = ["--json", "-q", "--size-top", "1", "--size-evaluations", "12"]


@pytest.fixture(scope="module")
def json_run(tmp_path_factory):
    """``iab synth TEN -j 1 --json`` run once: (candidates file, report folder, stdout)."""
    tmp = tmp_path_factory.mktemp("synth")
    cand, out = _candidates(tmp), tmp / "rep"
    with pytest.MonkeyPatch.context() as mp:
        _analytic(mp)
        res = runner.invoke(app, ["synth", str(cand), "-j", "1", "-o", str(out), *JSON_ARGS])
    assert res.exit_code == 0, res.output
    return cand, out, res.stdout


def test_json_report_and_layout_files(json_run):
    _cand, out, stdout = json_run
    doc = json.loads(stdout)
    for key in ("types", "min_iabs", "certificate", "best", "evaluated", "elapsed_s"):
        assert key in doc
    assert doc["min_iabs"] == 6
    assert len(doc["types"]) == 2**5 - 1  # occiput, forehead, temple, chin, neck
    assert [c["count"] for c in doc["certificate"]["counts"]][:5] == [1, 2, 3, 4, 5]
    assert all(c["bound"] for c in doc["certificate"]["counts"][:5])
    assert len(doc["best"]) == 2
    for b in doc["best"]:
        assert set(b) >= {"sites", "metrics", "file"} and len(b["sites"]) == 6
        assert Path(b["file"]).is_file()
    assert "sized" in doc["best"][0] and "sized" not in doc["best"][1]
    for f in ("index.html", "report.md", "metrics.json", "pareto.png", "layout-rank1.png"):
        assert (out / f).is_file(), f
    md = (out / "report.md").read_text()
    for heading in (
        "## Type synthesis",
        "## Number synthesis and certificate",
        "## Quality vs IAB count",
        "## Ranked layouts (6 IABs)",
        "## Size synthesis",
    ):
        assert heading in md
    assert json.loads((out / "metrics.json").read_text())["min_iabs"] == 6
    # the size-synthesis table shows the sized ring stiffness and pressure range of the record
    sized_rec = doc["best"][0]["sized"]
    assert "| ring C4, MPa | pressure range, kPa |" in md
    lo, hi = sized_rec["pressure_min_kpa"], sized_rec["pressure_max_kpa"]
    want = (
        ("as set" if lo is None else f"{lo:.2f}")
        + " – "
        + ("as set" if hi is None else f"{hi:.1f}")
    )
    assert want in md

    # the ranked layouts load unchanged as layouts, with the chosen sites and sizes
    from iabcli.layout import load_layout
    from iabcli.layout.model import build_mechanism

    first = load_layout(doc["best"][0]["file"])
    assert [i.id for i in first.layout.iabs] == doc["best"][0]["sites"]
    assert [i.valve for i in first.layout.iabs] == list(range(6))
    mech = build_mechanism(first)
    assert mech.n == 6
    sized = load_layout(doc["best"][0]["sized"]["file"])
    radii = [sized.layout.iab_types[i.type].radius_m for i in sized.layout.iabs]
    np.testing.assert_allclose(
        radii, np.array(doc["best"][0]["sized"]["radius_mm"]) / 1e3, atol=1e-6
    )
    check = runner.invoke(app, ["check", doc["best"][0]["file"], doc["best"][0]["sized"]["file"]])
    assert check.exit_code == 0, check.output


def test_default_is_the_bundled_set_and_summary(tmp_path, monkeypatch):
    small = _candidates(tmp_path, name="bundled-stand-in")
    import iabcli.bundled as bundled

    monkeypatch.setattr(bundled, "default_candidates", lambda: small)
    monkeypatch.chdir(tmp_path)
    res = runner.invoke(app, ["synth", "-j", "2", "--size-top", "0"])
    assert res.exit_code == 0, res.output
    assert (
        "The smallest number of IABs passing the screening tests (DOFs, hold, quality) is 6."
        in res.stdout
    )
    # the clinical verdict: "meets the requirements" only when every requirement passes
    assert "clinical requirements" in res.stdout
    # a 3 psi floor presses the skin with 20.7 kPa: no design can meet the 10 kPa limit
    assert "no design meets the requirements; best (" in res.stdout
    assert "a skin-pressure limit of" in res.stdout
    assert "rank 1:" in res.stdout
    assert (tmp_path / "reports" / "synth-bundled-stand-in" / "index.html").is_file()
    # the progress bar (with an ETA) goes to stderr, never to stdout
    assert "ETA" in res.stderr and "ETA" not in res.stdout


def test_sphere_report_says_rotation_is_not_controllable(tmp_path):
    d = yaml.safe_load(HEAD24.read_text())
    d["head"]["semi_axes"] = ["9 cm", "9 cm", "9 cm"]
    # sites on the sphere, pushing along its radii (every normal through the centre)
    sites = []
    for s in d["sites"]:
        if s["id"] not in TEN:
            continue
        u = -np.array(s["axis"], float)
        mount = u * 0.1
        sites.append(
            dict(
                s, mount=[f"{v * 1e3:.4f} mm" for v in mount], axis=[round(float(v), 8) for v in -u]
            )
        )
    path = _candidates(
        tmp_path, name="sphere", head=d["head"], sites=sites, requirements={"hold": "none"}
    )
    res = runner.invoke(
        app,
        [
            "synth",
            str(path),
            "-j",
            "1",
            "-o",
            str(tmp_path / "r"),
            "--json",
            "-q",
            "--size-top",
            "0",
        ],
    )
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert doc["min_iabs"] is None and doc["best"] == []
    assert "span only 3 directions" in doc["certificate"]["global_bound"]
    md = (tmp_path / "r" / "report.md").read_text()
    sentence = md[md.index("Not controllable by any number of IABs at these sites:") :].split("\n")[
        0
    ]
    assert sentence.endswith(
        "rotation about x (left–right axis); rotation about y (superior axis); "
        "rotation about z (anterior axis)."
    )


def test_bad_options_and_files(tmp_path):
    cand = _candidates(tmp_path)
    res = runner.invoke(app, ["synth", str(cand), "--workers", "0"])
    assert res.exit_code == 2
    assert res.stderr.strip() == "--workers: must be at least 1 (got 0)"
    res = runner.invoke(app, ["synth", str(cand), "--size-top", "-1"])
    assert res.exit_code == 2
    assert res.stderr.strip() == "--size-top: must not be negative (got -1)"
    res = runner.invoke(app, ["synth", str(cand), "--size-evaluations", "0"])
    assert res.exit_code == 2
    assert res.stderr.strip() == "--size-evaluations: must be at least 1 (got 0)"
    text = cand.read_text().replace("region: chin", "region: elbow", 1)
    bad = tmp_path / "bad.yaml"
    bad.write_text(text)
    line = next(i for i, s in enumerate(text.splitlines(), 1) if "region: elbow" in s)
    res = runner.invoke(app, ["synth", str(bad), "-q"])
    assert res.exit_code == 2
    assert res.stderr.startswith(f"{bad}:{line}: ")
    assert "unknown region 'elbow'" in res.stderr and "Traceback" not in res.stderr
    assert not (tmp_path / "reports").exists()


def test_a_bad_file_is_one_line_before_any_progress(tmp_path):
    # without -q the progress display is on: the file is read and refused before it opens, so
    # stderr holds exactly the one located line (no blank line of an empty display before it)
    bad = _candidates(tmp_path, name="bad", keep=-1)
    line = next(i for i, s in enumerate(bad.read_text().splitlines(), 1) if s.startswith("keep:"))
    res = runner.invoke(app, ["synth", str(bad), "-o", str(tmp_path / "out")])
    assert res.exit_code == 2
    assert res.stdout == ""
    assert res.stderr == f"{bad}:{line}: keep: out of range (got -1, expected >= 1)\n"
    assert not (tmp_path / "out").exists()


def test_site_outside_the_actuator_model_names_its_line(tmp_path, monkeypatch):
    import iabcli.layout.model as model

    class Narrow(AnalyticDomeActuator):
        def normal_force_n(self, p, s):
            if np.any(np.asarray(p) > 50e3):
                raise ValueError("pressure outside the table")
            return super().normal_force_n(p, s)

    monkeypatch.setattr(model, "make_actuator", lambda t, m, *a, **k: Narrow())
    cand = _candidates(tmp_path)
    res = runner.invoke(app, ["synth", str(cand), "-q", "-o", str(tmp_path / "x")])
    assert res.exit_code == 2
    line = next(i for i, s in enumerate(cand.read_text().splitlines(), 1) if "mount:" in s)
    assert res.stderr.startswith(
        f"{cand}:{line}: sites[0].mount: site 'neck-high-L': actuator model fails at 103.4 kPa"
    )
    assert not (tmp_path / "x").exists()


def test_dask_option_gives_the_same_answer(tmp_path, json_run):
    distributed = pytest.importorskip("distributed")
    cand, _out, local_stdout = json_run  # the same command in-process (-j 1)
    args = [str(cand), *JSON_ARGS]
    with distributed.LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=False,
        protocol="tcp://",
        host="127.0.0.1",
        dashboard_address=None,
    ) as cluster:
        res = runner.invoke(
            app, ["synth", *args, "--dask", cluster.scheduler_address, "-o", str(tmp_path / "b")]
        )
    assert res.exit_code == 0, res.output
    a, b = json.loads(local_stdout), json.loads(res.stdout)
    assert b["executor"].startswith("Dask cluster at tcp://127.0.0.1:")
    assert a["min_iabs"] == b["min_iabs"] and a["certificate"] == b["certificate"]
    assert [x["sites"] for x in a["best"]] == [x["sites"] for x in b["best"]]
    assert [x["metrics"] for x in a["best"]] == [x["metrics"] for x in b["best"]]
