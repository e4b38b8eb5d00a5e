"""Device drivers behind the HAL: valves on GPIO, regulators on PWM or DAC, pressure sensors.

Every driver takes the MicroPython hardware object it needs (``machine.Pin``, ``machine.PWM``,
``machine.ADC``, ``machine.I2C``) as an argument and imports nothing from ``machine`` itself, so
it runs unchanged on the host against fakes (``tests/test_firmware_drivers.py``). Pressures are
gauge Pa. ``PSI = 6894.757293168`` Pa.
"""

PSI = 6894.757293168


def _clip01(x):
    if x < 0.0:
        return 0.0
    if x > 1.0:
        return 1.0
    return x


class NormallyOpenVent:
    """A manifold's safety valves: a normally-open exhaust solenoid and, optionally, a
    normally-closed supply (inlet) solenoid, switched together through low-side MOSFETs.

    Energised (``close()``): exhaust closed, supply open, the regulators can build pressure.
    De-energised (``open()``, and also on power loss, brown-out or reset, when the GPIO floats and
    the gate pull-down turns the MOSFET off): exhaust open, supply cut. ``active_high`` is the
    GPIO level that energises the coils.
    """

    def __init__(self, exhaust_pin, supply_pin=None, active_high=True):
        self.exhaust_pin = exhaust_pin
        self.supply_pin = supply_pin
        self._on = 1 if active_high else 0
        self._open = True
        self.open()

    def open(self):
        self.exhaust_pin.value(1 - self._on)
        if self.supply_pin is not None:
            self.supply_pin.value(1 - self._on)
        self._open = True

    def close(self):
        if self.supply_pin is not None:
            self.supply_pin.value(self._on)
        self.exhaust_pin.value(self._on)
        self._open = False

    def is_open(self):
        return self._open


class SolenoidPair:
    """Fill and exhaust solenoids of one channel (normally closed), each on a MOSFET."""

    def __init__(self, fill_pin, exhaust_pin, active_high=True):
        self.fill_pin = fill_pin
        self.exhaust_pin = exhaust_pin
        self._on = 1 if active_high else 0
        self.fill(False)
        self.exhaust(False)

    def fill(self, on):
        self.fill_pin.value(self._on if on else 1 - self._on)

    def exhaust(self, on):
        self.exhaust_pin.value(self._on if on else 1 - self._on)


class PwmRegulator:
    """A proportional regulator whose 0..V_fs input comes from PWM through an RC filter and a
    non-inverting amplifier: ``duty = p / full_scale_pa``."""

    def __init__(self, pwm, full_scale_pa, freq_hz=20000):
        self.pwm = pwm
        self.full_scale = float(full_scale_pa)
        pwm.freq(freq_hz)
        self.zero()

    def set_pa(self, p):
        self.pwm.duty_u16(int(_clip01(p / self.full_scale) * 65535 + 0.5))

    def zero(self):
        self.pwm.duty_u16(0)


class Mcp4725Regulator:
    """A proportional regulator on an MCP4725 12-bit I2C DAC (fast-write command).

    Fast mode write: two bytes ``0 0 PD1 PD0 D11..D8`` and ``D7..D0`` (datasheet DS22039, §6.1),
    power-down bits 00 (normal).
    """

    def __init__(self, i2c, full_scale_pa, addr=0x62):
        self.i2c = i2c
        self.addr = addr
        self.full_scale = float(full_scale_pa)
        self.zero()

    def _write(self, code):
        self.i2c.writeto(self.addr, bytes([(code >> 8) & 0x0F, code & 0xFF]))

    def set_pa(self, p):
        self._write(int(_clip01(p / self.full_scale) * 4095 + 0.5))

    def zero(self):
        self._write(0)


class Mcp4728Regulator:
    """One channel (0..3) of an MCP4728 quad 12-bit I2C DAC (multi-write command).

    Multi-write: ``0 1 0 0 0 DAC1 DAC0 UDAC``, then ``VREF PD1 PD0 Gx D11..D8``, ``D7..D0``
    (datasheet DS22187, §5.6.2); VREF = 0 (VDD reference), PD = 00, gain 1, UDAC = 0 (update now).
    """

    def __init__(self, i2c, channel, full_scale_pa, addr=0x60):
        if not 0 <= channel <= 3:
            raise ValueError("MCP4728 channel must be 0..3")
        self.i2c = i2c
        self.channel = channel
        self.addr = addr
        self.full_scale = float(full_scale_pa)
        self.zero()

    def _write(self, code):
        self.i2c.writeto(
            self.addr, bytes([0x40 | (self.channel << 1), (code >> 8) & 0x0F, code & 0xFF])
        )

    def set_pa(self, p):
        self._write(int(_clip01(p / self.full_scale) * 4095 + 0.5))

    def zero(self):
        self._write(0)


