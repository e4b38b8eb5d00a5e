"""Transports through pyserial URLs: loop://, socket:// to the simulated rig, errors."""

import os

os.environ.setdefault("MPLBACKEND", "Agg")

import socket

import pytest

from iabcli.errors import InputError, RigError
from iabcli.rig import protocol as P
from iabcli.rig.simrig import RigServer, SimRig, SimRigConfig
from iabcli.rig.transport import LinkError, open_transport

KEY = bytes(range(32))


def test_loop_url_echoes_bytes():
    t = open_transport("loop://")
    try:
        t.write(b"$1 READ*ABCD\n")
        assert t.read(0.5) == b"$1 READ*ABCD\n"
        assert t.read(0.01) == b""  # timeout: nothing
    finally:
        t.close()


def test_socket_url_reaches_the_simulated_rig():
    with RigServer(SimRig(SimRigConfig(channels=2), KEY)) as server:
        assert server.url.startswith("socket://127.0.0.1:")
        t = open_transport(server.url)
        try:
            t.write(P.encode(P.hello("00112233445566778899AABBCCDDEEFF")))
            data = b""
            while not data.endswith(b"\n"):
                chunk = t.read(1.0)
                assert chunk, "no reply"
                data += chunk
            assert P.is_nonce(P.parse_challenge(P.decode_line(data[:-1])))
        finally:
            t.close()


def test_server_binds_loopback_by_default():
    server = RigServer(SimRig(SimRigConfig(), KEY))
    try:
        assert server.host == "127.0.0.1"
    finally:
        server._listener.close()


def test_several_links_are_accepted_and_silent_ones_closed_after_the_auth_timeout():
    with RigServer(SimRig(SimRigConfig(auth_timeout_s=0.3), KEY)) as server:
        first = open_transport(server.url)
        try:
            s = socket.create_connection((server.host, server.port), timeout=2.0)
            s.settimeout(2.0)
            assert s.recv(10) == b""  # closed by the rig after 0.3 s, having said nothing
            s.close()
            assert server.connections == 2
        finally:
            first.close()


def test_unknown_scheme_is_an_input_error():
    with pytest.raises(InputError) as exc:
        open_transport("bogus://x")
    assert exc.value.key is None  # the CLI names its option
    assert exc.value.one_line().startswith("cannot use rig URL 'bogus://x'")


def test_unreachable_rig_is_a_link_error():
    # bound but not listening: connections are refused, and no other test (another xdist
    # worker) can start a server on the port meanwhile
    with socket.socket() as s, pytest.raises(LinkError) as exc:
        s.bind(("127.0.0.1", 0))
        open_transport(f"socket://127.0.0.1:{s.getsockname()[1]}")
    assert isinstance(exc.value, RigError)
    with pytest.raises(LinkError):
        open_transport("/dev/nonexistent-iab-tty")


def test_read_after_peer_closes_is_a_link_error():
    rig = SimRig(SimRigConfig(), KEY)
    with RigServer(rig) as server:
        t = open_transport(server.url)
        server.stop()
        with pytest.raises(LinkError):
            for _ in range(50):
                t.read(0.05)
        t.close()


def test_a_pty_serial_port_reaches_a_rig_on_a_link_that_never_closes():
    """The host over a real serial device path (a pty), as with firmware on /dev/ttyACM0."""
    import os
    import pty
    import select
    import threading
    import tty

    from iabcli.rig.driver import open_session

    master, slave = pty.openpty()
    tty.setraw(master)
    rig = SimRig(SimRigConfig(channels=2, noise_pa=0.0), KEY)
    link = rig.open_link("serial", closeable=False)
    stop = threading.Event()

    def serve():
        while not stop.is_set():
            r, _, _ = select.select([master], [], [], 0.005)
            if r:
                rig.receive(link, os.read(master, 4096))
            rig.service()
            out = rig.take_output().get(link, (b"", None))[0]
            if out:
                os.write(master, out)

    th = threading.Thread(target=serve, daemon=True)
    th.start()
    try:
        s = open_session(
            open_transport(os.ttyname(slave)), KEY, P.SessionLimits((40_000, 40_000), 100_000)
        )
        assert s.set([1000, 2000]).status.state == P.State.ACTIVE
        assert s.vent().status.state == P.State.VENTED
        s.close()
    finally:
        stop.set()
        th.join(timeout=2)
        os.close(master)
        os.close(slave)
