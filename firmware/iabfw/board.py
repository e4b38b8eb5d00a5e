# ruff: noqa: UP031 - %-formatting on purpose: MicroPython ports differ in f-string support
"""Build the HAL from ``config.py`` (``make_hal`` needs MicroPython's ``machine``).

``check_config`` and ``pin_roles`` are pure and run on the host too: the tests check every
combination of board, regulator, sensor and link for pins that serve two roles.
"""

from . import drivers
from .hal import Hal, ProportionalChannel, SolenoidPairChannel

REGULATORS = ("mcp4728", "mcp4725", "pwm", "pair")
SENSORS = ("abp", "mprls", "adc")
LINKS = ("usb", "uart")
BOARDS = ("rp2040", "esp32")


def pin_roles(cfg):
    """``{pin: [role, ...]}`` for the pins ``cfg`` uses (the vent pin may serve a manifold)."""
    board = cfg.PINS[cfg.BOARD]
    roles = {}

    def use(pin, role):
        if pin is None:
            raise ValueError(role + ": no pin configured")
        roles.setdefault(pin, []).append(role)

    if cfg.LINK == "uart":
        use(board["uart"]["tx"], "uart tx")
        use(board["uart"]["rx"], "uart rx")
    buses = []
    if cfg.REGULATOR in ("mcp4728", "mcp4725"):
        buses.append("dac")
    if cfg.SENSOR in ("abp", "mprls"):
        buses.append("sensors")
    for name in buses:
        _id, sda, scl, _f = board["i2c"][name]
        use(sda, "i2c " + name + " sda")
        use(scl, "i2c " + name + " scl")
    use(board["maintenance"], "maintenance")
    vents = {}
    for i in range(cfg.CHANNELS):
        ch = board["channels"][i]
        vents.setdefault(ch["vent"], []).append(i)
        if cfg.REGULATOR == "pwm":
            use(ch["pwm"], "ch%d pwm" % i)
        elif cfg.REGULATOR == "pair":
            use(ch["fill"], "ch%d fill" % i)
            use(ch["exhaust"], "ch%d exhaust" % i)
        if cfg.SENSOR == "adc":
            use(ch["adc"], "ch%d adc" % i)
    for pin, chans in vents.items():
        use(pin, "vent " + ",".join([str(i) for i in chans]))
    return roles


def check_config(cfg):
    """A list of problems with ``cfg`` (empty if it is usable)."""
    errors = []
    if cfg.BOARD not in BOARDS:
        errors.append("BOARD must be one of " + ", ".join(BOARDS))
        return errors
    if cfg.REGULATOR not in REGULATORS:
        errors.append("REGULATOR must be one of " + ", ".join(REGULATORS))
    if cfg.SENSOR not in SENSORS:
        errors.append("SENSOR must be one of " + ", ".join(SENSORS))
    if cfg.LINK not in LINKS:
        errors.append("LINK must be one of " + ", ".join(LINKS))
    if cfg.LINK == "usb" and cfg.BOARD == "esp32":
        errors.append("LINK usb needs native USB (RP2040); the ESP32 uses a UART")
    if not 1 <= cfg.CHANNELS <= len(cfg.PINS[cfg.BOARD]["channels"]):
        errors.append("CHANNELS must be 1..%d" % len(cfg.PINS[cfg.BOARD]["channels"]))
        return errors
    if len(cfg.LIMITS_PA) != cfg.CHANNELS:
        errors.append("LIMITS_PA needs one limit per channel")
    for lim in cfg.LIMITS_PA:
        if not 0 < lim <= 999999:
            errors.append("LIMITS_PA: each limit in 1..999999 Pa")
    if max(cfg.LIMITS_PA) + cfg.OVERPRESSURE_MARGIN_PA >= cfg.SENSOR_RANGE_PA[1]:
        errors.append(
            "LIMITS_PA + OVERPRESSURE_MARGIN_PA must be below the sensor's full scale "
            "(SENSOR_RANGE_PA), or an over-pressure cannot be measured"
        )
    if cfg.SENSOR == "mprls" and cfg.CHANNELS > 1:
        errors.append("SENSOR mprls: one MPRLS per bus (fixed address 0x18)")
    if cfg.CONTROL_PERIOD_MS > 10:
        errors.append("CONTROL_PERIOD_MS must be <= 10 (over-pressure check)")
    if cfg.REGULATOR == "mcp4728" and cfg.CHANNELS > 4:
        errors.append("REGULATOR mcp4728: 4 channels per chip")
    if errors:
        return errors
    try:
        roles = pin_roles(cfg)
    except ValueError as exc:
        return [str(exc)]
    for pin in sorted(roles):
        if len(roles[pin]) > 1:
            errors.append("pin %d serves %s" % (pin, " and ".join(roles[pin])))
    return errors


