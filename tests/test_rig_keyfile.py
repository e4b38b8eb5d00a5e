"""The rig key file: created 0600 (never replaced), refused when missing, malformed or too open."""

import os
import stat

import pytest

from iabcli.errors import InputError
from iabcli.rig.keyfile import KeyFileError, create_key, default_key_path, load_key


def test_default_path_follows_xdg(monkeypatch, tmp_path):
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "cfg"))
    assert default_key_path() == tmp_path / "cfg" / "iab" / "rig.key"
    monkeypatch.setenv("XDG_CONFIG_HOME", "")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert default_key_path() == tmp_path / "home" / ".config" / "iab" / "rig.key"


def test_create_makes_a_0600_key_once_and_load_reads_it(tmp_path):
    path = tmp_path / "iab" / "rig.key"
    key, created = create_key(path)
    assert created and len(key) == 32
    assert stat.S_IMODE(path.stat().st_mode) == 0o600
    assert stat.S_IMODE(path.parent.stat().st_mode) == 0o700
    assert path.read_text() == key.hex() + "\n"
    again, created2 = create_key(path)
    assert again == key and not created2  # an existing key is never replaced
    assert load_key(path) == key


def test_create_ignores_a_permissive_umask(tmp_path):
    old = os.umask(0)
    try:
        create_key(tmp_path / "k")
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "k").stat().st_mode) == 0o600


def test_missing_key_is_refused_naming_the_file(tmp_path):
    with pytest.raises(KeyFileError) as e:
        load_key(tmp_path / "none.key")
    assert isinstance(e.value, InputError)
    assert e.value.one_line().startswith(f"{tmp_path / 'none.key'}: rig key file not found")


@pytest.mark.parametrize("mode", [0o640, 0o604, 0o644, 0o660])
def test_group_or_world_accessible_key_is_refused(tmp_path, mode):
    path = tmp_path / "k"
    create_key(path)
    path.chmod(mode)
    with pytest.raises(KeyFileError, match="accessible by group or others"):
        load_key(path)


@pytest.mark.parametrize("text", ["", "abc\n", "zz" * 32 + "\n", "00" * 31 + "\n", "00" * 33])
def test_malformed_key_is_refused(tmp_path, text):
    path = tmp_path / "k"
    path.write_text(text)
    path.chmod(0o600)
    with pytest.raises(KeyFileError, match="64 hex digits") as e:
        load_key(path)
    assert e.value.line == 1


def test_upper_case_hex_is_accepted(tmp_path):
    path = tmp_path / "k"
    path.write_text("AB" * 32 + "\n")
    path.chmod(0o600)
    assert load_key(path) == bytes([0xAB]) * 32


def test_a_symlink_is_not_followed(tmp_path):
    real = tmp_path / "real"
    create_key(real)
    link = tmp_path / "link"
    link.symlink_to(real)
    with pytest.raises(KeyFileError):
        load_key(link)
