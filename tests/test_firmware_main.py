"""The board's own entry points (firmware/boot.py, main.py, iabfw/board.py, link.py) run under
CPython against fakes of MicroPython's ``machine``, ``micropython`` and ``usb.device`` modules:
the real boot order, HAL construction from config.py, WDT feeding, the loop, DTR loss and the
crash path, with a scripted host on the fake link."""

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent

DRIVER = textwrap.dedent(
    r'''
    import hashlib, hmac, json, os, runpy, sys, time, types
    sys.path.insert(0, {fw!r})
    LINK, SCRIPT = {link!r}, {script!r}
    KEY = bytes(range(32))
    log = {{"pins": {{}}, "i2c": [], "out": b"", "wdt": None, "feeds": 0, "reset": 0}}
    time.sleep_ms = lambda ms: time.sleep(ms / 1000)

    class Pin:
        OUT, IN, PULL_UP = 1, 0, 2
        def __init__(self, pid, mode=None, pull=None, value=None):
            self.id = pid
            if value is not None:
                self.value(value)
        def value(self, v=None):
            if v is None:  # the maintenance pin: pulled up (normal boot) or held low
                return 0 if SCRIPT == "maintenance" else 1
            log["pins"].setdefault(str(self.id), []).append(v)

    class I2C:
        def __init__(self, bid, sda=None, scl=None, freq=None):
            self.bid = bid
        def writeto(self, addr, data):
            log["i2c"].append([self.bid, addr, list(data)])
        def readfrom(self, addr, n):
            return bytes([0x06, 0x66 + 40])[:n]  # ABP: 40 counts above 0 psi

    class WDT:
        def __init__(self, timeout):
            log["wdt"] = timeout
        def feed(self):
            log["feeds"] += 1

    class Host:
        """Scripted host: HELLO, AUTH, SET, READ, then silence (the watchdog must vent)."""
        def __init__(self):
            hello = b"0 HELLO 2 " + b"A" * 32
            self.inbox = [b"\n$" + hello + b"*" + self.crc(hello) + b"\n"]
            self.t_quiet, self.t0 = None, time.monotonic()
        def crc(self, body):
            c = 0xFFFF
            for b in body:
                c ^= b << 8
                for _ in range(8):
                    c = ((c << 1) ^ 0x1021) & 0xFFFF if c & 0x8000 else (c << 1) & 0xFFFF
            return b"%04X" % c
        def mac(self, body, d=b"H"):
            return hmac.new(self.ks, d + body, hashlib.sha256).hexdigest()[:32].upper().encode()
        def on_reply(self, line):
            if line.startswith(b"$0 CHALLENGE"):
                rn, hn = line.split()[3].split(b"*")[0], b"A" * 32
                prefix = b"1 AUTH 2 40000 40000 50000"
                tag = hmac.new(KEY, b"iab-rig-v2-auth\0" + rn + b"\0" + hn + b"\0" + prefix,
                               hashlib.sha256).hexdigest().upper().encode()
                self.ks = hmac.new(KEY, b"iab-rig-v2-session\0" + rn + b"\0" + hn,
                                   hashlib.sha256).digest()
                body = prefix + b" " + tag
                self.inbox.append(b"$" + body + b"*" + self.crc(body) + b"\n")
            elif line.startswith(b"$1 ACK AUTH"):
                body, mac = line[1:].split(b"*")
                assert mac == self.mac(body, b"R")
                self.inbox.append(b"$2 SET 20000 30000*" + self.mac(b"2 SET 20000 30000") + b"\n")
            elif line.startswith(b"$2 ACK SET"):
                self.inbox.append(b"$3 READ*" + self.mac(b"3 READ") + b"\n")
            elif line.startswith(b"$3 ACK READ"):
                self.t_quiet = time.monotonic()  # now silent

    host = Host()
    dtr = [True]

    def link_read():
        if host.inbox:
            return host.inbox.pop(0)
        since = time.monotonic() - host.t_quiet if host.t_quiet is not None else -1.0
        if since > 0.2 and "at_0.2s" not in log:
            log["at_0.2s"] = {{p: v[-1] for p, v in log["pins"].items()}}
        if since > (0.3 if SCRIPT == "dtr" else 0.8) or time.monotonic() - host.t0 > 10:
            log["at_end"] = {{p: v[-1] for p, v in log["pins"].items()}}
            raise KeyboardInterrupt("test over")
        if LINK == "usb" and SCRIPT == "dtr" and host.t_quiet is not None:
            dtr[0] = False  # the host closes the port instead of going silent
        return b""

    def link_write(data):
        log["out"] += data
        for line in data.split(b"\n"):
            if line:
                host.on_reply(line)

    class UART:
        def __init__(self, uid, baudrate=None, tx=None, rx=None, rxbuf=None, timeout=None):
            log["uart"] = [uid, baudrate, rxbuf]
        def read(self):
            return link_read()
        def write(self, data):
            link_write(data)

    class CDCInterface:
        def init(self, **kw):
            log["cdc"] = kw
        def read(self, n):
            return link_read()
        def write(self, data):
            link_write(data)
        def is_open(self):
            return True
        @property
        def dtr(self):
            return dtr[0]

    def reset():
        log["reset"] += 1
        raise SystemExit(0)

    machine = types.ModuleType("machine")
    machine.Pin, machine.I2C, machine.WDT, machine.UART = Pin, I2C, WDT, UART
    machine.PWM = machine.ADC = None
    machine.idle = lambda: time.sleep(0.0005)
    machine.reset = reset
    micropython = types.ModuleType("micropython")
    micropython.const = lambda x: x
    micropython.kbd_intr = lambda c: log.__setitem__("kbd_intr", c)
    usb = types.ModuleType("usb")
    usb_device = types.ModuleType("usb.device")
    usb_device.get = lambda: types.SimpleNamespace(init=lambda *a, **k: None)
    usb_cdc = types.ModuleType("usb.device.cdc")
    usb_cdc.CDCInterface = CDCInterface
    usb.device, usb_device.cdc = usb_device, usb_cdc
    sys.modules.update({{"machine": machine, "micropython": micropython, "usb": usb,
                        "usb.device": usb_device, "usb.device.cdc": usb_cdc}})
    import config
    config.LINK = LINK
    config.KEY_FILE = {key!r}
    config.SENSOR_ZERO_MS = 0
    events = []
    runpy.run_path(os.path.join({fw!r}, "boot.py"), run_name="__boot__")
    log["after_boot"] = {{k: v[:] for k, v in log["pins"].items()}}
    try:
        g = runpy.run_path(os.path.join({fw!r}, "main.py"), run_name="__main__")
    except SystemExit:
        pass
    main = sys.modules.get("__main__")
    log["out"] = log["out"].decode()
    print(json.dumps(log))
    '''
)