class AnalogSensor:
    """A ratiometric analog pressure sensor on the ADC (e.g. Honeywell ABP ...AA5, 10 %-90 % of
    supply over ``p_min..p_max``), read through a divider scaled so full scale is ``vref``.

    ``frac = read_u16() / 65535``; ``p = (frac - out_min) / (out_max - out_min) * (p_max - p_min)
    + p_min - offset``. A reading outside ``[out_min - 5 %, out_max + 5 %]`` (open or shorted
    wire) is a failed sensor (None).
    """

    def __init__(self, adc, p_min_pa, p_max_pa, out_min=0.1, out_max=0.9, samples=4):
        self.adc = adc
        self.p_min = float(p_min_pa)
        self.p_max = float(p_max_pa)
        self.out_min = out_min
        self.out_max = out_max
        self.samples = samples
        self.offset = 0.0

    def read_pa(self):
        total = 0
        for _ in range(self.samples):
            total += self.adc.read_u16()
        frac = total / (65535.0 * self.samples)
        if frac < self.out_min - 0.05 or frac > self.out_max + 0.05:
            return None
        span = (frac - self.out_min) / (self.out_max - self.out_min)
        return span * (self.p_max - self.p_min) + self.p_min - self.offset

    def zero(self):
        p = self.read_pa()
        if p is not None:
            self.offset += p


class AbpI2cSensor:
    """Honeywell ABP series digital sensor on I2C (e.g. ABPDANN030PG2A3: 0-30 psi gauge, addr
    0x28, 3.3 V).

    Two bytes: status in bits 15-14 (0 normal, 1 command mode, 2 stale data, 3 diagnostic fault),
    14-bit counts in bits 13-0; ``p = (counts - o_min) (p_max - p_min) / (o_max - o_min) + p_min``
    with ``o_min = 0x0666`` and ``o_max = 0x3999`` (10 % and 90 % of 2**14), Honeywell
    "I2C Communications with Honeywell Digital Output Pressure Sensors". A diagnostic fault, a bus
    error or more than ``max_stale`` stale readings in a row is a failed sensor (None).
    """

    O_MIN = 0x0666
    O_MAX = 0x3999

    def __init__(self, i2c, p_min_pa, p_max_pa, addr=0x28, max_stale=20):
        self.i2c = i2c
        self.addr = addr
        self.p_min = float(p_min_pa)
        self.p_max = float(p_max_pa)
        self.max_stale = max_stale
        self._stale = 0
        self.offset = 0.0

    def convert(self, raw):
        status = raw[0] >> 6
        counts = ((raw[0] & 0x3F) << 8) | raw[1]
        if status in (1, 3):
            return None
        if status == 2:
            self._stale += 1
            if self._stale > self.max_stale:
                return None
        else:
            self._stale = 0
        p = (counts - self.O_MIN) * (self.p_max - self.p_min) / (self.O_MAX - self.O_MIN)
        return p + self.p_min - self.offset

    def read_pa(self):
        return self.convert(self.i2c.readfrom(self.addr, 2))

    def zero(self):
        p = self.read_pa()
        if p is not None:
            self.offset += p


class MprlsSensor:
    """Honeywell MPRLS absolute sensor (e.g. MPRLS0025PA00001A: 0-25 psi absolute, addr 0x18).

    Non-blocking two-phase read: each call reads the conversion started by the previous call
    (command ``AA 00 00``; about 5 ms), then starts the next one. Status byte bit 6 powered, bit 5
    busy, bit 2 memory integrity error, bit 0 math saturation; 24-bit counts with output
    ``0x19999A..0xE66666`` (10 %-90 % of 2**24) over ``p_min..p_max``. Gauge pressure is absolute
    minus the atmosphere captured by :meth:`zero` (call it vented, at boot).
    """

    O_MIN = 0x19999A
    O_MAX = 0xE66666

    def __init__(self, i2c, p_min_pa=0.0, p_max_pa=25 * PSI, addr=0x18):
        self.i2c = i2c
        self.addr = addr
        self.p_min = float(p_min_pa)
        self.p_max = float(p_max_pa)
        self.atmosphere = 101325.0
        self._last = None
        self._start()

    def _start(self):
        self.i2c.writeto(self.addr, b"\xaa\x00\x00")

    def convert(self, raw):
        status = raw[0]
        if not status & 0x40 or status & 0x05:
            return None
        if status & 0x20:
            return self._last  # still busy: the previous value (the loop runs faster than 5 ms)
        counts = (raw[1] << 16) | (raw[2] << 8) | raw[3]
        p = (counts - self.O_MIN) * (self.p_max - self.p_min) / (self.O_MAX - self.O_MIN)
        self._last = p + self.p_min - self.atmosphere
        return self._last

    def read_pa(self):
        raw = self.i2c.readfrom(self.addr, 4)
        p = self.convert(raw)
        if not raw[0] & 0x20:
            self._start()  # the next conversion runs while the loop does other work
        return p

    def zero(self):
        p = self.read_pa()
        if p is not None:
            self.atmosphere += p
