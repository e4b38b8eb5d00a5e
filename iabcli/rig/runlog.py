"""The run log: one JSON object per line, append-only, fsync'd where it matters.

Every record carries ``n`` (its 0-based index in the file), ``event``, ``t_mono`` (seconds of
``time.monotonic()`` on the host), ``t_run`` (seconds since the run started, same clock) and
``t_wall`` (UTC wall-clock time, ISO 8601 with microseconds). Commands are written and fsync'd
*before* their bytes go to the rig, so a crash or power loss can lose an acknowledgement but
never the record of a command that may have reached the valves.

Unlike every other output of ``iab`` the log is not written atomically (temp file + rename): it
must survive the process dying mid-run, so it is created exclusively (never overwriting an older
log) and grows record by record.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import time
from collections.abc import Callable, Iterator
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, BinaryIO

from ..errors import InputError

EVENTS = (
    "start",
    "handshake",
    "plan",
    "precheck",
    "command",
    "ack",
    "nak",
    "timeout",
    "frame_error",
    "stale_reply",
    "link_error",
    "readback",
    "hold",
    "fault",
    "vent",
    "summary",
    "challenge",
)


class LogFileError(InputError):
    """The run log cannot be created or written before the run (nothing was sent)."""


def wall_iso(t: float | None = None) -> str:
    """UTC time ``t`` (``time.time()`` seconds; now by default) as ISO 8601 with a ``Z``."""
    t = time.time() if t is None else t
    return datetime.fromtimestamp(t, tz=UTC).strftime("%Y-%m-%dT%H:%M:%S.%fZ")


def _clean(obj: Any) -> Any:
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if hasattr(obj, "tolist"):
        return _clean(obj.tolist())
    return obj


class RunLog:
    """Append-only JSONL log.

    Parameters
    ----------
    path
        The log file; must not exist (``None``: keep the records in memory only, for dry runs
        and tests).
    clock
        Monotonic clock (``time.monotonic``).

    Raises
    ------
    InputError
        If ``path`` exists or cannot be created (no key: the caller names its option).
    """

    def __init__(
        self,
        path: str | os.PathLike[str] | None,
        *,
        clock: Callable[[], float] = time.monotonic,
        keep: bool = False,
    ) -> None:
        self.path = Path(path) if path is not None else None
        self.clock = clock
        self.t0 = clock()
        self.count = 0
        self.records: list[dict[str, Any]] | None = [] if (keep or path is None) else None
        self._fh: BinaryIO | None = None
        self._size = 0  # bytes of complete records in the file
        if self.path is not None:
            try:
                self.path.parent.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                # FileExistsError here: something that is not a folder is in the log's way
                why = (
                    "a part of its folder path is not a folder"
                    if isinstance(exc, FileExistsError)
                    else exc.strerror
                )
                raise LogFileError(f"cannot create log file ({why})", file=str(self.path)) from None
            try:
                # unbuffered: a record is on its way to the disk when write() returns, and a
                # failed one can be cut off again (see write)
                self._fh = open(self.path, "xb", buffering=0)  # noqa: SIM115 - whole run
            except FileExistsError:
                raise LogFileError(
                    "log file exists (expected a new file: run logs are never overwritten)",
                    file=str(self.path),
                ) from None
            except OSError as exc:
                raise LogFileError(
                    f"cannot create log file ({exc.strerror})", file=str(self.path)
                ) from None

    def write(self, event: str, *, sync: bool = False, **fields: Any) -> dict[str, Any]:
        """Append one record; with ``sync`` it is on disk (fsync) when this returns."""
        now = self.clock()
        rec = {
            "n": self.count,
            "event": event,
            "t_mono": round(now, 6),
            "t_run": round(now - self.t0, 6),
            "t_wall": wall_iso(),
        }
        rec.update(_clean(fields))
        self.count += 1
        if self.records is not None:
            self.records.append(rec)
        if self._fh is not None:
            data = json.dumps(rec, separators=(",", ":"), allow_nan=False).encode() + b"\n"
            try:
                view = memoryview(data)
                while view:  # a raw write may be short (the disk filling up)
                    view = view[self._fh.write(view) or 0 :]
                if sync:
                    os.fsync(self._fh.fileno())
            except OSError:
                # a full disk mid-record: cut the partial record off again, so the log stays a
                # sequence of complete records (readable by read_runlog), then report
                with contextlib.suppress(OSError, ValueError):
                    os.ftruncate(self._fh.fileno(), self._size)
                    os.lseek(self._fh.fileno(), self._size, os.SEEK_SET)
                raise
            self._size += len(data)
        return rec

    def sync(self) -> None:
        if self._fh is not None:
            self._fh.flush()
            os.fsync(self._fh.fileno())

    def close(self) -> None:
        """Flush, fsync and close; never raises (a full disk was already reported by a write)."""
        fh, self._fh = self._fh, None
        if fh is not None:
            with contextlib.suppress(OSError, ValueError):
                fh.flush()
                os.fsync(fh.fileno())
            with contextlib.suppress(OSError, ValueError):
                fh.close()

    def discard(self) -> None:
        """Close and remove the file this log created (a log refused before the run, so that
        the same ``--log`` works once the cause is fixed); a file that is no longer the one it
        created (replaced underneath) is left alone."""
        fh, self._fh = self._fh, None
        if fh is None or self.path is None:
            return
        with contextlib.suppress(OSError, ValueError):
            ours = os.fstat(fh.fileno())
            there = os.lstat(self.path)
            if (ours.st_dev, ours.st_ino) == (there.st_dev, there.st_ino):
                self.path.unlink()
        with contextlib.suppress(OSError, ValueError):
            fh.close()

    def __enter__(self) -> RunLog:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def open_run_log(
    path: str | os.PathLike[str], header: dict[str, Any], *, min_free_bytes: int = 1 << 20
) -> RunLog:
    """Create the run log and write its ``start`` record, fsync'd: a log that cannot be created,
    lacks ``min_free_bytes`` of free space or cannot take its first record is refused before
    anything is sent to the rig.

    Raises
    ------
    InputError
        Naming the log file.
    """
    log = RunLog(path)
    assert log.path is not None
    try:
        st = os.statvfs(log.path.parent)
        free = st.f_bavail * st.f_frsize
        if free < min_free_bytes:
            raise LogFileError(
                f"not enough free space for the run log ({free / 1e6:.2f} MB free, the run "
                f"needs about {min_free_bytes / 1e6:.2f} MB)",
                file=str(log.path),
            )
        log.write("start", sync=True, **header)
    except InputError:
        log.discard()  # created by this call and refused: not left behind
        raise
    except OSError as exc:
        log.discard()
        raise LogFileError(
            f"cannot write the run log ({exc.strerror or exc}); nothing was sent",
            file=str(log.path),
        ) from None
    return log


def read_runlog(path: str | os.PathLike[str]) -> list[dict[str, Any]]:
    """Parse a run log line by line.

    Raises
    ------
    InputError
        ``FILE:LINE: ...`` for a line that is not a JSON object with an ``event``.
    """
    return list(iter_runlog(path))


def iter_runlog(path: str | os.PathLike[str]) -> Iterator[dict[str, Any]]:
    path = Path(path)
    try:
        fh = path.open("r", encoding="utf-8")
    except OSError as exc:
        raise InputError(f"cannot read run log ({exc.strerror})", file=str(path)) from None
    with fh:
        for lineno, line in enumerate(fh, start=1):
            if not line.endswith("\n"):
                raise InputError(
                    "truncated record (no newline: the run was cut off mid-write)",
                    file=str(path),
                    line=lineno,
                )
            try:
                rec = json.loads(line)
            except json.JSONDecodeError as exc:
                raise InputError(f"not JSON ({exc.msg})", file=str(path), line=lineno) from None
            if not isinstance(rec, dict) or "event" not in rec:
                raise InputError(
                    "expected a JSON object with an 'event'", file=str(path), line=lineno
                )
            yield rec
