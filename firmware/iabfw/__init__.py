"""iab reference valve-controller firmware (MicroPython; the protocol core also runs on CPython).

Modules: ``compat`` (clock and RNG shims), ``codec`` (framing, CRC-16, HMAC-SHA256, MACs),
``controller`` (protocol v2 as the controller: sessions, limits, watchdog, vents), ``hal``
(channels, vent valves and the control loop's view of the hardware), ``drivers`` (DACs, PWM,
solenoid pairs, ADC and I2C sensors), ``board`` and ``link`` (MicroPython only: build the HAL
and the links from ``config.py``).
"""

__all__ = ["FIRMWARE_ID"]

FIRMWARE_ID = "iab-fw-1.0"
