"""Byte transports to a rig through pyserial's ``serial_for_url``.

Any URL pyserial understands works: ``/dev/ttyUSB0`` (or ``COM3``), ``socket://127.0.0.1:PORT``
(``iab rig serve``), ``loop://`` (what is written is read back; for tests), ``rfc2217://``.
The transport moves bytes with timeouts and nothing else: framing, retries and their safety
rules live in :mod:`iabcli.rig.driver`.
"""

from __future__ import annotations

import contextlib
from typing import Protocol

import serial

from ..errors import InputError, RigError


class LinkError(RigError, ConnectionError):
    """The link to the rig failed (cannot open, disconnected, write timed out)."""


class Transport(Protocol):
    """What the host session needs from a link."""

    def write(self, data: bytes) -> None: ...

    def read(self, timeout_s: float) -> bytes: ...

    def close(self) -> None: ...


class SerialTransport:
    """A pyserial port opened from a URL.

    Parameters
    ----------
    url
        A pyserial URL or device path.
    baudrate
        For real serial ports (ignored by ``socket://`` and ``loop://``).
    write_timeout_s
        A write that cannot complete in this time raises :class:`LinkError`.

    Raises
    ------
    InputError
        If the URL's scheme is unknown (no key: the caller names its option).
    LinkError
        If the port cannot be opened.
    """

    def __init__(
        self,
        url: str,
        *,
        baudrate: int = 115200,
        write_timeout_s: float = 0.5,
        _check_only: bool = False,
    ) -> None:
        self.url = url
        try:
            self._ser = serial.serial_for_url(
                url, baudrate=baudrate, timeout=0, write_timeout=write_timeout_s, do_not_open=True
            )
        except ValueError as exc:
            raise InputError(
                f"cannot use rig URL {url!r} ({exc}; expected a device path, "
                "socket://HOST:PORT or loop://)"
            ) from None
        if _check_only:
            return
        try:
            self._ser.open()
        except (serial.SerialException, OSError, ValueError) as exc:
            raise LinkError(f"cannot open {url}: {exc}") from None
        self._timeout: float | None = 0

    def _set_timeout(self, timeout: float) -> None:
        # Reconfiguring a real port costs an ioctl; only do it when the value changes.
        if timeout != self._timeout:
            self._ser.timeout = timeout
            self._timeout = timeout

    def write(self, data: bytes) -> None:
        try:
            n = self._ser.write(data)
        except (serial.SerialException, OSError) as exc:
            raise LinkError(f"write to {self.url} failed: {exc}") from None
        if n is not None and n != len(data):
            raise LinkError(f"short write to {self.url} ({n} of {len(data)} bytes)")

    def read(self, timeout_s: float) -> bytes:
        """Whatever bytes arrive within ``timeout_s`` (at least one, or ``b""`` on timeout)."""
        try:
            self._set_timeout(max(0.0, timeout_s))
            first = bytes(self._ser.read(1))
            if not first:
                return b""
            self._set_timeout(0)
            return first + bytes(self._ser.read(4096))
        except (serial.SerialException, OSError) as exc:
            raise LinkError(f"read from {self.url} failed: {exc}") from None

    def reset_input(self) -> None:
        with contextlib.suppress(serial.SerialException, OSError):
            self._ser.reset_input_buffer()

    def close(self) -> None:
        ser = self._ser
        sock = getattr(ser, "_socket", None)
        if sock is not None:
            # pyserial's socket close sleeps 0.3 s "for quick reconnects"; close the socket
            # ourselves so that ending a run is prompt.
            with contextlib.suppress(OSError):
                sock.close()
            ser._socket = None
            ser.is_open = False
            return
        with contextlib.suppress(serial.SerialException, OSError):
            ser.close()


def check_url(url: str) -> None:
    """Refuse a URL pyserial cannot use, without opening anything.

    Raises
    ------
    InputError
        If the URL's scheme is unknown (no key: the caller names its option).
    """
    SerialTransport(url, _check_only=True)


def open_transport(
    url: str, *, baudrate: int = 115200, write_timeout_s: float = 0.5
) -> SerialTransport:
    """Open ``url`` (see :class:`SerialTransport`)."""
    return SerialTransport(url, baudrate=baudrate, write_timeout_s=write_timeout_s)
