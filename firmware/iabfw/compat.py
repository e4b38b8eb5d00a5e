"""What MicroPython and CPython name differently: the millisecond clock, the RNG, const.

On the board these are ``time.ticks_ms`` / ``ticks_diff`` / ``ticks_add`` (a wrapping counter)
and ``os.urandom`` (the RP2040's ring-oscillator RNG, the ESP32's hardware RNG). On CPython the
clock is emulated with the same wrap period as MicroPython's ports (2**30 ms), so host tests
exercise the wrapping arithmetic the board uses.
"""

import os
import time

TICKS_PERIOD = 1 << 30
TICKS_MAX = TICKS_PERIOD - 1
TICKS_HALF = TICKS_PERIOD // 2

try:
    from micropython import const  # type: ignore[import-not-found]
except ImportError:  # CPython

    def const(x):
        return x


if hasattr(time, "ticks_ms"):  # MicroPython
    ticks_ms = time.ticks_ms  # type: ignore[attr-defined]
    ticks_diff = time.ticks_diff  # type: ignore[attr-defined]
    ticks_add = time.ticks_add  # type: ignore[attr-defined]
    ON_BOARD = True
else:
    ON_BOARD = False

    def ticks_ms():
        return int(time.monotonic() * 1000) & TICKS_MAX

    def ticks_add(t, delta):
        return (t + delta) & TICKS_MAX

    def ticks_diff(a, b):
        """``a - b`` in the wrapping tick space (signed, |result| < 2**29)."""
        return ((a - b + TICKS_HALF) & TICKS_MAX) - TICKS_HALF


def urandom(n):
    """``n`` bytes from the platform's cryptographic RNG."""
    return os.urandom(n)
