"""Protocol v2 authentication: nonces, the AUTH tag, the session key (pure; ``os.urandom``).

``docs/rig-protocol.md`` §7::

    tag = HMAC-SHA256(K, "iab-rig-v2-auth" || 0x00 || rn || 0x00 || hn || 0x00 || prefix)
    K_s = HMAC-SHA256(K, "iab-rig-v2-session" || 0x00 || rn || 0x00 || hn)

``rn`` and ``hn`` enter as their 32-character upper-case hex text; ``prefix`` is the AUTH body
without its tag field (``1 AUTH <N> <lim_0> ... <rate>``).
"""

from __future__ import annotations

import hashlib
import hmac
import os

from . import protocol as P

KEY_BYTES = 32
AUTH_LABEL = b"iab-rig-v2-auth"
SESSION_LABEL = b"iab-rig-v2-session"
AUTH_SEQ = 1


def new_nonce() -> str:
    """16 bytes from the OS's CSPRNG as 32 upper-case hex digits."""
    return os.urandom(P.NONCE_BYTES).hex().upper()


def auth_tag(key: bytes, rig_nonce: str, host_nonce: str, prefix: bytes) -> str:
    """The AUTH tag (64 upper-case hex digits)."""
    msg = b"\x00".join([AUTH_LABEL, rig_nonce.encode(), host_nonce.encode(), prefix])
    return hmac.new(key, msg, hashlib.sha256).hexdigest().upper()


def session_key(key: bytes, rig_nonce: str, host_nonce: str) -> bytes:
    """K_s (32 bytes)."""
    msg = b"\x00".join([SESSION_LABEL, rig_nonce.encode(), host_nonce.encode()])
    return hmac.new(key, msg, hashlib.sha256).digest()


def auth_frame(
    key: bytes,
    rig_nonce: str,
    host_nonce: str,
    limits: P.SessionLimits,
) -> P.Frame:
    """``$1 AUTH <N> <lim_0> ... <lim_N-1> <rate_pa_s> <tag>`` for this challenge.

    Raises
    ------
    ValueError
        If a limit or the rate is outside what the protocol carries.
    """
    fields = (
        str(limits.channels),
        *(str(x) for x in limits.limits_pa),
        str(limits.rate_pa_s),
    )
    prefix = P.Frame(AUTH_SEQ, P.Verb.AUTH, fields).body()
    return P.Frame(AUTH_SEQ, P.Verb.AUTH, (*fields, auth_tag(key, rig_nonce, host_nonce, prefix)))


def verify_auth(
    frame: P.Frame, key: bytes, rig_nonce: str, host_nonce: str, max_channels: int
) -> P.SessionLimits | None:
    """The request in ``frame`` if it is a well-formed AUTH with a valid tag for this challenge
    and ``1 <= N <= max_channels``; ``None`` otherwise (the rig discards it silently).

    The tag is compared in constant time, and only after the frame's shape is checked, so a
    failure says nothing about how close a forged tag was.
    """
    f = frame.fields
    if frame.verb != P.Verb.AUTH or frame.seq != AUTH_SEQ or len(f) < 4:
        return None
    try:
        n = P.parse_uint(f[0], "channels", P.MAX_CHANNELS)
        if not (1 <= n <= max_channels) or len(f) != n + 3:
            return None
        limits = tuple(P.parse_uint(x, "limit", P.MAX_PRESSURE_PA) for x in f[1 : 1 + n])
        rate = P.parse_uint(f[1 + n], "rate", P.MAX_RATE_PA_S)
    except P.ProtocolError:
        return None
    tag = f[-1]
    prefix = P.Frame(frame.seq, frame.verb, f[:-1]).body()
    expected = auth_tag(key, rig_nonce, host_nonce, prefix)
    if not hmac.compare_digest(expected.encode(), tag.encode("ascii", "replace")):
        return None
    if min(limits) < 1 or rate < 1:
        return None
    return P.SessionLimits(limits, rate)
