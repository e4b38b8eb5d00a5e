"""Shared helpers of the rig tests: small layouts and schedules written in tmp_path."""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np

LAYOUT = """\
name: {name}
head:
  shape: ellipsoid
  semi_axes: [7.5 cm, 10.0 cm, 9.5 cm]
  mass: 5 kg
iab_types:
  dome:
    radius: 3.0 cm
    thickness: 2.5 mm
    material: dragon-skin-10
    ring_c4: 1.0 MPa
pressure:
  min: {min}
  max: {max}
  max_rate: {rate}
  time_constant: 50 ms
iabs:
  - id: left
    type: dome
    mount: [38.03 mm, -35.73 mm, -87.55 mm]
    axis: [-0.52649, 0.29615, 0.79693]
    valve: {v0}
  - id: right
    type: dome
    mount: [-38.03 mm, -35.73 mm, -87.55 mm]
    axis: [0.52649, 0.29615, 0.79693]
    valve: {v1}
  - id: temple
    type: dome
    mount: [83.21 mm, 20.76 mm, 8.37 mm]
    axis: [-0.98714, -0.14612, -0.06476]
    valve: {v2}
"""

IDS = ("left", "right", "temple")


def write_layout(
    tmp_path: Path,
    *,
    name="rig-test",
    min="0 kPa",
    max="50 kPa",
    rate="100 kPa/s",
    valves=(0, 2, 1),
    filename="layout.yaml",
):
    from iabcli.layout import load_layout

    path = Path(tmp_path) / filename
    path.write_text(
        LAYOUT.format(
            name=name, min=min, max=max, rate=rate, v0=valves[0], v1=valves[1], v2=valves[2]
        )
    )
    return load_layout(path)


def ramp_schedule(
    duration_s=0.6, dt=0.01, start_kpa=(10.0, 20.0, 15.0), slope_kpa_s=(10.0, -5.0, 20.0)
):
    """Times (s) and pressures (Pa, (n, 3)): straight ramps from ``start_kpa``."""
    t = np.round(np.arange(0.0, duration_s + 1e-9, dt), 9)
    p = 1000.0 * (np.asarray(start_kpa)[None, :] + t[:, None] * np.asarray(slope_kpa_s)[None, :])
    return t, p


def write_sched(tmp_path: Path, loaded, t, p, *, filename="schedule.csv", ids=IDS):
    from iabcli.layout.schedule import write_schedule

    return write_schedule(Path(tmp_path) / filename, loaded.layout.name, loaded.sha256, t, ids, p)


KEY = bytes(range(32))  # the spec's published test key


def wait_for(pred, timeout_s=3.0, poll_s=0.005):
    """True as soon as ``pred()`` holds, polling until ``timeout_s`` (then its last value)."""
    import time

    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(poll_s)
    return pred()


class FakeClock:
    """A clock that advances only when slept on (and by 2 us per look, as a real one does)."""

    def __init__(self):
        self.t = 1000.0

    def __call__(self):
        self.t += 2e-6
        return self.t

    def sleep(self, dt):
        self.t += max(dt, 1e-6)


class DirectLink:
    """A transport straight into one link of a SimRig, on a fake clock."""

    def __init__(self, rig, clock):
        self.rig, self.clock = rig, clock
        self.link = rig.open_link("direct", closeable=False, now=clock.t)
        self.closed = False

    def _take(self):
        out = self.rig.take_output().get(self.link, (b"", None))
        return out[0]

    def write(self, data):
        self.rig.receive(self.link, data, self.clock.t)

    def read(self, timeout_s):
        self.rig.service(self.clock.t)
        out = self._take()
        if not out:
            self.clock.t += timeout_s
            self.rig.service(self.clock.t)
            out = self._take()
        return out

    def close(self):
        self.closed = True


def frame_body(raw):
    """(seq, verb, fields) of a raw frame line, without checking its CRC/MAC."""
    tokens = raw.rstrip(b"\r\n")[1:].rsplit(b"*", 1)[0].decode().split(" ")
    return int(tokens[0]), tokens[1], tokens[2:]


