# ruff: noqa: UP031 - %-formatting on purpose: MicroPython ports differ in f-string support
"""Rig protocol v2, controller side: handshake, sessions, limits, watchdog and every vent.

Normative text: ``docs/rig-protocol.md`` (section numbers below refer to it). The controller owns
no I/O: the board's main loop (``main.py``) or the host's pty runner (``iabfw_host.ptyrig``) feed
it bytes with :meth:`Controller.receive`, call :meth:`Controller.step` every control cycle, send
what :meth:`Controller.take_output` returns and report a closed link with
:meth:`Controller.link_closed`. Commands and the control cycle run in the same loop, so a vent
can never interleave with a half-applied SET; a hung loop is caught by the hardware watchdog
(``machine.WDT``), whose reset vents (normally-open exhaust valves, ``boot.py`` vents first).

Safety rules implemented here, each before anything else happens:

- nothing but a fresh CHALLENGE is ever sent to an unauthenticated peer, whether or not a
  session is active (a decoy then, §5, §7.1); a key holder gets ``NAK AUTH BUSY`` (§7.2);
- a session is bound to its link and ends, vented, on close, silence, a new HELLO (§9.1);
- SET values above ``min(rig limit, session limit)`` are refused; setpoints are slewed at
  ``min(rig rate, session rate)`` (§7.3, §8.2);
- measured pressure above limit + margin for longer than 50 ms vents, latched (§9.4);
- a sensor failure while ACTIVE vents (reason SENSOR);
- every vent is logged (``log`` callback) before the valves move.
"""

from . import FIRMWARE_ID
from .codec import (
    DIR_HOST,
    DIR_RIG,
    Hmac,
    LineBuffer,
    auth_tag,
    encode,
    equal_ct,
    hex_upper,
    is_hexu,
    parse_int,
    parse_integer,
    session_key,
    split_line,
    verify,
)
from .compat import ticks_add, ticks_diff, urandom

IDLE = "IDLE"
ACTIVE = "ACTIVE"
VENTED = "VENTED"

# vent reasons (§9.3): a closed set
HOST = "HOST"
WATCHDOG = "WATCHDOG"
LINK = "LINK"
OVERPRESSURE = "OVERPRESSURE"
SENSOR = "SENSOR"
BOOT = "BOOT"
NEWSESSION = "NEWSESSION"
REASONS = (HOST, WATCHDOG, LINK, OVERPRESSURE, SENSOR, BOOT, NEWSESSION)
SESSION_ENDING = (WATCHDOG, LINK, NEWSESSION, BOOT)

MAX_PRESSURE = 999999
MAX_RATE = 99999999
MAX_BAD_AUTH = 3


class Link:
    """One byte stream to a host: its line buffer, pending challenge and counters."""

    def __init__(self, name, closable):
        self.name = name
        self.closable = closable  # TCP-like: can be closed; a serial line cannot
        self.lines = LineBuffer()
        self.out = []
        self.challenge = None  # (rn, hello_body, issued_ticks)
        self.bad_auth = 0
        self.discarded = 0
        self.opened = None  # ticks when opened (closable links only)
        self.close_requested = False
        self.busy = None  # (AUTH body, its NAK AUTH BUSY reply), for retransmissions


class Session:
    def __init__(self, link, mac, n, eff_lim, eff_rate, auth_body, now):
        self.link = link
        self.mac = mac
        self.n = n
        self.eff_lim = eff_lim
        self.eff_rate = eff_rate
        self.last_seq = 1
        self.last_body = auth_body
        self.last_reply = None
        self.state = IDLE
        self.reason = "NONE"
        self.deadline = now
        self.target = [0.0] * n  # setpoints the host asked for, Pa
        self.command = [0.0] * n  # slewed setpoints the regulators get, Pa


