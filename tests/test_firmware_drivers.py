"""Device drivers, HAL and board configuration of the firmware (firmware/iabfw/drivers.py,
hal.py, board.py, config.py) against fakes of MicroPython's machine objects and the datasheets'
formulas written out independently here."""

import importlib.util
import itertools
import sys
import types
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
sys.path.append(str(REPO / "firmware"))

from iabfw import board, drivers  # noqa: E402
from iabfw.hal import Hal, ProportionalChannel, SolenoidPairChannel  # noqa: E402
from iabfw_host.plant import Plant, SimManifold, SimPair, SimSensor  # noqa: E402

PSI = 6894.757293168


class Pin:
    def __init__(self):
        self.v = None

    def value(self, v=None):
        if v is None:
            return self.v
        self.v = v


class I2C:
    def __init__(self, reply=b""):
        self.writes = []
        self.reply = reply

    def writeto(self, addr, data):
        self.writes.append((addr, bytes(data)))

    def readfrom(self, addr, n):
        return self.reply[:n]


class PWM:
    def __init__(self):
        self.f = None
        self.d = None

    def freq(self, f):
        self.f = f

    def duty_u16(self, d):
        self.d = d


def test_normally_open_vent_is_open_when_de_energised():
    ex, sup = Pin(), Pin()
    v = drivers.NormallyOpenVent(ex, sup)
    assert (ex.v, sup.v, v.is_open()) == (0, 0, True)
    v.close()
    assert (ex.v, sup.v, v.is_open()) == (1, 1, False)
    v.open()
    assert (ex.v, sup.v) == (0, 0)
    inv = drivers.NormallyOpenVent(Pin(), active_high=False)
    assert inv.exhaust_pin.v == 1


def test_mcp4725_fast_write_bytes():
    bus = I2C()
    r = drivers.Mcp4725Regulator(bus, 100000, addr=0x62)
    assert bus.writes[-1] == (0x62, bytes([0, 0]))
    r.set_pa(50000)  # code round(0.5 * 4095) = 2048 = 0x800
    assert bus.writes[-1] == (0x62, bytes([0x08, 0x00]))
    r.set_pa(250000)  # clipped at full scale: 4095
    assert bus.writes[-1] == (0x62, bytes([0x0F, 0xFF]))
    r.set_pa(-5)
    assert bus.writes[-1] == (0x62, bytes([0, 0]))


def test_mcp4728_multi_write_bytes():
    bus = I2C()
    r = drivers.Mcp4728Regulator(bus, 3, 100000)
    r.set_pa(25000)  # code round(0.25 * 4095) = 1024 = 0x400; 0b01000 110 = 0x46
    assert bus.writes[-1] == (0x60, bytes([0x46, 0x04, 0x00]))
    with pytest.raises(ValueError):
        drivers.Mcp4728Regulator(bus, 4, 1)


def test_pwm_regulator_duty():
    pwm = PWM()
    r = drivers.PwmRegulator(pwm, 80000)
    assert pwm.f == 20000 and pwm.d == 0
    r.set_pa(20000)
    assert pwm.d == round(0.25 * 65535)


def test_abp_conversion_matches_the_transfer_function():
    s = drivers.AbpI2cSensor(I2C(), 0, 15 * PSI)
    # 10 % of 2^14 counts is 0 psi, 90 % is 15 psi; status bits 15-14
    assert s.convert(bytes([0x06, 0x66])) == pytest.approx(0.0, abs=1e-9)
    assert s.convert(bytes([0x39, 0x99])) == pytest.approx(15 * PSI)
    mid = (0x0666 + 0x3999) // 2
    assert s.convert(bytes([mid >> 8, mid & 0xFF])) == pytest.approx(7.5 * PSI, rel=1e-3)
    assert s.convert(bytes([0xC0 | 0x10, 0])) is None  # diagnostic fault
    for _ in range(20):
        assert s.convert(bytes([0x80 | 0x06, 0x66])) is not None  # stale, tolerated
    assert s.convert(bytes([0x80 | 0x06, 0x66])) is None  # too many stale in a row


def test_mprls_conversion_and_zero():
    s = drivers.MprlsSensor(I2C(), 0, 25 * PSI)
    assert s.i2c.writes[-1] == (0x18, b"\xaa\x00\x00")
    counts = 0x19999A + (0xE66666 - 0x19999A) // 2  # 12.5 psi absolute
    raw = bytes([0x40, counts >> 16, (counts >> 8) & 0xFF, counts & 0xFF])
    assert s.convert(raw) == pytest.approx(12.5 * PSI - 101325.0, abs=1.0)
    assert s.convert(bytes([0x60, 0, 0, 0])) == s._last  # busy: previous value
    assert s.convert(bytes([0x44, 0, 0, 0])) is None  # integrity error
    assert s.convert(bytes([0x00, 0, 0, 0])) is None  # not powered
    s.i2c.reply = raw
    s.zero()
    assert s.read_pa() == pytest.approx(0.0, abs=1e-6)


def test_analog_sensor_and_open_wire():
    class Adc:
        u = 0

        def read_u16(self):
            return self.u

    adc = Adc()
    s = drivers.AnalogSensor(adc, 0, 100000)
    adc.u = round(0.5 * 65535)  # 50 % of supply = mid-span of 10..90 %
    assert s.read_pa() == pytest.approx(50000, abs=5)
    adc.u = 0  # open wire
    assert s.read_pa() is None


