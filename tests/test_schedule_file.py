"""Schedule CSV: writer/reader round trip and one exact error line per kind of bad schedule."""

import os

os.environ.setdefault("MPLBACKEND", "Agg")

import numpy as np
import pytest
from rig_fixtures import IDS, ramp_schedule, write_layout, write_sched

from iabcli.errors import InputError
from iabcli.layout.schedule import check_schedule_file, read_schedule, write_schedule


@pytest.fixture
def layout(tmp_path):
    return write_layout(tmp_path)


def test_round_trip_is_exact(tmp_path, layout):
    t, p = ramp_schedule()
    p[3, 1] += 0.123456789
    path = write_sched(tmp_path, layout, t, p)
    s = read_schedule(path, layout)
    assert s.ids == IDS and s.layout_name == "rig-test" and s.layout_sha256 == layout.sha256
    np.testing.assert_array_equal(s.t_s, t)
    np.testing.assert_allclose(s.pressures_pa, p, rtol=1e-15)
    assert s.lines[0] == 3 and s.lines[-1] == 2 + len(t)
    first = path.read_text().splitlines()[0]
    assert first == f"# layout: rig-test sha256:{layout.sha256}"


def test_reading_without_layout_checks_the_file_itself(tmp_path, layout):
    t, p = ramp_schedule()
    s = read_schedule(write_sched(tmp_path, layout, t, p))
    assert s.pressures_pa.shape == (len(t), 3)


def test_comments_and_blank_lines_are_skipped_with_line_numbers_kept(tmp_path, layout):
    path = tmp_path / "s.csv"
    path.write_text(
        f"# layout: rig-test sha256:{layout.sha256}\n# made by hand\n\nt_s,left,right,temple\n"
        "0,1,2,3\n\n# pause\n0.5,1,2,3\n"
    )
    s = read_schedule(path, layout)
    assert s.lines == (5, 8)


def bad(tmp_path, layout, body, header=None):
    path = tmp_path / "bad.csv"
    head = header if header is not None else f"# layout: rig-test sha256:{layout.sha256}"
    path.write_text(head + "\n" + body)
    with pytest.raises(InputError) as exc:
        read_schedule(path, layout)
    return exc.value.one_line().replace(str(path), "S")


def test_unknown_column(tmp_path, layout):
    assert (
        bad(tmp_path, layout, "t_s,left,right,temple,chin\n0,1,1,1,1\n")
        == "S:2: chin: unknown IAB column 'chin' (expected one of: left, right, temple)"
    )


def test_missing_and_duplicate_columns(tmp_path, layout):
    assert (
        bad(tmp_path, layout, "t_s,left,right\n0,1,1\n")
        == "S:2: temple: no column for IAB 'temple' (expected one per IAB of layout 'rig-test')"
    )
    assert (
        bad(tmp_path, layout, "t_s,left,left,temple\n0,1,1,1\n")
        == "S:2: left: duplicate column 'left' (expected each IAB once)"
    )
    assert (
        bad(tmp_path, layout, "time,left,right,temple\n0,1,1,1\n")
        == "S:2: time: first column must be 't_s' (got 'time')"
    )


def test_pressure_above_and_below_limits(tmp_path, layout):
    assert (
        bad(tmp_path, layout, "t_s,left,right,temple\n0,1,1,1\n1,1,62,1\n")
        == "S:4: right: row 2: pressure above the layout's maximum (got 62 kPa, expected <= 50 kPa)"
    )
    assert (
        bad(tmp_path, layout, "t_s,left,right,temple\n0,1,-1,1\n")
        == "S:3: right: row 1: pressure below the layout's minimum (got -1 kPa, expected >= 0 kPa)"
    )


def test_ramp_too_steep(tmp_path, layout):
    assert (
        bad(tmp_path, layout, "t_s,left,right,temple\n0,1,1,1\n0.1,1,1,12\n")
        == "S:4: temple: row 2: ramp too steep from line 3 (got 110 kPa/s, expected <= 100 kPa/s)"
    )


def test_ramp_exactly_at_the_limit_is_accepted(tmp_path, layout):
    t = np.arange(0, 0.5, 0.01)
    p = np.stack([100_000.0 * t, 0 * t, 0 * t], axis=1)  # 100 kPa/s exactly
    read_schedule(write_sched(tmp_path, layout, t, p), layout)