class Controller:
    """The valve controller's firmware core.

    Parameters
    ----------
    hal
        The hardware (see ``hal.Hal``): ``channels``, ``read()``, ``drive(cmd, meas, n, dt_ms)``,
        ``vent()``.
    key
        The shared secret K, 32 bytes (never sent, never logged).
    limits_pa
        The rig's own per-channel limits (the relief valves' settings), Pa.
    rate_pa_s
        The rig's own slew limit, Pa/s.
    watchdog_ms
        Silence watchdog (§9.2).
    log
        ``log(now_ticks, kind, reason, detail)`` for operator-visible events; called before
        the outputs change.
    """

    def __init__(
        self,
        hal,
        key,
        limits_pa,
        rate_pa_s,
        watchdog_ms=500,
        now=0,
        boot_id=None,
        firmware=FIRMWARE_ID,
        margin_pa=5000,
        overpressure_ms=50,
        auth_timeout_ms=1000,
        log=None,
    ):
        if len(key) != 32:
            raise ValueError("the key must be 32 bytes")
        if len(limits_pa) != hal.channels:
            raise ValueError("one limit per channel")
        self.hal = hal
        self._key = Hmac(key)
        self.limits = [int(x) for x in limits_pa]
        self.rate = int(rate_pa_s)
        self.watchdog_ms = int(watchdog_ms)
        self.firmware = firmware.encode()
        self.margin = margin_pa
        self.overpressure_ms = overpressure_ms
        self.auth_timeout_ms = auth_timeout_ms
        self._log = log
        self.boot_id = boot_id if boot_id is not None else hex_upper(urandom(4)).decode()
        self.links = []
        self.session = None
        self.uptime_ms = 0
        self._last = now
        self.meas = [None] * hal.channels
        self._over_since = [None] * hal.channels
        self.frames_ok = 0  # frames that passed grammar and check (fault-injection trigger)
        self.discarded = 0
        self.vents = 0
        self.on_frame = None  # called with each verified line before it acts (host tests)
        self._vent_all(now, BOOT, "boot")

    # -- links -------------------------------------------------------------------------------

    def add_link(self, name, closable=False, now=0):
        link = Link(name, closable)
        link.opened = now if closable else None
        self.links.append(link)
        return link

    def link_closed(self, link, now):
        """The link closed, errored or half-closed (§1): a session on it ends, vented (LINK)."""
        link.challenge = None
        link.lines = LineBuffer()
        link.bad_auth = 0
        if self.session is not None and self.session.link is link:
            self._end_session(now, LINK, "link " + link.name + " closed")

    def take_output(self, link):
        if not link.out:
            return b""
        data = b"".join(link.out)
        link.out = []
        return data

    # -- logging and vents -------------------------------------------------------------------

    def _event(self, now, kind, reason="", detail=""):
        if self._log is not None:
            self._log(now, kind, reason, detail)

    def _vent_all(self, now, reason, detail=""):
        self.vents += 1
        self._event(now, "vent", reason, detail)  # log before acting
        self.hal.vent()

    def _latch(self, now, reason, detail=""):
        """Vent, latched VENTED, session kept (HOST, OVERPRESSURE, SENSOR)."""
        s = self.session
        if s.state != VENTED:
            s.state = VENTED
            s.reason = reason
            s.target = [0.0] * s.n
            s.command = [0.0] * s.n
            self._vent_all(now, reason, detail)
        else:
            self.hal.vent()

    def _end_session(self, now, reason, detail=""):
        """Vent and forget K_s and the reply cache (WATCHDOG, LINK, NEWSESSION)."""
        s = self.session
        if s.state != VENTED:
            self._vent_all(now, reason, detail)
        else:
            self._event(now, "session", reason, "ended (already vented " + s.reason + ")")
            self.hal.vent()
        self.session = None
        if s.link.closable:
            s.link.opened = now  # unauthenticated again: a new AUTH timeout starts
            if reason == WATCHDOG:
                s.link.close_requested = True

    # -- receiving ---------------------------------------------------------------------------

    def receive(self, link, data, now):
        """Bytes from ``link``; replies go to ``link.out``."""
        for line in link.lines.feed(data):
            self._on_line(link, line, now)

    def _discard(self, link):
        link.discarded += 1
        self.discarded += 1

    def _on_line(self, link, line, now):
        parts = split_line(line)
        if parts is None:
            self._discard(link)
            return
        body, tokens, check = parts
        verb = tokens[1]
        s = self.session
        mac = s.mac if (s is not None and s.link is link) else None
        if not verify(body, verb, check, mac, DIR_HOST):
            self._discard(link)
            return
        self.frames_ok += 1
        if self.on_frame is not None:
            self.on_frame(line)
        if verb == b"HELLO":
            self._on_hello(link, body, tokens, now)
        elif verb == b"AUTH":
            self._on_auth(link, body, tokens, now)
        elif verb == b"CHALLENGE":
            self._discard(link)  # a rig frame reflected back
        else:
            self._on_command(link, body, tokens, now)

    def _on_hello(self, link, body, tokens, now):
        f = tokens[2:]
        if tokens[0] != 0 or len(f) != 2 or f[0] != b"2" or len(f[1]) != 32 or not is_hexu(f[1]):
            self._discard(link)  # includes a v1 HELLO 1 ...
            return
        # while another link holds the session this is a decoy CHALLENGE, made and kept like a
        # real one (§7.1): a stranger cannot tell whether a session runs; one controller at a
        # time is enforced at AUTH, and the session is not touched here
        s = self.session
        if s is not None and s.link is link:
            self._end_session(now, NEWSESSION, "HELLO on " + link.name)
        link.busy = None
        ch = link.challenge
        if ch is not None and ch[1] == body and self._fresh(ch, now):
            rn = ch[0]  # a retransmitted HELLO gets the same CHALLENGE
        else:
            rn = hex_upper(urandom(16))
            link.challenge = (rn, body, now)
        link.out.append(encode(b"0 CHALLENGE 2 " + rn))

    def _fresh(self, challenge, now):
        return ticks_diff(now, challenge[2]) < self.auth_timeout_ms

    def _bad_auth(self, link, why, now):
        self._discard(link)
        link.bad_auth += 1
        self._event(now, "auth", "REFUSED", why + " on " + link.name)
        if link.bad_auth >= MAX_BAD_AUTH:
            link.challenge = None
            link.bad_auth = 0
            if link.closable:
                link.close_requested = True

    def _on_auth(self, link, body, tokens, now):
        s = self.session
        if s is not None and s.link is link:
            if s.last_seq == 1 and body == s.last_body and s.last_reply:
                link.out.append(s.last_reply)  # AUTH retransmission (§7.3)
                return
            self._bad_auth(link, "AUTH on the session's own link", now)
            return
        if link.busy is not None and link.busy[0] == body:
            link.out.append(link.busy[1])  # retransmission of an AUTH answered BUSY (§7.2)
            return
        ch = link.challenge
        link.challenge = None  # consumed by its first AUTH, good or bad (§7.2)
        if ch is None or not self._fresh(ch, now):
            self._bad_auth(link, "AUTH without a pending challenge", now)
            return
        f = tokens[2:]
        n = parse_int(f[0], 1, self.hal.channels) if f else None
        if tokens[0] != 1 or n is None or len(f) != n + 3:
            self._bad_auth(link, "malformed AUTH", now)
            return
        lims = []
        for i in range(n):
            v = parse_int(f[1 + i], 1, MAX_PRESSURE)
            if v is None:
                self._bad_auth(link, "malformed AUTH", now)
                return
            lims.append(v)
        rate = parse_int(f[n + 1], 1, MAX_RATE)
        tag = f[n + 2]
        prefix = body[: len(body) - len(tag) - 1]
        rn, hello_body = ch[0], ch[1]
        hn = hello_body[len(hello_body) - 32 :]
        if rate is None or not equal_ct(tag, auth_tag(self._key, rn, hn, prefix)):
            self._bad_auth(link, "bad AUTH tag", now)
            return
        mac = Hmac(session_key(self._key, rn, hn))
        if s is not None:
            # a key holder while another link holds the session (§7.2): refused, MAC'd under
            # the K_s of this AUTH so only a key holder can read it; the session is untouched
            reply = encode(b"1 NAK AUTH BUSY", mac, DIR_RIG)
            link.busy = (body, reply)
            link.out.append(reply)
            self._event(
                now, "auth", "BUSY", "on %s: %s holds the session" % (link.name, s.link.name)
            )
            return
        link.bad_auth = 0  # other links keep their pending challenges (§7.3 step 3)
        eff_lim = [min(self.limits[i], lims[i]) for i in range(n)]
        eff_rate = min(self.rate, rate)
        s = Session(link, mac, n, eff_lim, eff_rate, body, ticks_add(now, self.watchdog_ms))
        self.session = s
        self.hal.vent()  # IDLE: every channel vented
        words = [
            b"1 ACK AUTH",
            self.firmware,
            self.boot_id.encode(),
            str(self.watchdog_ms).encode(),
        ]
        words.append(str(n).encode())
        for v in eff_lim:
            words.append(str(v).encode())
        words.append(str(eff_rate).encode())
        reply = encode(b" ".join(words), mac, DIR_RIG)
        s.last_reply = reply
        link.out.append(reply)
        self._event(
            now,
            "session",
            "AUTH",
            "on %s: %d channels, limits %s Pa, rate %d Pa/s"
            % (link.name, n, " ".join([str(v) for v in eff_lim]), eff_rate),
        )

    # -- commands ----------------------------------------------------------------------------

    def _on_command(self, link, body, tokens, now):
        s = self.session  # verify() already required the session's MAC on the session's link
        seq = tokens[0]
        if seq == s.last_seq:
            if body == s.last_body and s.last_reply is not None:
                link.out.append(s.last_reply)  # exact retransmission: cached, not executed
            else:
                self._discard(link)
            return
        if seq < s.last_seq:
            self._discard(link)  # replay
            return
        verb = tokens[1]
        f = tokens[2:]
        executed = True
        if verb == b"SET":
            text, executed = self._set(s, f, now)
        elif verb in (b"READ", b"HEARTBEAT"):
            if f:
                text, executed = "NAK " + verb.decode() + " ARGS", False
            else:
                text = self._status(verb.decode(), s.state, s.reason)
        elif verb == b"VENT":
            if s.state != VENTED:
                self._latch(now, HOST, "VENT command")
            text = self._status("VENT", s.state, s.reason)
        else:
            text, executed = "NAK " + verb.decode() + " VERB", False
        if executed:
            s.deadline = ticks_add(now, self.watchdog_ms)
        body_out = (str(seq) + " " + text).encode()
        reply = encode(body_out, s.mac, DIR_RIG)
        s.last_seq = seq
        s.last_body = body
        s.last_reply = reply
        link.out.append(reply)

    def _set(self, s, f, now):
        if len(f) != s.n:
            return "NAK SET ARGS " + str(s.n), False
        values = []
        for i in range(s.n):
            v = parse_integer(f[i])
            if v is None:
                return "NAK SET ARGS " + str(i), False
            values.append(v)
        for i in range(s.n):
            if not 0 <= values[i] <= s.eff_lim[i]:
                return "NAK SET RANGE " + str(i), False
        if s.state == VENTED:
            return "NAK SET VENTED " + s.reason, False
        text = self._status("SET", ACTIVE, "NONE")  # measured before the new setpoints act
        s.target = [float(v) for v in values]  # all channels at once: the loop sees old or new
        s.state = ACTIVE
        return text, True

    def _status(self, verb, state, reason):
        s = self.session
        self.meas = self.hal.read()  # fresh: the host's readback check sees the sensors now
        words = ["ACK", verb, str(self.uptime_ms & 0xFFFFFFFF), state, reason, str(s.n)]
        for i in range(s.n):
            m = self.meas[i]
            if m is None:
                words.append("NAN")
            else:
                words.append(str(max(-MAX_PRESSURE, min(MAX_PRESSURE, round(m)))))
        return " ".join(words)

    # -- control cycle -----------------------------------------------------------------------

    def next_deadline(self, now, period_ms):
        """Milliseconds until the controller must run again (at most ``period_ms``)."""
        wait = period_ms
        s = self.session
        if s is not None:
            wait = min(wait, max(0, ticks_diff(s.deadline, now)))
        return wait

    def step(self, now):
        """One control cycle: sample, watchdog, sensor and over-pressure guards, drive outputs."""
        dt = ticks_diff(now, self._last)
        dt = max(dt, 0)
        self._last = now
        self.uptime_ms = (self.uptime_ms + dt) & 0xFFFFFFFF
        meas = self.hal.read()
        self.meas = meas
        s = self.session
        if s is not None and ticks_diff(now, s.deadline) >= 0:
            late = ticks_diff(now, s.deadline)
            self._end_session(now, WATCHDOG, "no command for %d ms" % (self.watchdog_ms + late))
            s = None
        for link in self.links:
            ch = link.challenge
            if ch is not None and not self._fresh(ch, now):
                link.challenge = None
            if (
                link.closable
                and (s is None or s.link is not link)
                and link.opened is not None
                and ticks_diff(now, link.opened) >= self.auth_timeout_ms
            ):
                link.close_requested = True  # unauthenticated for too long
        if s is not None and s.state == ACTIVE:
            for i in range(s.n):
                if meas[i] is None:
                    self._latch(now, SENSOR, "channel %d sensor failed" % i)
                    break
        self._guard_overpressure(now, meas)
        s = self.session
        if s is not None and s.state == ACTIVE:
            step_pa = s.eff_rate * dt / 1000.0
            for i in range(s.n):
                err = s.target[i] - s.command[i]
                if err > step_pa:
                    err = step_pa
                elif err < -step_pa:
                    err = -step_pa
                s.command[i] += err
            self.hal.drive(s.command, meas, s.n, dt)
        else:
            self.hal.vent()  # re-asserted every cycle

    def _guard_overpressure(self, now, meas):
        s = self.session
        for i in range(len(meas)):
            m = meas[i]
            lim = s.eff_lim[i] if (s is not None and i < s.n) else self.limits[i]
            if m is None or m <= lim + self.margin:
                self._over_since[i] = None
                continue
            since = self._over_since[i]
            if since is None:
                self._over_since[i] = now
            elif ticks_diff(now, since) > self.overpressure_ms:
                detail = "channel %d at %d Pa > %d Pa for %d ms" % (
                    i,
                    int(m),
                    lim + self.margin,
                    ticks_diff(now, since),
                )
                if s is not None and s.state != VENTED:
                    self._latch(now, OVERPRESSURE, detail)
                else:
                    self._event(now, "fault", OVERPRESSURE, detail + " while vented")
                    self.hal.vent()
                self._over_since[i] = now  # report at most every overpressure_ms

    # -- inspection --------------------------------------------------------------------------

    def state(self):
        s = self.session
        if s is None:
            return "NOSESSION", "NONE"
        return s.state, s.reason
