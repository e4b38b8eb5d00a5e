# ruff: noqa: UP031 - %-formatting on purpose: MicroPython ports differ in f-string support
"""Links to the host on the board: a UART, or a second USB CDC interface (MicroPython only).

Each link has ``name``, ``read()`` (available bytes or b""), ``write(data)`` (non-blocking: what
does not fit is dropped, the host retransmits), and ``is_up()``: True/False when the transport
can tell (USB CDC: DTR, which the host drops when it closes the port or dies), None when it
cannot (a UART).
"""


class UartLink:
    def __init__(self, spec):
        from machine import UART, Pin

        self.name = "uart%d" % spec["id"]
        self.uart = UART(
            spec["id"],
            baudrate=spec["baudrate"],
            tx=Pin(spec["tx"]),
            rx=Pin(spec["rx"]),
            rxbuf=spec["rxbuf"],  # the 4 KiB input bound of protocol §2.3
            timeout=0,
        )

    def read(self):
        return self.uart.read() or b""

    def write(self, data):
        self.uart.write(data)

    def is_up(self):
        return None


class CdcLink:
    """A dedicated USB CDC port (micropython-lib ``usb-device-cdc``) next to the REPL's."""

    def __init__(self):
        import usb.device
        from usb.device.cdc import CDCInterface

        self.name = "usbcdc"
        self.cdc = CDCInterface()
        self.cdc.init(timeout=0, rxbuf=4096, txbuf=1024)
        usb.device.get().init(self.cdc, builtin_driver=True)

    def read(self):
        return self.cdc.read(-1) or b""

    def write(self, data):
        self.cdc.write(data)

    def is_up(self):
        return self.cdc.is_open() and self.cdc.dtr


def open_link(cfg):
    if cfg.LINK == "usb":
        return CdcLink()
    return UartLink(cfg.PINS[cfg.BOARD]["uart"])