def test_solenoid_pair_loop_holds_the_setpoint_on_the_plant():
    plant = Plant(1, noise_pa=20.0, seed=3)
    ch = SolenoidPairChannel(SimPair(plant, 0), SimSensor(plant, 0), 0, band_pa=500)
    hal = Hal([ch], [SimManifold(plant, 0)])
    t = 0.0
    plant.advance(t)
    trace = []
    for _ in range(1500):  # 3 s at 2 ms
        t += 0.002
        plant.advance(t)
        meas = hal.read()
        hal.drive([30000.0], meas, 1, 2)
        trace.append(plant.p[0])
    settled = trace[-500:]
    # bang-bang: within the band, plus what one minimum pulse (4 ms) of the fastest flow adds,
    # plus the sensor noise's 4 sigma (the loop switches on noisy readings)
    fastest = max(plant.supply - 30000, 30000) / plant.tau_f  # Pa/s
    bound = 500 + fastest * 0.004 + 4 * 20
    assert max(abs(p - 30000) for p in settled) < bound
    assert abs(sum(settled) / len(settled) - 30000) < 500
    hal.vent()
    for _ in range(200):
        t += 0.002
        plant.advance(t)
    assert plant.p[0] < 50  # vent valve + pair exhaust: 30 kPa e-folds in < 30 ms


def test_hal_shared_manifold_opens_if_any_channel_is_not_driven():
    class Dev:
        def __init__(self):
            self.cmd = None

        def set_pa(self, p):
            self.cmd = p

        def zero(self):
            self.cmd = 0.0

        def read_pa(self):
            return 0.0

    devs = [Dev() for _ in range(3)]
    v0, v1 = drivers.NormallyOpenVent(Pin()), drivers.NormallyOpenVent(Pin())
    hal = Hal([ProportionalChannel(devs[0], devs[0], 0), ProportionalChannel(devs[1], devs[1], 0),
               ProportionalChannel(devs[2], devs[2], 1)], [v0, v1])  # fmt: skip
    hal.drive([1000.0, 2000.0, 3000.0], [0, 0, 0], 3, 2)
    assert not v0.is_open() and not v1.is_open() and [d.cmd for d in devs] == [1000, 2000, 3000]
    hal.drive([1000.0, 2000.0, 3000.0], [0, 0, 0], 1, 2)  # channel 1 not driven: manifold 0 opens
    assert v0.is_open() and v1.is_open() and [d.cmd for d in devs] == [0, 0, 0]
    with pytest.raises(ValueError):
        Hal([ProportionalChannel(devs[0], devs[0], 2)], [v0])


def load_config():
    spec = importlib.util.spec_from_file_location("fw_config", REPO / "firmware" / "config.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_shipped_config_is_valid():
    cfg = load_config()
    assert board.check_config(cfg) == []
    assert len(cfg.LIMITS_PA) == cfg.CHANNELS and max(cfg.LIMITS_PA) <= 103421
    assert max(cfg.LIMITS_PA) + cfg.OVERPRESSURE_MARGIN_PA < cfg.SENSOR_RANGE_PA[1]


COMBOS = list(itertools.product(board.BOARDS, board.REGULATORS, ("abp", "adc"), board.LINKS))


@pytest.mark.parametrize("board_name,reg,sensor,link", COMBOS)
def test_no_pin_serves_two_roles(board_name, reg, sensor, link):
    cfg = types.SimpleNamespace(**{k: v for k, v in vars(load_config()).items() if k.isupper()})
    cfg.BOARD, cfg.REGULATOR, cfg.SENSOR, cfg.LINK = board_name, reg, sensor, link
    cfg.CHANNELS = 3 if (sensor == "adc" and board_name == "rp2040") else 4
    cfg.LIMITS_PA = cfg.LIMITS_PA[: cfg.CHANNELS]
    errors = board.check_config(cfg)
    if link == "usb" and board_name == "esp32":
        assert errors == ["LINK usb needs native USB (RP2040); the ESP32 uses a UART"]
        return
    assert errors == []
    roles = board.pin_roles(cfg)
    assert all(len(r) == 1 for r in roles.values())


def test_config_problems_are_named():
    cfg = types.SimpleNamespace(**{k: v for k, v in vars(load_config()).items() if k.isupper()})
    cfg.SENSOR = "adc"  # 4 channels but the Pico has 3 ADC pins
    assert board.check_config(cfg) == ["ch3 adc: no pin configured"]
    cfg.SENSOR, cfg.REGULATOR = "abp", "pair"
    cfg.PINS = {"rp2040": dict(cfg.PINS["rp2040"], maintenance=14)}
    assert board.check_config(cfg) == ["pin 14 serves maintenance and ch0 fill"]
    cfg.CONTROL_PERIOD_MS = 20
    assert "CONTROL_PERIOD_MS must be <= 10 (over-pressure check)" in board.check_config(cfg)
    cfg.SENSOR_RANGE_PA = (0, 103421)  # a 15 psi sensor cannot see 103.4 kPa + 5 kPa
    assert any("over-pressure cannot be measured" in e for e in board.check_config(cfg))


def test_key_loading(tmp_path):
    (tmp_path / "k").write_text("ab" * 32 + "\n")
    assert board.load_key(str(tmp_path / "k")) == bytes([0xAB]) * 32
    (tmp_path / "bad").write_text("zz" * 32)
    assert board.load_key(str(tmp_path / "bad")) is None
    assert board.load_key(str(tmp_path / "missing")) is None


def test_pin_table_in_the_docs_is_generated_from_the_config():
    spec = importlib.util.spec_from_file_location(
        "fw_figures", REPO / "scripts" / "make_firmware_figures.py"
    )
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    doc = (REPO / "docs" / "firmware.md").read_text()
    assert mod.render(doc, load_config()) == doc
