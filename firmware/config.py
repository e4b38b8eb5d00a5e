"""Pin maps and limits of one valve rig: the only file a lab edits before flashing.

Copied to the board's root with ``main.py`` and ``boot.py`` (docs/firmware.md). Everything here
is plain data (ints, strings, tuples, dicts) so that the host tests can load it too. Pressures
are gauge Pa, times ms.
"""

BOARD = "rp2040"  # "rp2040" (Raspberry Pi Pico) or "esp32" (ESP32-DevKitC)

# -- limits (the rig's own; a session can only tighten them) ---------------------------------
CHANNELS = 4
LIMITS_PA = (103400, 103400, 103400, 103400)  # at or below each relief valve's setting
RATE_PA_S = 200000  # highest |dP/dt| the regulators are ever slewed at
WATCHDOG_MS = 500  # silence watchdog (protocol §9.2), reported in ACK AUTH
WDT_MS = 500  # machine.WDT timeout: a main loop hung this long resets the board (vented)
CONTROL_PERIOD_MS = 2  # control cycle; the protocol needs <= 10 ms (over-pressure check)
OVERPRESSURE_MARGIN_PA = 5000
OVERPRESSURE_MS = 50
SENSOR_ZERO_MS = 300  # vented settle time before the sensors are zeroed at boot (0: no zeroing)

KEY_FILE = "rig.key"  # 64 hex digits + LF, provisioned with mpremote; never in this file

# -- the host link ---------------------------------------------------------------------------
# "usb": a second USB CDC interface (micropython-lib usb-device-cdc, MicroPython >= 1.23 on
#        RP2040); the host closing the port drops DTR, which ends the session (vent LINK).
# "uart": a UART (through a USB-UART adapter or RS-485); no close event: the silence watchdog
#        and a new HELLO end a session.
LINK = "usb"

# -- devices -----------------------------------------------------------------------------------
# regulators: "mcp4728" (quad I2C DAC), "mcp4725" (one DAC per channel), "pwm", or "pair"
# (two solenoid valves per channel with the pressure loop in firmware)
REGULATOR = "mcp4728"
REGULATOR_FULL_SCALE_PA = 100000  # the pressure at full-scale DAC/PWM output (SMC ITV0010: 0.1 MPa)

# sensors: "abp" (Honeywell ABP I2C, gauge), "mprls" (Honeywell MPRLS I2C, absolute), "adc"
SENSOR = "abp"
SENSOR_RANGE_PA = (0, 206843)  # 0..30 psi: limit + over-pressure margin must read in range

STATUS_LED = "LED"  # the Pico's on-board LED (None: no LED)

# Pins, per board. Roles in use depend on REGULATOR, SENSOR and LINK above; tests check that no
# pin serves two roles in any combination. "vent" drives a manifold's normally-open exhaust
# valve and normally-closed supply valve (one MOSFET each, same GPIO level); channels may share
# a vent pin (one manifold). A gate pull-down keeps every MOSFET off while a GPIO floats (reset).
PINS = {
    "rp2040": {
        "uart": {"id": 0, "baudrate": 115200, "tx": 0, "rx": 1, "rxbuf": 4096},
        "i2c": {"dac": (0, 4, 5, 400000), "sensors": (1, 6, 7, 400000)},  # (id, sda, scl, Hz)
        "maintenance": 22,  # held low at reset: main.py stays vented, no WDT, REPL available
        "channels": (
            {"vent": 10, "pwm": 2, "fill": 14, "exhaust": 15, "adc": 26},
            {"vent": 11, "pwm": 3, "fill": 16, "exhaust": 17, "adc": 27},
            {"vent": 12, "pwm": 8, "fill": 18, "exhaust": 19, "adc": 28},
            {"vent": 13, "pwm": 9, "fill": 20, "exhaust": 21, "adc": None},  # the Pico has 3 ADCs
        ),
    },
    "esp32": {
        "uart": {"id": 2, "baudrate": 115200, "tx": 17, "rx": 16, "rxbuf": 4096},
        "i2c": {"dac": (0, 21, 22, 400000), "sensors": (1, 18, 19, 400000)},
        "maintenance": 15,
        "channels": (
            {"vent": 25, "pwm": 4, "fill": 4, "exhaust": 13, "adc": 36},
            {"vent": 26, "pwm": 13, "fill": 14, "exhaust": 23, "adc": 39},
            {"vent": 27, "pwm": 14, "fill": 33, "exhaust": 21, "adc": 34},
            {"vent": 32, "pwm": 33, "fill": 22, "exhaust": 12, "adc": 35},
        ),
    },
}

# I2C device addresses per channel
MCP4728_ADDR = 0x60  # one quad DAC: channel i is DAC output i
MCP4725_ADDRS = (0x60, 0x61, 0x62, 0x63)  # MCP4725A0 (A0 low/high) and MCP4725A1
ABP_ADDRS = (0x28, 0x38, 0x48, 0x58)  # ABP...030PG2A3 ... 030PG5A3: one bus, no mux
MPRLS_ADDR = 0x18  # fixed: one MPRLS per bus, so "mprls" needs a TCA9548A mux or one channel