def run_main(tmp_path, link, script="silence"):
    (tmp_path / "rig.key").write_text(bytes(range(32)).hex() + "\n")
    code = DRIVER.format(
        fw=str(REPO / "firmware"), link=link, script=script, key=str(tmp_path / "rig.key")
    )
    run = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=30, check=False
    )
    assert run.returncode == 0, run.stderr
    return json.loads(run.stdout.strip().splitlines()[-1]), run.stdout


@pytest.mark.parametrize("link", ["uart", "usb"])
def test_main_boots_vented_serves_a_session_and_vents_on_silence(tmp_path, link):
    log, stdout = run_main(tmp_path, link)
    vent_pins = ["10", "11", "12", "13"]
    # boot.py drove every vent pin low (de-energised: exhaust open, supply shut) first
    assert all(log["after_boot"][p] == [0] for p in vent_pins)
    assert log["wdt"] == 500 and log["feeds"] > 100 and log["kbd_intr"] == -1
    out = log["out"].splitlines()
    assert out[0].startswith("$0 CHALLENGE 2 ") and out[1].startswith("$1 ACK AUTH iab-fw-1.0-")
    fields = out[1].split("*")[0].split()
    assert fields[5:] == ["500", "2", "40000", "40000", "50000"]
    assert out[2].startswith("$2 ACK SET ") and " ACTIVE NONE 2 " in out[2]
    # the ABP reads 40 counts above 0x0666: 40 * 206843 / (0x3999 - 0x0666) = 631.2 Pa
    assert out[3].startswith("$3 ACK READ ")
    assert out[3].split("*")[0].split()[6:9] == ["2", "631", "631"]
    # the two session channels were driven (vent pins high) and still are 0.2 s into the
    # silence; by 0.8 s the 500 ms watchdog has vented them (low), before the crash path
    for p in ("10", "11"):
        assert 1 in log["pins"][p]
        assert log["at_0.2s"][p] == 1 and log["at_end"][p] == 0
    assert all(1 not in log["pins"][p] for p in ("12", "13"))  # outside the session
    # the DAC got MCP4728 multi-write commands towards the slewed setpoints, and zero last
    dac = [w for w in log["i2c"] if w[1] == 0x60]
    codes = {}
    for _, _, (cmd, hi, lo) in dac:
        codes.setdefault((cmd >> 1) & 3, []).append(((hi & 0x0F) << 8) | lo)
    assert max(codes[0]) > 0 and max(codes[1]) > max(codes[0])  # 30 kPa above 20 kPa
    assert max(codes[0]) <= round(20000 / 100000 * 4095) and codes[0][-1] == 0
    assert log["reset"] == 1  # the crash path (test over) vents and resets
    if link == "uart":
        assert "WATCHDOG" in stdout  # the console log names the vent (not on the USB link)


def test_usb_dtr_drop_vents_at_once(tmp_path):
    log, _ = run_main(tmp_path, "usb", script="dtr")
    assert log["cdc"]["rxbuf"] == 4096
    # DTR dropped right after the READ: vented within 0.2 s, long before the 500 ms watchdog
    for p in ("10", "11"):
        assert 1 in log["pins"][p] and log["at_0.2s"][p] == 0


def test_maintenance_boot_stays_vented_without_the_watchdog(tmp_path):
    log, stdout = run_main(tmp_path, "uart", script="maintenance")
    assert log["wdt"] is None and log["reset"] == 0 and log["out"] == ""
    assert "maintenance boot" in stdout
    assert all(v == [0] for v in log["pins"].values())  # only boot.py's vent levels
