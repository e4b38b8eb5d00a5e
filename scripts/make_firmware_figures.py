"""Draw the reference valve controller's wiring and pneumatic diagrams from firmware/config.py.

    python scripts/make_firmware_figures.py          # docs/img/firmware-wiring.png,
                                                     # docs/img/firmware-pneumatics.png and the
                                                     # pin table in docs/firmware.md
    python scripts/make_firmware_figures.py --check  # exit 1 if the pin table is stale
    python scripts/make_firmware_figures.py --bench [SECONDS]
        # also run benchmarks/bench_rig.py --rig pty and --rig serve (same machine, one after
        # the other) and paste their output verbatim into docs/firmware.md

Every pin label is read from the shipped ``firmware/config.py`` (the RP2040 map with the
configured regulator, sensor and link), so neither figure nor table can drift from the firmware.
"""

from __future__ import annotations

import importlib.util
import os
import sys
from pathlib import Path

os.environ.setdefault("MPLBACKEND", "Agg")

import matplotlib.pyplot as plt
from matplotlib.patches import FancyBboxPatch

REPO = Path(__file__).resolve().parent.parent
OUT = REPO / "docs" / "img"


def load_config():
    spec = importlib.util.spec_from_file_location("fw_config", REPO / "firmware" / "config.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def box(ax, x, y, w, h, title, lines=(), color="#dde8f5"):
    ax.add_patch(
        FancyBboxPatch(
            (x, y), w, h, boxstyle="round,pad=0.02,rounding_size=0.08", fc=color, ec="#334", lw=1.2
        )
    )
    ax.text(x + w / 2, y + h - 0.18, title, ha="center", va="top", fontsize=8.5, weight="bold")
    for i, text in enumerate(lines):
        ax.text(x + w / 2, y + h - 0.5 - 0.26 * i, text, ha="center", va="top", fontsize=6.8)


def wire(ax, pts, label="", color="#333", lw=1.3, label_at=0, dy=0.08, ls="-"):
    xs, ys = zip(*pts, strict=True)
    ax.plot(xs, ys, color=color, lw=lw, ls=ls, solid_capstyle="round")
    if label:
        (x0, y0), (x1, y1) = pts[label_at], pts[label_at + 1]
        ax.text(
            (x0 + x1) / 2,
            (y0 + y1) / 2 + dy,
            label,
            ha="center",
            va="bottom",
            fontsize=6.3,
            color=color,
        )


def wiring(cfg, path: Path) -> None:
    pins = cfg.PINS["rp2040"]
    ch = pins["channels"]
    n = cfg.CHANNELS
    fig, ax = plt.subplots(figsize=(11, 6.6))
    ax.set_xlim(0, 16)
    ax.set_ylim(0, 10)
    ax.axis("off")
    dac_id, dac_sda, dac_scl, _ = pins["i2c"]["dac"]
    s_id, s_sda, s_scl, _ = pins["i2c"]["sensors"]
    box(
        ax,
        0.3,
        6.6,
        2.4,
        2.2,
        "Host PC",
        ["iab run-schedule", "pyserial, /dev/ttyACM*", "key ~/.config/iab/rig.key"],
        "#eeeeee",
    )
    box(
        ax,
        4.0,
        3.2,
        3.2,
        5.6,
        "Raspberry Pi Pico (RP2040)",
        [
            "MicroPython + firmware/",
            f"I2C{dac_id}: GP{dac_sda} SDA, GP{dac_scl} SCL",
            f"I2C{s_id}: GP{s_sda} SDA, GP{s_scl} SCL",
            "vent GPIOs: " + ", ".join(f"GP{ch[i]['vent']}" for i in range(n)),
            f"maintenance: GP{pins['maintenance']} (low at reset)",
            f"machine.WDT {cfg.WDT_MS} ms",
            f"watchdog {cfg.WATCHDOG_MS} ms",
            "VSYS 5 V, 3V3 out to logic",
        ],
        "#d7ecd9",
    )
    wire(ax, [(2.7, 7.6), (4.0, 7.6)], "USB CDC (DTR = link)", "#1f5fa8")
    box(
        ax,
        8.4,
        6.9,
        2.6,
        1.9,
        "MCP4728 quad DAC",
        [f"addr 0x{cfg.MCP4728_ADDR:02X}, VDD 3.3 V", "VA..VD: 0-3.3 V"],
        "#f6e6c8",
    )
    wire(ax, [(7.2, 7.8), (8.4, 7.8)], f"GP{dac_sda}/GP{dac_scl} I2C{dac_id}", "#8a5a00")
    box(
        ax,
        8.4,
        4.6,
        2.6,
        1.9,
        "Op-amp x3 (0-10 V)",
        ["LM358 at 24 V, gain 3.03", "(20 k / 9.9 k), 4 channels"],
        "#f6e6c8",
    )
    wire(ax, [(9.7, 6.9), (9.7, 6.5)], "", "#8a5a00")
    box(
        ax,
        12.2,
        4.6,
        3.4,
        1.9,
        f"{n} x SMC ITV0010",
        ["electro-pneumatic regulator", "0-10 V in -> 0.001-0.1 MPa", "24 V supply"],
        "#f3d5d5",
    )
    wire(ax, [(11.0, 5.5), (12.2, 5.5)], "0-10 V command", "#8a5a00")
    box(
        ax,
        8.4,
        1.0,
        2.6,
        2.6,
        f"{2 * n} x AO3400A low side",
        ["gate 100 R, 10 k pull-down", "1N5819 flyback per coil", "coils at 24 V"],
        "#e5dcf3",
    )
    wire(
        ax,
        [(7.2, 3.6), (7.7, 3.6), (7.7, 2.3), (8.4, 2.3)],
        "GP" + "/".join(str(ch[i]["vent"]) for i in range(n)),
        "#5b3c99",
        label_at=1,
        dy=0.05,
    )
    box(
        ax,
        12.2,
        1.0,
        3.4,
        2.6,
        "Per channel manifold",
        [
            "NO exhaust solenoid (vents",
            "when unpowered) + NC supply",
            "solenoid, one MOSFET each",
        ],
        "#f3d5d5",
    )
    wire(ax, [(11.0, 2.3), (12.2, 2.3)], "coil low side", "#5b3c99")
    box(
        ax,
        4.0,
        0.4,
        3.2,
        2.3,
        f"{n} x Honeywell ABP I2C",
        [
            "ABPDANN030PG2A3 ... 5A3",
            "0-30 psi gauge, 3.3 V",
            "addr " + " ".join(f"0x{a:02X}" for a in cfg.ABP_ADDRS[:n]),
        ],
        "#dde8f5",
    )
    wire(ax, [(5.6, 3.2), (5.6, 2.7)], "", "#1f7a1f")
    ax.text(
        5.75, 2.9, f"GP{s_sda}/GP{s_scl} I2C{s_id}, 4.7 k pull-ups", fontsize=6.3, color="#1f7a1f"
    )
    box(
        ax,
        0.3,
        2.6,
        2.6,
        2.8,
        "Power",
        [
            "Mean Well LRS-50-24: 24 V",
            "Pololu D24V10F5: 5 V -> VSYS",
            "common ground",
            "E-stop breaks the 24 V coil rail",
            "(coils off = vented)",
        ],
        "#eeeeee",
    )
    wire(ax, [(2.9, 4.4), (4.0, 4.4)], "5 V", "#a00")
    wire(ax, [(1.6, 2.6), (1.6, 0.2), (14.0, 0.2), (14.0, 1.0)], "24 V coils", "#a00", label_at=1)
    wire(ax, [(14.0, 6.5), (14.0, 6.9), (15.8, 6.9)], "", "#a00")
    ax.text(14.1, 7.0, "24 V regulators", fontsize=6.3, color="#a00")
    ax.set_title("Reference valve controller: wiring (pins from firmware/config.py)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=150)
    plt.close(fig)


def pneumatics(cfg, path: Path) -> None:
    fig, ax = plt.subplots(figsize=(11, 4.2))
    ax.set_xlim(0, 16)
    ax.set_ylim(0, 6)
    ax.axis("off")
    box(ax, 0.2, 2.2, 2.0, 1.6, "Supply", ["compressed air", "0.2-0.7 MPa"], "#eeeeee")
    box(
        ax,
        2.8,
        2.2,
        2.3,
        1.6,
        "Filter-regulator",
        ["SMC AW20-02", "set 0.15 MPa (ITV0010: <= 0.2)"],
        "#dde8f5",
    )
    wire(ax, [(2.2, 3.0), (2.8, 3.0)])
    box(ax, 5.8, 2.2, 2.1, 1.6, "NC supply valve", ["closed when", "de-energised"], "#f3d5d5")
    wire(ax, [(5.1, 3.0), (5.8, 3.0)])
    box(ax, 8.6, 2.2, 2.2, 1.6, "ITV0010", ["proportional", "regulator"], "#f6e6c8")
    wire(ax, [(7.9, 3.0), (8.6, 3.0)])
    box(ax, 12.6, 2.2, 2.6, 1.6, "Bladder (IAB)", ["+ ABP sensor tap"], "#d7ecd9")
    wire(ax, [(10.8, 3.0), (12.6, 3.0)])
    box(ax, 10.9, 4.2, 2.6, 1.5, "NO exhaust valve", ["open when", "de-energised"], "#f3d5d5")
    wire(ax, [(11.7, 3.0), (11.7, 4.2)])
    ax.text(13.6, 4.9, "to atmosphere", fontsize=7)
    wire(ax, [(13.5, 4.9), (13.55, 4.9)])
    limit = max(cfg.LIMITS_PA) / 1000
    box(
        ax,
        10.9,
        0.2,
        2.6,
        1.5,
        "Relief valve",
        [f"cracks <= {limit:g} kPa", "per channel"],
        "#e5dcf3",
    )
    wire(ax, [(11.7, 3.0), (11.7, 1.7)])
    ax.text(
        0.2,
        5.3,
        "one line per channel; the exhaust valve's orifice is sized so it vents faster "
        "than the regulator can fill",
        fontsize=7.5,
    )
    ax.set_title(
        "Pneumatic circuit of one channel (fails vented: power off = supply shut, exhaust open)",
        fontsize=10,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=150)
    plt.close(fig)


DOC = REPO / "docs" / "firmware.md"
BEGIN = "<!-- pins:begin (generated by scripts/make_firmware_figures.py; do not edit) -->"
END = "<!-- pins:end -->"


def pin_table(cfg) -> str:
    rows = ["| board | role | pins |", "|---|---|---|"]
    for board in ("rp2040", "esp32"):
        pins = cfg.PINS[board]
        g = "GP" if board == "rp2040" else "GPIO"
        u = pins["uart"]
        rows.append(f"| {board} | UART{u['id']} (LINK uart) | TX {g}{u['tx']}, RX {g}{u['rx']} |")
        for name, (bid, sda, scl, freq) in pins["i2c"].items():
            rows.append(
                f"| {board} | I²C{bid} ({name}) | SDA {g}{sda}, SCL {g}{scl}, {freq // 1000} kHz |"
            )
        rows.append(f"| {board} | maintenance (low at reset) | {g}{pins['maintenance']} |")
        for i, ch in enumerate(pins["channels"]):
            parts = [f"vent {g}{ch['vent']}", f"PWM {g}{ch['pwm']}"]
            parts.append(f"fill/exhaust {g}{ch['fill']}/{g}{ch['exhaust']}")
            parts.append(f"ADC {g}{ch['adc']}" if ch["adc"] is not None else "no ADC")
            rows.append(f"| {board} | channel {i} | {', '.join(parts)} |")
    rows.append("")
    rows.append(
        f"Shipped configuration: `BOARD = {cfg.BOARD!r}`, {cfg.CHANNELS} channels, "
        f"`REGULATOR = {cfg.REGULATOR!r}` (MCP4728 at 0x{cfg.MCP4728_ADDR:02X}), "
        f"`SENSOR = {cfg.SENSOR!r}` (ABP at "
        + ", ".join(f"0x{a:02X}" for a in cfg.ABP_ADDRS[: cfg.CHANNELS])
        + f"), `LINK = {cfg.LINK!r}`; limits {', '.join(str(x) for x in cfg.LIMITS_PA)} Pa, "
        f"rate {cfg.RATE_PA_S} Pa/s, watchdog {cfg.WATCHDOG_MS} ms, machine.WDT {cfg.WDT_MS} ms, "
        f"control cycle {cfg.CONTROL_PERIOD_MS} ms, over-pressure margin "
        f"{cfg.OVERPRESSURE_MARGIN_PA} Pa for {cfg.OVERPRESSURE_MS} ms. A PWM, pair or ADC role "
        "is used only when the configuration selects it; the tests check every combination for "
        "pins that serve two roles."
    )
    return "\n".join(rows)


def render(doc: str, cfg) -> str:
    head, rest = doc.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    return f"{head}{BEGIN}\n{pin_table(cfg)}\n{END}{tail}"


BENCH_BEGIN = (
    "<!-- bench:begin (generated by scripts/make_firmware_figures.py --bench; do not edit) -->"
)
BENCH_END = "<!-- bench:end -->"


def bench_block(seconds: float) -> str:
    import platform
    import subprocess

    out = []
    for rig in ("pty", "serve"):
        load = os.getloadavg()[0]
        cmd = [sys.executable, str(REPO / "benchmarks" / "bench_rig.py"), "--rig", rig]
        cmd += ["--duration", f"{seconds:g}"]
        run = subprocess.run(cmd, capture_output=True, text=True, check=True, cwd=REPO)
        out += [f"$ python benchmarks/bench_rig.py --rig {rig} --duration {seconds:g}"]
        out += [f"# load average before the run: {load:.2f} on {os.cpu_count()} CPUs"]
        out += [*run.stdout.strip().splitlines(), ""]
    head = (
        f"Measured on {platform.machine()} Linux, Python {platform.python_version()}, "
        "the two runs one after the other on the same machine (a shared machine: the load "
        "average is printed with each run; jitter is dominated by it):"
    )
    return head + "\n\n```text\n" + "\n".join(out).rstrip() + "\n```"


PROBE_BEGIN = (
    "<!-- probe:begin (generated by scripts/make_firmware_figures.py --bench; do not edit) -->"
)
PROBE_END = "<!-- probe:end -->"


def probe_block() -> str:
    """``iab rig probe`` against ``iab rig serve --firmware`` (real processes, a scratch key)."""
    import subprocess
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        key = str(Path(tmp) / "rig.key")
        serve = [sys.executable, "-m", "iabcli", "rig", "serve", "--firmware", "--channels", "4"]
        serve += ["--limit", "103.4 kPa", "--key-file", key]
        proc = subprocess.Popen(serve, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
        try:
            path = proc.stdout.readline().decode().strip()
            probe = [sys.executable, "-m", "iabcli", "rig", "probe", path, "--channels", "4"]
            run = subprocess.run(
                [*probe, "--key-file", key], check=False, capture_output=True, text=True
            )
        finally:
            proc.terminate()
            proc.wait(timeout=10)
    if run.returncode != 0:
        raise SystemExit(f"probe failed: {run.stderr}")
    return f"```console\n$ iab rig probe {path} --channels 4\n{run.stdout.rstrip()}\n```"


def render_bench(doc: str, seconds: float) -> str:
    head, rest = doc.split(BENCH_BEGIN, 1)
    _, tail = rest.split(BENCH_END, 1)
    doc = f"{head}{BENCH_BEGIN}\n{bench_block(seconds)}\n{BENCH_END}{tail}"
    head, rest = doc.split(PROBE_BEGIN, 1)
    _, tail = rest.split(PROBE_END, 1)
    return f"{head}{PROBE_BEGIN}\n{probe_block()}\n{PROBE_END}{tail}"


def main() -> None:
    cfg = load_config()
    sys.path.append(str(REPO / "firmware"))
    from iabfw.board import check_config

    problems = check_config(cfg)
    if problems:
        raise SystemExit("firmware/config.py: " + "; ".join(problems))
    text = DOC.read_text()
    new = render(text, cfg)
    if "--check" in sys.argv:
        if new != text:
            raise SystemExit(f"{DOC} is stale: run python scripts/make_firmware_figures.py")
        print(f"{DOC}: pin table up to date")
        return
    if "--bench" in sys.argv:
        i = sys.argv.index("--bench")
        seconds = float(sys.argv[i + 1]) if len(sys.argv) > i + 1 else 20.0
        new = render_bench(new, seconds)
    DOC.write_text(new)
    OUT.mkdir(parents=True, exist_ok=True)
    wiring(cfg, OUT / "firmware-wiring.png")
    pneumatics(cfg, OUT / "firmware-pneumatics.png")
    print(f"wrote {OUT / 'firmware-wiring.png'} and {OUT / 'firmware-pneumatics.png'}")


if __name__ == "__main__":
    main()
