"""Protocol v2 authentication: the AUTH tag binds key, both nonces and the limits; fresh nonces.
(The spec's handshake vectors are checked in tests/test_rig_protocol.py.)"""

import pytest

from iabcli.rig import auth as A
from iabcli.rig import protocol as P

TEST_KEY = bytes(range(32))


def test_auth_tag_binds_nonces_limits_and_key():
    hn, rn = A.new_nonce(), A.new_nonce()
    lim = P.SessionLimits((50000, 60000), 1000)
    frame = A.auth_frame(TEST_KEY, rn, hn, lim)
    assert A.verify_auth(frame, TEST_KEY, rn, hn, 8) == lim
    assert A.verify_auth(frame, bytes(32), rn, hn, 8) is None  # wrong key
    assert A.verify_auth(frame, TEST_KEY, A.new_nonce(), hn, 8) is None  # other challenge
    assert A.verify_auth(frame, TEST_KEY, rn, A.new_nonce(), 8) is None  # other HELLO
    assert A.verify_auth(frame, TEST_KEY, rn, hn, 1) is None  # more channels than the rig
    widened = P.Frame(1, "AUTH", ("2", "50000", "99999", *frame.fields[3:]))
    assert A.verify_auth(widened, TEST_KEY, rn, hn, 8) is None  # a limit changed in transit


def test_nonces_are_fresh():
    assert len({A.new_nonce() for _ in range(100)}) == 100
    assert all(P.is_nonce(A.new_nonce()) for _ in range(10))


def test_session_limits_are_validated():
    with pytest.raises(ValueError):
        P.SessionLimits((), 10)
    with pytest.raises(ValueError):
        P.SessionLimits((0,), 10)
    with pytest.raises(ValueError):
        P.SessionLimits((1000,), 0)
