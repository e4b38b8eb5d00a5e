"""Runs first after every reset (power-on, brown-out, machine.WDT): vent before anything else.

The exhaust valves are normally open and the supply valves normally closed, so a board in reset
(GPIOs floating, gate pull-downs holding every MOSFET off) is already vented; this drives the
pins to that level explicitly before any other code can fail.
"""

try:
    import config
    from iabfw.board import vent_pins_low

    vent_pins_low(config)
except Exception:  # noqa: BLE001 - nothing may stop boot from reaching main.py's vented loop
    pass
