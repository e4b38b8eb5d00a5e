"""Benchmark: paced playback of a 100 Hz schedule to the simulated rig over a TCP socket, with
protocol v2 authentication on (every frame MAC'd, both directions).

Measures, in one run and against the same ``iab rig serve`` process:

* ours     -- ``iabcli.rig.runner.run_session``: authenticated session, deadline pacing on
              ``time.monotonic`` (sleep to within 1.5 ms, then spin), every command fsync'd to a
              run log file ahead of its deadline, readback checks, heartbeats (``--realtime``:
              also at SCHED_FIFO);
* baseline -- the naive loop most rig scripts use: send, wait for the ACK, ``time.sleep(dt)``
              (same authenticated session).

Reported for both: frames per second, send-time jitter against the schedule (|t_sent - t_due|:
p50 / p99 / max) and inter-frame interval error (|interval - dt|: p99). Plus the link's capacity
(back-to-back SET round trips per second, unpaced) and the cost of the MAC per frame exchange
(a SET encoded and its ACK verified) against CRC-only framing of the same frames, measured in the
same run. Target: p99 jitter <= 2 ms at 100 Hz.

    python benchmarks/bench_rig.py [--duration 60] [--rate 100] [--layout mechanisms/paper-8iab.yaml] [--realtime]
                                   [--rig pty]

``--rig pty`` runs the same measurements against ``iab rig serve --firmware``: the reference
firmware's own controller behind a pseudo-terminal, driven through pyserial as a board would be.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from iabcli.layout import load_layout  # noqa: E402
from iabcli.layout.schedule import read_schedule, write_schedule  # noqa: E402
from iabcli.rig import protocol as P  # noqa: E402
from iabcli.rig.driver import RigSession, open_session  # noqa: E402
from iabcli.rig.keyfile import create_key  # noqa: E402
from iabcli.rig.runlog import RunLog  # noqa: E402
from iabcli.rig.runner import RunOptions, build_plan, run_session, session_limits  # noqa: E402
from iabcli.rig.transport import open_transport  # noqa: E402

KEY: bytes = b""
RIG_CMD = (sys.executable, "-m", "iabcli", "rig", "serve", "--watchdog", "500 ms")


def start_rig(key_file: Path, firmware: bool = False) -> tuple[subprocess.Popen, str]:
    proc = subprocess.Popen(
        [*RIG_CMD, *(["--firmware"] if firmware else []), "--key-file", str(key_file)],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        cwd=REPO,
    )
    url = proc.stdout.readline().decode().strip()
    if not url.startswith("/dev/" if firmware else "socket://"):
        proc.kill()
        raise SystemExit(f"rig serve did not print a URL (got {url!r})")
    return proc, url


def make_schedule(loaded, duration_s: float, rate_hz: float, folder: Path):
    L = loaded.layout
    ids = [i.id for i in L.iabs]
    t = np.arange(0.0, duration_s, 1.0 / rate_hz)
    mid = 0.5 * (L.pressure.min_pa + L.pressure.max_pa)
    amp = 0.25 * (L.pressure.max_pa - L.pressure.min_pa)
    f = min(0.2, 0.5 * L.pressure.max_rate_pa_s / (2 * np.pi * amp))  # keep within the rate limit
    phase = np.linspace(0, 2 * np.pi, len(ids), endpoint=False)
    p = mid + amp * np.sin(2 * np.pi * f * t[:, None] + phase[None, :])
    path = write_schedule(folder / "bench.csv", L.name, loaded.sha256, t, ids, p)
    return read_schedule(path, loaded)


def stats_ms(x) -> tuple[float, float, float]:
    a = 1000 * np.abs(np.asarray(x))
    return float(np.percentile(a, 50)), float(np.percentile(a, 99)), float(a.max())


def run_ours(url, loaded, sched, log_path: Path):
    transport = open_transport(url)
    log = RunLog(log_path, keep=True)  # a real file: every command fsync'd, as in a run
    session = RigSession(transport, log=log)
    try:
        summary = run_session(session, KEY, loaded, sched, log=log, options=RunOptions())
    finally:
        session.close()
        log.close()
    sets = [r for r in log.records if r["event"] == "ack" and r["verb"] == "SET"]
    due = [
        r["due_mono"]
        for r in log.records
        if r["event"] == "command" and r["verb"] == "SET" and r["attempt"] == 1
    ]
    sent = np.array([r["sent_mono"] for r in sets])
    due = np.array(due[: len(sent)])
    dt = 1.0 / RATE
    play = slice(-len(sched.t_s), None)  # the schedule proper, after the ramp-in
    return {
        "frames": summary.frames_played,
        "seconds": float(sent[-1] - sent[0]),
        "late": (sent - due)[play],
        "interval_err": np.diff(sent[play]) - dt,
        "summary": summary,
    }


def run_baseline(url, loaded, sched):
    """Send, wait for the ACK, sleep(dt): what a hand-written loop does."""
    plan = build_plan(sched, loaded)
    frames = [f for f in plan.frames if f.phase == "schedule"]
    transport = open_transport(url)
    session = open_session(transport, KEY, session_limits(loaded, plan.channels), log=RunLog(None))
    try:
        dt = 1.0 / RATE
        sent = []
        t0 = time.monotonic()
        for fr in frames:
            session.set(fr.pressures_pa)
            sent.append(session.last_sent_t)
            time.sleep(dt)
        session.vent()
    finally:
        session.close()
    sent = np.array(sent)
    due = t0 + np.array([f.t_s - frames[0].t_s for f in frames])
    return {
        "frames": len(sent),
        "seconds": float(sent[-1] - sent[0]),
        "late": sent - due,
        "interval_err": np.diff(sent) - dt,
    }


def capacity(url, loaded, n=2000) -> float:
    channels = max(int(i.valve) for i in loaded.layout.iabs) + 1
    limits = session_limits(loaded, channels)
    session = open_session(open_transport(url), KEY, limits, log=RunLog(None))
    try:
        p = [min(20000, limits.limits_pa[0])] * channels
        t = time.perf_counter()
        for _ in range(n):
            session.set(p)
        rate = n / (time.perf_counter() - t)
        session.vent()
    finally:
        session.close()
    return rate


def framing_cost(channels: int, n: int = 20000) -> dict[str, float]:
    """Per frame exchange (host: encode a SET, verify its ACK), in microseconds: the full codec
    with MACs, the same with the check replaced by a CRC-16, and the two checks alone."""
    ks = os.urandom(32)
    set_f = P.set_pressures(123456, [51234] * channels)
    ack = P.ack_status(
        123456, "SET", P.Status(98765, P.State.ACTIVE, P.VentReason.NONE, (51012.0,) * channels)
    )
    ack_wire = P.encode(ack, ks, P.Sender.RIG)[:-1]
    bodies = (set_f.body(), ack.body())

    # CRC-only framing of the same frames through the same codec: HELLO/AUTH carry a CRC, so
    # the same fields under those verbs take the identical grammar path with a CRC for the check
    set_crc = P.Frame(set_f.seq, "HELLO", set_f.fields)
    ack_crc = P.encode(P.Frame(ack.seq, "AUTH", ack.fields))[:-1]
    out = {}
    for name, fn in (
        ("mac_codec", lambda: (P.encode(set_f, ks), P.decode_line(ack_wire, ks, P.Sender.RIG))),
        ("crc_codec", lambda: (P.encode(set_crc), P.decode_line(ack_crc))),
        ("mac_only", lambda: [P.frame_mac(ks, P.Sender.HOST, b) for b in bodies]),
        ("crc_only", lambda: [b"%04X" % P.crc16(b) for b in bodies]),
    ):
        best = float("inf")
        for _ in range(5):
            t = time.perf_counter()
            for _ in range(n // 5):
                fn()
            best = min(best, (time.perf_counter() - t) / (n // 5))
        out[name] = 1e6 * best
    return out


def main() -> None:
    global RATE, KEY  # noqa: PLW0603 - the benchmark's run-wide settings
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=60.0, help="schedule length, s")
    ap.add_argument("--rate", type=float, default=100.0, help="schedule rate, Hz")
    ap.add_argument("--layout", default=str(REPO / "mechanisms" / "paper-8iab.yaml"))
    ap.add_argument(
        "--realtime",
        action="store_true",
        help="also run ours at SCHED_FIFO priority (needs privilege)",
    )
    ap.add_argument(
        "--rig",
        choices=("serve", "pty"),
        default="serve",
        help="serve: iab rig serve on TCP; pty: the reference firmware on a pty",
    )
    args = ap.parse_args()
    RATE = args.rate
    loaded = load_layout(args.layout)
    channels = max(int(i.valve) for i in loaded.layout.iabs) + 1
    cost = framing_cost(channels)
    with tempfile.TemporaryDirectory() as tmp:
        KEY, _ = create_key(Path(tmp) / "rig.key")
        sched = make_schedule(loaded, args.duration, args.rate, Path(tmp))
        proc, url = start_rig(Path(tmp) / "rig.key", firmware=args.rig == "pty")
        try:
            cap = capacity(url, loaded)
            ours = run_ours(url, loaded, sched, Path(tmp) / "run.jsonl")
            if args.realtime:
                # the simulated rig stands in for a separate microcontroller: it must not lose the
                # CPU to the host either, so it runs at real-time priority too
                for tid in os.listdir(f"/proc/{proc.pid}/task"):  # every thread of the rig
                    os.sched_setscheduler(int(tid), os.SCHED_FIFO, os.sched_param(10))
                os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(10))
                ours_rt = run_ours(url, loaded, sched, Path(tmp) / "run-rt.jsonl")
                os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
            base = run_baseline(url, loaded, sched)
        finally:
            proc.terminate()
            proc.wait(timeout=10)
    print(
        f"schedule: {len(sched.t_s)} rows x {len(sched.ids)} IABs at {args.rate:g} Hz over {args.duration:g} s; "
        + (
            f"rig: iab rig serve --firmware (the firmware's controller) on the pty {url}"
            if args.rig == "pty"
            else f"rig: iab rig serve over {url.split('//')[0]}// loopback"
        )
    )
    print(f"link capacity (unpaced authenticated SET round trips): {cap:,.0f} frames/s")
    print(
        f"framing cost per exchange ({channels}-channel SET out + its ACK in), host side: "
        f"MAC'd codec {cost['mac_codec']:.1f} us vs CRC-only {cost['crc_codec']:.1f} us "
        f"(MAC cost {cost['mac_codec'] - cost['crc_codec']:+.1f} us per frame exchange, "
        f"{100 * (cost['mac_codec'] - cost['crc_codec']) * 1e-6 * RATE:.3f} % of a "
        f"{1000 / RATE:g} ms period); checks alone: HMAC-SHA256 x2 {cost['mac_only']:.1f} us, "
        f"CRC-16 x2 {cost['crc_only']:.1f} us"
    )
    rows = []
    runs = [("ours (deadline + spin)", ours), ("baseline (sleep(dt))", base)]
    if args.realtime:
        runs.append(("ours, SCHED_FIFO", ours_rt))
    for name, r in runs:
        p50, p99, mx = stats_ms(r["late"])
        _, ip99, _ = stats_ms(r["interval_err"])
        fps = (r["frames"] - 1) / r["seconds"]
        rows.append((name, fps, p50, p99, mx, ip99))
        print(
            f"{name:<24} {fps:8.2f} frames/s   jitter p50 {p50:7.3f} ms  p99 {p99:8.3f} ms  "
            f"max {mx:9.3f} ms   interval err p99 {ip99:7.3f} ms"
        )
    s = ours["summary"]
    print(
        f"ours: {s.frames_played} frames, {s.retries} retries, {s.crc_errors} CRC/MAC errors, "
        f"{s.frames_skipped} skipped, vent confirmed: {s.vent_confirmed}"
    )
    print(
        f"ratio baseline/ours: p99 jitter x{rows[1][3] / max(rows[0][3], 1e-9):,.0f}, "
        f"interval p99 x{rows[1][5] / max(rows[0][5], 1e-9):,.1f}"
    )
    for name, _, _, p99, _, _ in rows:
        if name.startswith("ours"):
            print(
                f"target p99 jitter <= 2 ms, {name}: {'met' if p99 <= 2.0 else 'NOT met'} ({p99:.3f} ms)"
            )


RATE = 100.0

if __name__ == "__main__":
    main()
