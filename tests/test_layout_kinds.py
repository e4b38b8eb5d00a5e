"""Recognising the kind of an input file, and naming a file of the wrong kind."""

from __future__ import annotations

import pytest
from conftest import MECHANISMS, REPO

from iabcli.errors import InputError
from iabcli.layout.kinds import expect_kind, sniff_csv, sniff_yaml
from iabcli.layout.textfile import InputKind
from iabcli.layout.yamlsource import load_yaml


@pytest.mark.parametrize(
    ("path", "kind"),
    [
        (MECHANISMS / "paper-8iab.yaml", InputKind.LAYOUT),
        (MECHANISMS / "candidates" / "head-24.yaml", InputKind.CANDIDATES),
    ],
)
def test_bundled_yaml_kinds(path, kind):
    data, _ = load_yaml(path, kind=InputKind.TEXT)
    assert sniff_yaml(data) == kind


@pytest.mark.parametrize(
    ("path", "kind"),
    [
        (MECHANISMS / "trajectories" / "step.csv", InputKind.TRAJECTORY),
        (MECHANISMS / "schedules" / "paper-8iab-sway.csv", InputKind.SCHEDULE),
        (MECHANISMS / "bench" / "dome-275-bench.csv", InputKind.BENCH_CSV),
        (
            REPO / "tests" / "data" / "materials" / "ecoflex-00-30-tensile.csv",
            InputKind.TENSILE_CSV,
        ),
    ],
)
def test_bundled_csv_kinds(path, kind):
    assert sniff_csv(path.read_text()) == kind


@pytest.mark.parametrize(
    ("text", "kind"),
    [
        ("PARAMETER;INFO\nMaterial;x\n", InputKind.TENSILE_CSV),
        ("stretch,nominal_stress_kpa\n1,0\n", InputKind.TENSILE_CSV),
        ("# c\n\npressure_psi,force_n\n", InputKind.BENCH_CSV),
        ("t_ms,x_m,y_m,z_m,rx_rad,ry_rad,rz_rad\n", InputKind.TRAJECTORY),
        ("t_s,neck-L,neck-R\n0,1,1\n", InputKind.SCHEDULE),  # its '# layout:' line missing
        ("#layout: x sha256:00\n", InputKind.SCHEDULE),
        ("a,b\n", None),
        ("", None),
    ],
)
def test_csv_sniffing(text, kind):
    assert sniff_csv(text) == kind


def test_yaml_without_telling_keys_is_unknown():
    assert sniff_yaml({"name": "x", "head": {}}) is None


def test_expect_kind_names_both():
    expect_kind(None, InputKind.LAYOUT, "f")
    expect_kind(InputKind.LAYOUT, InputKind.LAYOUT, "f")
    with pytest.raises(InputError) as exc:
        expect_kind(InputKind.LAYOUT, InputKind.CANDIDATES, "f.yaml")
    assert exc.value.one_line() == (
        "f.yaml:1: this is a layout, not a candidate set (a candidate set has sites and count)"
    )
