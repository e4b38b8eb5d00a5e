"""Protocol v2 framing: CRC-16, HMAC-SHA256, MACs, frame parsing and encoding (pure).

Written in the subset of Python that MicroPython and CPython share: ``hashlib.sha256`` (MicroPython
has no ``hmac`` module, so HMAC is implemented here per RFC 2104), ``binascii``, no ``re`` (its
MicroPython version has no counted repetition), no f-strings. The normative text is
``docs/rig-protocol.md``; ``tests/test_firmware_codec.py`` checks every test vector of its §13.
"""

import binascii
import hashlib

MAX_LINE = 512  # bytes from '$' to LF inclusive
MAX_FIELDS = 40
MAX_FIELD = 64
MAX_SEQ = 4294967295
MAX_PENDING = 4096  # per-link cap on unprocessed input (spec §2.3)
CRC_LEN = 4
MAC_LEN = 32  # hex digits of the 16-byte truncated HMAC
BLOCK = 64  # SHA-256 block size

CRC_VERBS = (b"HELLO", b"CHALLENGE", b"AUTH")  # carry a CRC; every other frame a MAC
DIR_HOST = b"H"
DIR_RIG = b"R"
_HEX = b"0123456789ABCDEF"


def _crc_table():
    table = []
    for byte in range(256):
        crc = byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) if crc & 0x8000 else (crc << 1)
        table.append(crc & 0xFFFF)
    return table


_CRC_TABLE = _crc_table()


def crc16(data):
    """CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection, xorout 0)."""
    crc = 0xFFFF
    table = _CRC_TABLE
    for b in data:
        crc = ((crc << 8) & 0xFFFF) ^ table[(crc >> 8) ^ b]
    return crc


def hex_upper(data):
    """``data`` as upper-case hex (bytes)."""
    return binascii.hexlify(data).decode().upper().encode()


def crc_text(body):
    c = crc16(body)
    return bytes([_HEX[(c >> 12) & 15], _HEX[(c >> 8) & 15], _HEX[(c >> 4) & 15], _HEX[c & 15]])


def _pad(key, byte):
    return bytes([b ^ byte for b in key])


class Hmac:
    """HMAC-SHA256 with a fixed key (RFC 2104): the padded keys are computed once.

    MicroPython's ``hashlib.sha256`` objects cannot be copied, so each MAC hashes the 64-byte
    padded key again; that is two compression-function calls more than a copied state, cheap.
    """

    def __init__(self, key):
        if len(key) > BLOCK:
            key = hashlib.sha256(key).digest()
        key = key + bytes(BLOCK - len(key))
        self._ipad = _pad(key, 0x36)
        self._opad = _pad(key, 0x5C)

    def digest(self, *parts):
        inner = hashlib.sha256(self._ipad)
        for p in parts:
            inner.update(p)
        outer = hashlib.sha256(self._opad)
        outer.update(inner.digest())
        return outer.digest()


def hmac_sha256(key, msg):
    return Hmac(key).digest(msg)


def equal_ct(a, b):
    """Constant-time equality of two byte strings of the same length (XOR-accumulate)."""
    if len(a) != len(b):
        return False
    acc = 0
    for i in range(len(a)):
        acc |= a[i] ^ b[i]
    return acc == 0


def mac_text(mac, direction, body):
    """The 32-hex-digit MAC of ``body`` sent in ``direction`` (``DIR_HOST`` or ``DIR_RIG``)."""
    return hex_upper(mac.digest(direction, body)[:16])


def auth_tag(key_hmac, rn, hn, prefix):
    """Spec §7.2: HMAC(K, "iab-rig-v2-auth" 0 rn 0 hn 0 prefix), 64 upper-case hex digits."""
    return hex_upper(key_hmac.digest(b"iab-rig-v2-auth\x00", rn, b"\x00", hn, b"\x00", prefix))


def session_key(key_hmac, rn, hn):
    """Spec §7.3: K_s = HMAC(K, "iab-rig-v2-session" 0 rn 0 hn), 32 bytes."""
    return key_hmac.digest(b"iab-rig-v2-session\x00", rn, b"\x00", hn)


def is_hexu(s):
    for c in s:
        if not (48 <= c <= 57 or 65 <= c <= 70):
            return False
    return len(s) > 0


def is_decimal(s):
    for c in s:
        if not 48 <= c <= 57:
            return False
    return len(s) > 0


def _is_field(tok):
    if not 1 <= len(tok) <= MAX_FIELD:
        return False
    # printable, no space, no '$' (0x24), no '*' (0x2A)
    return all(0x21 <= c <= 0x7E and c not in (0x24, 0x2A) for c in tok)


