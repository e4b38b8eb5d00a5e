"""The valve controller's main loop on the board (MicroPython).

1. Hold the maintenance pin low at reset to stop here, vented, with the REPL available and no
   watchdog. Otherwise build the HAL (vented) and read the key.
2. Zero the sensors after ``SENSOR_ZERO_MS`` vented, start ``machine.WDT(WDT_MS)``.
3. Loop: read the link, feed the controller, run the control cycle every ``CONTROL_PERIOD_MS``,
   write replies, feed the WDT. A hung loop stops feeding it and the reset vents (boot.py).

Any exception vents and resets (the reset path is the tested one: it vents by hardware).
"""

import time

import config
import machine
import micropython
from iabfw import FIRMWARE_ID
from iabfw.board import load_key, make_hal, vent_pins_low
from iabfw.compat import ticks_add, ticks_diff, ticks_ms
from iabfw.controller import Controller
from iabfw.link import open_link

EVENTS = []  # the last vents and faults, for the REPL after a maintenance boot


def log(now, kind, reason, detail):
    EVENTS.append((now, kind, reason, detail))
    if len(EVENTS) > 32:
        EVENTS.pop(0)
    if config.LINK != "usb":
        print(now, kind, reason, detail)  # the REPL console is not the protocol link


def maintenance(board):
    pin = machine.Pin(board["maintenance"], machine.Pin.IN, machine.Pin.PULL_UP)
    return pin.value() == 0


def run():
    board = config.PINS[config.BOARD]
    if maintenance(board):  # before anything that could fail: the way back to the REPL
        print("maintenance boot: vented (boot.py), no watchdog; EVENTS holds the last events")
        return
    hal = make_hal(config)
    key = load_key(config.KEY_FILE)
    wdt = machine.WDT(timeout=config.WDT_MS)
    if key is None:
        # unprovisioned: stay vented forever (nothing can authenticate), keep the WDT fed
        while True:
            hal.vent()
            wdt.feed()
            time.sleep_ms(50)
    if config.SENSOR_ZERO_MS:
        end = ticks_add(ticks_ms(), config.SENSOR_ZERO_MS)
        while ticks_diff(end, ticks_ms()) > 0:
            hal.vent()
            wdt.feed()
            time.sleep_ms(10)
        for ch in hal.chans:
            ch.sensor.zero()
    micropython.kbd_intr(-1)  # a 0x03 on the link is garbage, not Ctrl-C
    ctl = Controller(
        hal,
        key,
        config.LIMITS_PA,
        config.RATE_PA_S,
        config.WATCHDOG_MS,
        now=ticks_ms(),
        firmware=FIRMWARE_ID + "-" + config.BOARD,
        margin_pa=config.OVERPRESSURE_MARGIN_PA,
        overpressure_ms=config.OVERPRESSURE_MS,
        log=log,
    )
    lk = open_link(config)
    link = ctl.add_link(lk.name)
    up = lk.is_up()
    period = config.CONTROL_PERIOD_MS
    next_step = ticks_ms()
    while True:
        data = lk.read()
        now = ticks_ms()
        if data:
            ctl.receive(link, data, now)
        state = lk.is_up()
        if up and state is False:
            ctl.link_closed(link, now)  # USB CDC: DTR dropped (the host closed the port or died)
        up = state
        if data or ticks_diff(now, next_step) >= 0:
            ctl.step(now)
            next_step = ticks_add(now, period)
        out = ctl.take_output(link)
        if out:
            lk.write(out)
        wdt.feed()
        if not data:
            machine.idle()  # until the next interrupt (1 ms tick at most)


try:
    run()
except BaseException as exc:  # noqa: BLE001 - vent on everything, then reset (vents again)
    try:
        vent_pins_low(config)
    finally:
        log(ticks_ms(), "fault", "INTERNAL", repr(exc))
        machine.reset()
