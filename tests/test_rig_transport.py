"""Transports through pyserial URLs: loop://, socket:// to the simulated rig, errors."""

import os

os.environ.setdefault("MPLBACKEND", "Agg")

import socket

import pytest

from iabcli.errors import InputError
from iabcli.rig import protocol as P
from iabcli.rig.simrig import RigServer, SimRig, SimRigConfig
from iabcli.rig.transport import LinkError, open_transport


def test_loop_url_echoes_bytes():
    t = open_transport("loop://")
    try:
        t.write(b"$1 READ*ABCD\n")
        assert t.read(0.5) == b"$1 READ*ABCD\n"
        assert t.read(0.01) == b""  # timeout: nothing
    finally:
        t.close()


def test_socket_url_reaches_the_simulated_rig():
    with RigServer(SimRig(SimRigConfig(channels=2))) as server:
        assert server.url.startswith("socket://127.0.0.1:")
        t = open_transport(server.url)
        try:
            t.write(P.encode(P.hello(0, "AB")))
            data = b""
            while not data.endswith(b"\n"):
                chunk = t.read(1.0)
                assert chunk, "no reply"
                data += chunk
            ack = P.parse_reply(P.decode_line(data[:-1]))
            assert ack.hello.channels == 2
        finally:
            t.close()


def test_server_binds_loopback_by_default():
    server = RigServer(SimRig())
    try:
        assert server.host == "127.0.0.1"
    finally:
        server._listener.close()


def test_second_connection_is_refused_while_one_is_open():
    with RigServer(SimRig()) as server:
        first = open_transport(server.url)
        try:
            s = socket.create_connection((server.host, server.port), timeout=1.0)
            s.settimeout(1.0)
            assert s.recv(10) == b""  # closed by the rig at once
            s.close()
        finally:
            first.close()


def test_unknown_scheme_is_an_input_error():
    with pytest.raises(InputError) as exc:
        open_transport("bogus://x")
    assert exc.value.key == "--rig"
    assert "cannot use rig URL 'bogus://x'" in exc.value.one_line()


def test_unreachable_rig_is_a_link_error():
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()  # nothing listens there now
    with pytest.raises(LinkError):
        open_transport(f"socket://127.0.0.1:{port}")
    with pytest.raises(LinkError):
        open_transport("/dev/nonexistent-iab-tty")


def test_read_after_peer_closes_is_a_link_error():
    rig = SimRig()
    with RigServer(rig) as server:
        t = open_transport(server.url)
        server.stop()
        with pytest.raises(LinkError):
            for _ in range(50):
                t.read(0.05)
        t.close()