def parse_seq(tok):
    """A seq token (decimal, no leading zeros, <= 2**32 - 1) as an int, or None."""
    if not is_decimal(tok) or len(tok) > 10 or (len(tok) > 1 and tok[0] == 48):
        return None
    v = int(tok.decode())
    return v if v <= MAX_SEQ else None


def parse_integer(tok):
    """A decimal integer field (optional '-', no leading zeros) as an int, or None."""
    neg = len(tok) > 1 and tok[0] == 45
    digits = tok[1:] if neg else tok
    if not is_decimal(digits) or (len(digits) > 1 and digits[0] == 48):
        return None
    v = int(digits.decode())
    return -v if neg else v


def parse_int(tok, lo, hi):
    """A decimal integer field in lo..hi, or None."""
    v = parse_integer(tok)
    if v is None or not lo <= v <= hi:
        return None
    return v


def split_line(line):
    """Check the grammar of one line (LF removed) and split it.

    Returns ``(body, tokens, check)`` with ``tokens = [seq, verb, fields...]`` (seq an int,
    the rest bytes), or None if the line is not a frame. The check is *not* verified here.
    """
    if line and line[-1] == 13:
        line = line[:-1]
    n = len(line)
    if n + 1 > MAX_LINE or n < 8 or line[0] != 36:
        return None
    star = line.find(b"*")
    if star < 0:
        return None
    body = line[1:star]
    check = line[star + 1 :]
    if len(check) not in (CRC_LEN, MAC_LEN) or not is_hexu(check):
        return None
    tokens = body.split(b" ")
    if len(tokens) < 2 or len(tokens) > MAX_FIELDS + 2:
        return None
    seq = parse_seq(tokens[0])
    if seq is None:
        return None
    verb = tokens[1]
    if not 1 <= len(verb) <= 12:
        return None
    for c in verb:
        if not 65 <= c <= 90:
            return None
    for tok in tokens[2:]:
        if not _is_field(tok):
            return None
    tokens[0] = seq
    return body, tokens, check


def verify(body, verb, check, mac, direction):
    """True if ``check`` is the right kind of check for ``verb`` and verifies.

    CRC verbs need a CRC; every other verb needs a MAC under ``mac`` (an :class:`Hmac` of K_s,
    or None when there is no session: then nothing MAC'd verifies).
    """
    if verb in CRC_VERBS:
        return len(check) == CRC_LEN and equal_ct(check, crc_text(body))
    if len(check) != MAC_LEN or mac is None:
        return False
    return equal_ct(check, mac_text(mac, direction, body))


def encode(body, mac=None, direction=DIR_RIG):
    """A complete frame for ``body`` (bytes, no '$'/'*'), LF-terminated: CRC or MAC by verb."""
    sp = body.find(b" ")
    rest = body[sp + 1 :]
    sp2 = rest.find(b" ")
    verb = rest if sp2 < 0 else rest[:sp2]
    if verb in CRC_VERBS:
        check = crc_text(body)
    else:
        if mac is None:
            raise ValueError("a MAC'd frame needs the session key")
        check = mac_text(mac, direction, body)
    line = b"$" + body + b"*" + check + b"\n"
    if len(line) > MAX_LINE:
        raise ValueError("frame too long")
    return line


class LineBuffer:
    """Split a byte stream at LF with bounded memory (spec §2.3).

    ``feed`` returns complete lines (without LF; empty lines dropped). A line of 512 bytes or
    more without LF is discarded up to its LF and counted once in ``errors``; at most
    ``MAX_PENDING`` bytes are ever held.
    """

    def __init__(self):
        self._buf = bytearray()
        self._discarding = False
        self.errors = 0
        self.dropped = 0

    def feed(self, data):
        lines = []
        start = 0
        n = len(data)
        while start < n:
            i = data.find(b"\n", start)
            if i < 0:
                chunk = data[start:]
                if self._discarding:
                    self.dropped += len(chunk)
                elif len(self._buf) + len(chunk) >= MAX_LINE:
                    self.errors += 1
                    self.dropped += len(self._buf) + len(chunk)
                    self._buf = bytearray()
                    self._discarding = True
                else:
                    self._buf.extend(chunk)
                break
            chunk = data[start:i]
            start = i + 1
            if self._discarding:
                self._discarding = False
                self.dropped += len(chunk)
                continue
            if len(self._buf) + len(chunk) + 1 > MAX_LINE:
                self.errors += 1
                self._buf = bytearray()
                continue
            self._buf.extend(chunk)
            line = bytes(self._buf)
            self._buf = bytearray()
            if line and line != b"\r":
                lines.append(line)
        return lines

    @property
    def pending(self):
        return len(self._buf)
