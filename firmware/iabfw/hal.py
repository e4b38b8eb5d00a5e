"""Hardware abstraction: channels (regulator + sensor), normally-open vent valves, the HAL.

The controller sees one object, :class:`Hal`, with four members: ``channels``, ``read()``
(one pressure per channel, Pa gauge, or None for a failed sensor), ``drive(cmd, meas, n, dt_ms)``
(channels ``0..n-1`` regulate towards ``cmd``; every other channel stays vented) and ``vent()``
(every regulator to zero, every vent valve open). Device drivers (``drivers.py``, or the host
simulation in ``iabfw_host.plant``) are duck-typed:

- a *regulator* has ``set_pa(p)`` (a proportional pressure regulator: DAC or PWM input) and
  ``zero()``;
- a *valve pair* has ``fill(on)`` and ``exhaust(on)`` (two solenoid valves; the firmware closes
  the pressure loop, :class:`SolenoidPairChannel`);
- a *sensor* has ``read_pa()`` returning gauge Pa or None;
- a *vent valve* has ``open()`` and ``close()``; it is normally open, so de-energised (power loss,
  reset, a GPIO left floating with its gate pull-down) means vented.

A vent valve may serve a manifold of several channels: it closes only when every channel on it is
being driven, and opens as soon as any of them is vented.
"""


class ProportionalChannel:
    """A proportional regulator (pressure follows its analog input) and a pressure sensor."""

    def __init__(self, regulator, sensor, vent_index):
        self.regulator = regulator
        self.sensor = sensor
        self.vent_index = vent_index

    def read(self):
        return self.sensor.read_pa()

    def drive(self, cmd_pa, meas_pa, dt_ms):
        self.regulator.set_pa(cmd_pa)

    def vent(self):
        self.regulator.zero()


class SolenoidPairChannel:
    """Two on/off solenoid valves (fill from supply, exhaust to atmosphere) and a sensor.

    The firmware closes the loop: fill below ``cmd - band``, exhaust above ``cmd + band``, hold
    (both closed) in between. ``min_pulse_ms`` keeps a valve's state for at least that long, so
    that noise cannot chatter the coils. A failed sensor (None) holds both valves closed; the
    controller vents the channel in the same cycle (reason SENSOR).
    """

    def __init__(self, pair, sensor, vent_index, band_pa=500, min_pulse_ms=4):
        self.pair = pair
        self.sensor = sensor
        self.vent_index = vent_index
        self.band = band_pa
        self.min_pulse_ms = min_pulse_ms
        self._mode = 0  # -1 exhaust, 0 hold, +1 fill
        self._held_ms = 0

    def read(self):
        return self.sensor.read_pa()

    def _set(self, mode):
        if mode != self._mode:
            self._mode = mode
            self._held_ms = 0
        self.pair.fill(mode > 0)
        self.pair.exhaust(mode < 0)

    def drive(self, cmd_pa, meas_pa, dt_ms):
        self._held_ms += dt_ms
        if meas_pa is None:
            self._set(0)
            return
        if self._held_ms < self.min_pulse_ms:
            self._set(self._mode)
            return
        if meas_pa < cmd_pa - self.band:
            self._set(1)
        elif meas_pa > cmd_pa + self.band:
            self._set(-1)
        elif (self._mode > 0 and meas_pa >= cmd_pa) or (self._mode < 0 and meas_pa <= cmd_pa):
            self._set(0)
        else:
            self._set(self._mode)

    def vent(self):
        self._mode = 0
        self.pair.fill(False)
        self.pair.exhaust(True)  # the pair's exhaust helps the vent valve


class Hal:
    """Channels and vent valves as the controller sees them."""

    def __init__(self, channels, vents):
        self.chans = channels
        self.vents = vents
        self.channels = len(channels)
        for ch in channels:
            if not 0 <= ch.vent_index < len(vents):
                raise ValueError("a channel names a vent valve that does not exist")
        self._driven = [False] * len(channels)
        self.vent()

    def read(self):
        out = []
        for ch in self.chans:
            try:
                out.append(ch.read())
            except OSError:  # a bus error is a failed sensor
                out.append(None)
        return out

    def vent(self):
        # vent valves first: they are the safety path and work even if a regulator is stuck
        for v in self.vents:
            v.open()
        for i in range(self.channels):
            self._driven[i] = False
            self.chans[i].vent()

    def drive(self, cmd, meas, n, dt_ms):
        driven = self._driven
        for i in range(self.channels):
            driven[i] = i < n
        # a manifold's vent valve opens if any channel on it is not driven
        for j in range(len(self.vents)):
            keep_closed = True
            for i in range(self.channels):
                if self.chans[i].vent_index == j and not driven[i]:
                    keep_closed = False
                    break
            if keep_closed:
                self.vents[j].close()
            else:
                self.vents[j].open()
        for i in range(self.channels):
            ch = self.chans[i]
            if driven[i] and not self.vents[ch.vent_index].is_open():
                ch.drive(cmd[i], meas[i], dt_ms)
            else:
                ch.vent()