def test_time_going_backwards_or_repeating(tmp_path, layout):
    assert (
        bad(tmp_path, layout, "t_s,left,right,temple\n0,1,1,1\n0.5,1,1,1\n0.4,1,1,1\n")
        == "S:5: t_s: row 3: time does not increase (got t_s=0.4 after t_s=0.5 on line 4, expected > 0.5)"
    )
    assert (
        bad(tmp_path, layout, "t_s,left,right,temple\n0,1,1,1\n0,1,1,1\n")
        == "S:4: t_s: row 2: time does not increase (got t_s=0 after t_s=0 on line 3, expected > 0)"
    )


def test_hash_mismatch_and_bad_first_line(tmp_path, layout):
    other = "0" * 64
    msg = bad(
        tmp_path,
        layout,
        "t_s,left,right,temple\n0,1,1,1\n",
        header=f"# layout: rig-test sha256:{other}",
    )
    assert msg.startswith(
        "S:1: layout: schedule was made for layout 'rig-test' sha256:000000000000..., but "
    )
    assert (
        f"has sha256:{layout.sha256[:12]}... (expected the hash of the layout it was made for"
        in msg
    )
    assert (
        bad(tmp_path, layout, "t_s,left\n", header="t_s,left,right")
        == "S:1: layout: first line must be '# layout: NAME sha256:HASH' (got 't_s,left,right')"
    )


def test_non_numbers_and_wrong_field_counts(tmp_path, layout):
    assert (
        bad(tmp_path, layout, "t_s,left,right,temple\n0,1,x,1\n")
        == "S:3: right: row 1: not a number (got 'x', expected a gauge pressure in kPa)"
    )
    assert (
        bad(tmp_path, layout, "t_s,left,right,temple\n0,1,nan,1\n")
        == "S:3: right: row 1: not finite (got 'nan')"
    )
    assert (
        bad(tmp_path, layout, "t_s,left,right,temple\n0,1,1\n")
        == "S:3: temple: row 1: expected 4 values (t_s and 3 IABs), got 3"
    )
    assert bad(tmp_path, layout, "t_s,left,right,temple\n") == "S:2: t_s: no rows after the header"


def test_first_error_in_file_order_wins(tmp_path, layout):
    # row 2 is too steep, row 3 is above the limit: row 2 is reported
    assert bad(
        tmp_path, layout, "t_s,left,right,temple\n0,0,0,0\n0.01,5,0,0\n0.02,70,0,0\n"
    ).startswith("S:4: left: row 2: ramp too steep")


def test_check_schedule_file_summary(tmp_path, layout):
    t, p = ramp_schedule()
    path = write_sched(tmp_path, layout, t, p)
    text = check_schedule_file(path, layout.path)
    assert text.startswith(
        "schedule for 'rig-test': 61 rows x 3 IABs over 0.6 s, peak 27 kPa; checked against"
    )
    assert "not checked against a layout" in check_schedule_file(path)


def test_writer_refuses_bad_arguments(tmp_path, layout):
    t, p = ramp_schedule()
    with pytest.raises(ValueError):
        write_schedule(tmp_path / "x.csv", "rig-test", "abc", t, IDS, p)
    with pytest.raises(ValueError):
        write_schedule(tmp_path / "x.csv", "rig-test", layout.sha256, t[::-1], IDS, p)
    with pytest.raises(ValueError):
        write_schedule(tmp_path / "x.csv", "rig-test", layout.sha256, t, IDS, p[:, :2])
    with pytest.raises(ValueError):
        write_schedule(tmp_path / "x.csv", "rig-test", layout.sha256, t, ("a", "a", "b"), p)
    assert not (tmp_path / "x.csv").exists()


@pytest.mark.parametrize("name", ["minimal-6iab", "paper-8iab", "symmetric-12iab"])
def test_bundled_example_schedules_match_their_layouts(name):
    # fails when a bundled layout changes: rerun `python mechanisms/schedules/make_examples.py`
    from pathlib import Path

    from iabcli.layout import load_layout
    from iabcli.rig.runner import build_plan

    repo = Path(__file__).resolve().parent.parent
    loaded = load_layout(repo / "mechanisms" / f"{name}.yaml")
    s = read_schedule(repo / "mechanisms" / "schedules" / f"{name}-sway.csv", loaded)
    assert s.ids == tuple(i.id for i in loaded.layout.iabs)
    plan = build_plan(s, loaded)
    assert plan.frames[-1].phase == "schedule"
