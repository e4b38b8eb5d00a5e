"""The run log: records, exclusive creation, fsync'd commands, line-by-line parsing."""

import os

os.environ.setdefault("MPLBACKEND", "Agg")

import json
import math

import pytest

from iabcli.errors import InputError
from iabcli.rig.runlog import RunLog, read_runlog, wall_iso


def test_records_carry_index_and_both_clocks(tmp_path):
    ticks = iter([10.0, 10.5, 11.25])
    path = tmp_path / "run.jsonl"
    with RunLog(path, clock=lambda: next(ticks)) as log:
        log.write("command", sync=True, seq=1, frame="$1 READ*0000")
        log.write("ack", seq=1, measured_pa=[1.0, math.nan])
    recs = read_runlog(path)
    assert [r["n"] for r in recs] == [0, 1]
    assert recs[0]["t_mono"] == 10.5 and recs[0]["t_run"] == 0.5 and recs[1]["t_run"] == 1.25
    assert recs[1]["measured_pa"] == [1.0, None]  # NaN is not JSON: null
    assert recs[0]["t_wall"].endswith("Z") and "T" in recs[0]["t_wall"]


def test_existing_log_is_refused(tmp_path):
    path = tmp_path / "run.jsonl"
    path.write_text("old\n")
    with pytest.raises(InputError) as exc:
        RunLog(path)
    assert (
        exc.value.one_line()
        == f"{path}: log file exists (expected a new file: run logs are never overwritten)"
    )
    assert path.read_text() == "old\n"


def test_records_are_on_disk_as_soon_as_written(tmp_path):
    path = tmp_path / "run.jsonl"
    log = RunLog(path)
    log.write("command", sync=True, seq=3)
    # another reader sees the complete record before the log is closed
    assert json.loads(path.read_text())["seq"] == 3
    log.close()


def test_truncated_or_bad_lines_are_located(tmp_path):
    path = tmp_path / "cut.jsonl"
    path.write_text('{"event":"start"}\n{"event":"comm')
    with pytest.raises(InputError, match=r"cut.jsonl:2: truncated record"):
        read_runlog(path)
    path.write_text('{"event":"start"}\n[1]\n')
    with pytest.raises(InputError, match=r":2: expected a JSON object with an 'event'"):
        read_runlog(path)


def test_in_memory_log_for_dry_runs():
    log = RunLog(None)
    log.write("x", a=1)
    assert log.records[0]["a"] == 1


def test_wall_iso_format():
    assert wall_iso(0.0) == "1970-01-01T00:00:00.000000Z"


def test_open_run_log_writes_the_start_record_fsynced(tmp_path):
    from iabcli.rig.runlog import open_run_log

    log = open_run_log(tmp_path / "r.jsonl", {"rows": 3})
    log.close()
    recs = read_runlog(tmp_path / "r.jsonl")
    assert [r["event"] for r in recs] == ["start"] and recs[0]["rows"] == 3


def test_open_run_log_refuses_too_little_free_space(tmp_path):
    from iabcli.rig.runlog import LogFileError, open_run_log

    with pytest.raises(LogFileError, match=r"not enough free space for the run log"):
        open_run_log(tmp_path / "r.jsonl", {}, min_free_bytes=1 << 62)
    assert not (tmp_path / "r.jsonl").exists()  # the refused log is not left behind
    assert [r["event"] for r in read_runlog(open_run_log(tmp_path / "r.jsonl", {}).path)] == [
        "start"
    ]  # so the same --log works once there is room


def test_open_run_log_refuses_a_log_that_cannot_take_its_first_record(tmp_path, monkeypatch):
    from iabcli.rig.runlog import LogFileError, open_run_log

    def full(self, event, **kw):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(RunLog, "write", full)
    with pytest.raises(LogFileError) as exc:
        open_run_log(tmp_path / "r.jsonl", {})
    assert exc.value.one_line() == (
        f"{tmp_path / 'r.jsonl'}: cannot write the run log (No space left on device); "
        "nothing was sent"
    )
    assert not (tmp_path / "r.jsonl").exists()


def test_discard_leaves_a_file_that_replaced_the_log_alone(tmp_path):
    log = RunLog(tmp_path / "r.jsonl")
    (tmp_path / "r.jsonl").unlink()
    (tmp_path / "r.jsonl").write_text("the user's\n")
    log.discard()
    assert (tmp_path / "r.jsonl").read_text() == "the user's\n"


def test_a_record_the_disk_cannot_take_is_cut_off_and_the_log_stays_readable(tmp_path):
    import errno

    log = RunLog(tmp_path / "r.jsonl")
    log.write("start", sync=True)

    class Full:  # the file system takes 10 bytes of the next record, then is full
        def __init__(self, fh):
            self.fh, self.left = fh, 10

        def write(self, data):
            if self.left == 0:
                raise OSError(errno.ENOSPC, "No space left on device")
            n = self.fh.write(bytes(data[: self.left]))
            self.left -= n
            return n

        def fileno(self):
            return self.fh.fileno()

    real = log._fh
    log._fh = Full(real)
    with pytest.raises(OSError, match="No space"):
        log.write("command", frame="$2 SET 1 2 3*00")
    log._fh = real
    assert [r["event"] for r in read_runlog(tmp_path / "r.jsonl")] == ["start"]
    log.write("summary", sync=True)  # room again: the log goes on from the last whole record
    log.close()
    assert [r["event"] for r in read_runlog(tmp_path / "r.jsonl")] == ["start", "summary"]


def test_close_never_raises(tmp_path):
    log = RunLog(tmp_path / "r.jsonl")
    log.write("start")
    log._fh.close()  # the file is gone underneath: flush/fsync fail
    log.close()
    log.close()