# -- real ``iab`` processes without the interpreter start-up ---------------------------------

# What ``python -m iabcli run-schedule`` imports before it does anything (about 1.3 s of CPU:
# the layout schema pulls in the control and grasp packages, and cvxpy). A forkserver imports
# it once; each process forked from it is a real process (own pid, signals, sockets, exit code)
# that starts in milliseconds.
_PRELOAD = ["iabcli.cli", "iabcli.layout", "iabcli.rig.runner", "iabcli.rig.simrig"]


@functools.cache
def _context():
    import atexit
    import multiprocessing

    ctx = multiprocessing.get_context("forkserver")
    ctx.set_forkserver_preload(_PRELOAD)
    atexit.register(_stop_forkserver)
    return ctx


def _stop_forkserver():
    """Stop the forkserver and wait for it, so its CPU time (and its children's) is counted."""
    import contextlib
    from multiprocessing import forkserver

    with contextlib.suppress(Exception):
        forkserver._forkserver._stop()


def _run_cli(args, cwd, env, out_path, err_path, nofile):  # pragma: no cover - in the child
    import os
    import resource
    import signal
    import sys

    if nofile is not None:
        resource.setrlimit(resource.RLIMIT_NOFILE, (nofile, nofile))

    for fd, path in ((1, out_path), (2, err_path)):
        f = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
        os.dup2(f, fd)
        os.close(f)
    # as a shell starts it: default dispositions (the forkserver ignores SIGINT)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    for sig in (signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, signal.SIG_DFL)
    if cwd is not None:
        os.chdir(cwd)
    os.environ.update(env)
    sys.argv = ["iab", *args]
    from iabcli.cli import main

    main()


class IabProcess:
    """``iab ARGS`` in a real process forked from a preloaded server (see ``_PRELOAD``).

    ``subprocess.Popen``-like: ``pid``, ``send_signal``, ``poll``, ``wait``, ``returncode``,
    ``communicate`` (stdout and stderr go to files in ``tmp``, read back as bytes),
    ``readline`` (the next line of stdout, waiting for it) and ``stderr_now`` (stderr so far).
    ``nofile``: the child's RLIMIT_NOFILE.
    """

    def __init__(self, args, tmp, *, cwd=None, env=None, name="iab", nofile=None):
        import itertools

        tmp = Path(tmp)
        for i in itertools.count():
            self.out_path = tmp / f"{name}.{i}.stdout"
            if not self.out_path.exists():
                break
        self.err_path = self.out_path.with_suffix(".stderr")
        self.out_path.touch()
        self.err_path.touch()
        self._read = 0
        self._proc = _context().Process(
            target=_run_cli,
            args=([str(a) for a in args], None if cwd is None else str(cwd), dict(env or {}),
                  str(self.out_path), str(self.err_path), nofile),
        )  # fmt: skip
        self._proc.start()
        self.pid = self._proc.pid

    @property
    def returncode(self):
        return self._proc.exitcode

    def poll(self):
        return self._proc.exitcode

    def send_signal(self, sig):
        import os

        if self._proc.exitcode is None:
            os.kill(self.pid, sig)

    def wait(self, timeout=None):
        import subprocess

        self._proc.join(timeout)
        if self._proc.exitcode is None:
            raise subprocess.TimeoutExpired("iab", timeout)
        return self._proc.exitcode

    def communicate(self, timeout=None):
        self.wait(timeout)
        return self.out_path.read_bytes(), self.err_path.read_bytes()

    def stderr_now(self):
        return self.err_path.read_bytes()

    def readline(self, timeout_s=30.0):
        """The next complete line of stdout (b"" if the process ended without one)."""
        import time

        end = time.monotonic() + timeout_s
        while True:
            data = self.out_path.read_bytes()
            nl = data.find(b"\n", self._read)
            if nl >= 0:
                line, self._read = data[self._read : nl + 1], nl + 1
                return line
            if self._proc.exitcode is not None or time.monotonic() > end:
                return b""
            time.sleep(0.002)
