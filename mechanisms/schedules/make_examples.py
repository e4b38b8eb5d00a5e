"""Regenerate the example schedules of the bundled layouts (run after a layout file changes).

    python mechanisms/schedules/make_examples.py

Each example is hand-designed, not computed by ``iab schedule``: from the middle of the pressure
range, every IAB swings slowly (0.1 Hz) by 15 % of the range, neighbours out of phase, well
inside the layout's rate limit. ``iab run-schedule`` ramps in from the vented state first.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent.parent))

from iabcli.layout import load_layout  # noqa: E402
from iabcli.layout.schedule import write_schedule  # noqa: E402

LAYOUTS = ("minimal-6iab", "paper-8iab", "symmetric-12iab")


def example(name: str, duration_s: float = 10.0, rate_hz: float = 20.0) -> Path:
    loaded = load_layout(HERE.parent / f"{name}.yaml")
    L = loaded.layout
    lo, hi = L.pressure.min_pa, L.pressure.max_pa
    t = np.round(np.arange(0.0, duration_s + 1e-9, 1.0 / rate_hz), 6)
    phase = np.pi * np.arange(len(L.iabs))
    p = (
        lo
        + 0.4 * (hi - lo)
        + 0.15 * (hi - lo) * np.sin(2 * np.pi * 0.1 * t[:, None] + phase[None, :])
    )
    p = np.round(p, -1)  # 10 Pa steps: readable, still far inside the limits
    assert np.abs(np.diff(p, axis=0)).max() * rate_hz < L.pressure.max_rate_pa_s
    return write_schedule(
        HERE / f"{name}-sway.csv", L.name, loaded.sha256, t, [i.id for i in L.iabs], p
    )


if __name__ == "__main__":
    for n in LAYOUTS:
        print(example(n))
