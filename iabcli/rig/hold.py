"""Beam-hold hook: a gating signal for the treatment machine, as rigid positioners give the linac.

The beam is permitted only while the run plays the schedule and every measured pressure is within
the hold tolerance of its command. The signal is a state machine that starts in HOLD and emits one
line per transition (on stdout, flushed at once), and optionally runs a command::

    IAB-BEAM HOLD t_s=0.000 wall=2026-12-12T01:02:03.456789Z reason=start
    IAB-BEAM RESUME t_s=0.812 wall=2026-12-12T01:02:04.268789Z
    IAB-BEAM HOLD t_s=3.140 wall=2026-12-12T01:02:06.596789Z reason=tolerance iab=temple-L channel=4 error_kpa=1.31
    IAB-BEAM HOLD t_s=9.990 wall=... reason=fault detail=link
    IAB-BEAM HOLD t_s=10.00 wall=... reason=end

Fields after the state are ``key=value`` with no spaces in values; consumers must ignore keys
they do not know. ``reason`` is one of ``start``, ``tolerance``, ``fault``, ``end``.
"""

from __future__ import annotations

import contextlib
import enum
import os
import shlex
import subprocess
import sys
from collections.abc import Callable
from typing import Any, TextIO

from .runlog import wall_iso


class BeamState(enum.StrEnum):
    """The gating signal's states."""

    HOLD = "HOLD"
    RESUME = "RESUME"


class HoldReason(enum.StrEnum):
    """Why the beam is held."""

    START = "start"
    TOLERANCE = "tolerance"
    FAULT = "fault"
    END = "end"


HOLD = BeamState.HOLD
RESUME = BeamState.RESUME
PREFIX = "IAB-BEAM"


def _value(v: object) -> str:
    text = f"{v:.4g}" if isinstance(v, float) else str(v)
    return text.replace(" ", "_") or "-"


def format_hold_line(state: str, t_s: float, wall: str, **fields: object) -> str:
    parts = [PREFIX, state, f"t_s={t_s:.3f}", f"wall={wall}"]
    parts += [f"{k}={_value(v)}" for k, v in fields.items() if v is not None]
    return " ".join(parts)


def parse_hold_line(line: str) -> dict[str, object]:
    """Inverse of :func:`format_hold_line`: ``{"state": ..., "t_s": ..., key: value...}``."""
    tokens = line.strip().split(" ")
    if len(tokens) < 4 or tokens[0] != PREFIX or tokens[1] not in (HOLD, RESUME):
        raise ValueError(f"not a beam-hold line: {line!r}")
    out: dict[str, object] = {"state": tokens[1]}
    for tok in tokens[2:]:
        k, sep, v = tok.partition("=")
        if not sep:
            raise ValueError(f"bad field {tok!r} in beam-hold line")
        out[k] = float(v) if k == "t_s" else v
    return out


class BeamHold:
    """Emit HOLD/RESUME transitions.

    Parameters
    ----------
    stream
        Where lines go (``sys.stdout``); ``None`` prints nothing.
    command
        Shell-style command run (without a shell, not waited for) at every transition, with
        ``IAB_BEAM_STATE`` (HOLD/RESUME), ``IAB_BEAM_REASON`` and ``IAB_BEAM_T_S`` in its
        environment. It must return quickly; it is never allowed to delay the playback.
    on_line
        Called with each line (the runner logs it).
    """

    def __init__(
        self,
        stream: TextIO | None = None,
        command: str | None = None,
        on_line: Callable[[str, dict[str, Any]], object] | None = None,
    ) -> None:
        self.stream = stream
        self.argv = shlex.split(command) if command else None
        self.on_line = on_line
        self.state: str | None = None
        self.lines: list[str] = []
        self._children: list[subprocess.Popen[bytes]] = []
        self.command_errors: list[str] = []

    @property
    def held(self) -> bool:
        return self.state != RESUME

    def _emit(self, state: str, t_s: float, **fields: object) -> None:
        line = format_hold_line(state, t_s, wall_iso(), **fields)
        self.state = state
        self.lines.append(line)
        if self.stream is not None:
            self.stream.write(line + "\n")
            self.stream.flush()
        if self.on_line is not None:
            self.on_line(line, {"state": state, **fields})
        if self.argv:
            env = dict(
                os.environ,
                IAB_BEAM_STATE=state,
                IAB_BEAM_REASON=str(fields.get("reason", "")),
                IAB_BEAM_T_S=f"{t_s:.3f}",
            )
            try:
                self._children.append(
                    subprocess.Popen(
                        self.argv, env=env, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL
                    )
                )
            except OSError as exc:
                self.command_errors.append(f"{self.argv[0]}: {exc.strerror}")
                print(f"iab: hold command failed: {self.argv[0]}: {exc.strerror}", file=sys.stderr)
        self._children = [c for c in self._children if c.poll() is None]

    def hold(self, t_s: float, reason: str, **fields: object) -> None:
        if self.state != HOLD:
            self._emit(HOLD, t_s, reason=reason, **fields)

    def resume(self, t_s: float) -> None:
        if self.state != RESUME:
            self._emit(RESUME, t_s)

    def close(self, timeout_s: float = 5.0) -> None:
        for c in self._children:
            with contextlib.suppress(subprocess.TimeoutExpired):
                c.wait(timeout=timeout_s)