def make_hal(cfg):
    """The HAL for ``cfg`` on the board (vented on return: every vent valve open)."""
    from machine import ADC, I2C, PWM, Pin

    errors = check_config(cfg)
    if errors:
        raise ValueError("config.py: " + "; ".join(errors))
    board = cfg.PINS[cfg.BOARD]
    buses = {}

    def bus(name):
        if name not in buses:
            bid, sda, scl, freq = board["i2c"][name]
            buses[name] = I2C(bid, sda=Pin(sda), scl=Pin(scl), freq=freq)
        return buses[name]

    vent_pins = []
    vents = []
    chans = []
    p_lo, p_hi = cfg.SENSOR_RANGE_PA
    for i in range(cfg.CHANNELS):
        pins = board["channels"][i]
        if pins["vent"] not in vent_pins:
            vent_pins.append(pins["vent"])
            vents.append(drivers.NormallyOpenVent(Pin(pins["vent"], Pin.OUT, value=0)))
        vi = vent_pins.index(pins["vent"])
        if cfg.SENSOR == "abp":
            sensor = drivers.AbpI2cSensor(bus("sensors"), p_lo, p_hi, cfg.ABP_ADDRS[i])
        elif cfg.SENSOR == "mprls":
            sensor = drivers.MprlsSensor(bus("sensors"), addr=cfg.MPRLS_ADDR)
        else:
            sensor = drivers.AnalogSensor(ADC(Pin(pins["adc"])), p_lo, p_hi)
        fs = cfg.REGULATOR_FULL_SCALE_PA
        if cfg.REGULATOR == "pair":
            pair = drivers.SolenoidPair(
                Pin(pins["fill"], Pin.OUT, value=0), Pin(pins["exhaust"], Pin.OUT, value=0)
            )
            chans.append(SolenoidPairChannel(pair, sensor, vi))
            continue
        if cfg.REGULATOR == "mcp4728":
            reg = drivers.Mcp4728Regulator(bus("dac"), i, fs, cfg.MCP4728_ADDR)
        elif cfg.REGULATOR == "mcp4725":
            reg = drivers.Mcp4725Regulator(bus("dac"), fs, cfg.MCP4725_ADDRS[i])
        else:
            reg = drivers.PwmRegulator(PWM(Pin(pins["pwm"])), fs)
        chans.append(ProportionalChannel(reg, sensor, vi))
    return Hal(chans, vents)


def vent_pins_low(cfg):
    """Drive every vent GPIO to its de-energised level at once (``boot.py``: before anything)."""
    from machine import Pin

    board = cfg.PINS[cfg.BOARD]
    for ch in board["channels"]:
        for role in ("vent", "fill", "exhaust"):
            if ch.get(role) is not None and (role == "vent" or cfg.REGULATOR == "pair"):
                Pin(ch[role], Pin.OUT, value=0)


def load_key(path):
    """The 32-byte key from ``path`` (64 hex digits + LF), or None if missing or malformed."""
    import binascii

    try:
        with open(path) as f:
            text = f.read().strip()
    except OSError:
        return None
    if len(text) != 64:
        return None
    try:
        return binascii.unhexlify(text)
    except ValueError:
        return None
