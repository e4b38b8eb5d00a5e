"""Generate the bundled example trajectories in mechanisms/trajectories/.

- step.csv: a 2 mm / 1 deg step correction held for 3 s (the classic set-up correction).
- drift-breathing.csv: a slow 1.5 mm superior drift over 60 s with breathing-induced nodding
  (0.25 Hz, 0.3 deg about x and 0.2 mm along z), sampled at 30 Hz like an optical tracker.
- multi-axis.csv: a sequence of corrections on every axis in turn, smoothly ramped (C1 ramps of 1 s).
Run: python scripts/make_trajectories.py
"""

from pathlib import Path

import numpy as np

from iabcli.layout.trajectory import write_trajectory


def smoothstep(u):
    u = np.clip(u, 0.0, 1.0)
    return u * u * (3 - 2 * u)


def main():
    out = Path(__file__).resolve().parent.parent / "mechanisms" / "trajectories"
    out.mkdir(parents=True, exist_ok=True)

    t = np.arange(0, 4.0 + 1e-9, 0.02)
    pose = np.zeros((t.size, 6))
    on = t >= 1.0
    pose[on, 0] = 0.002
    pose[on, 4] = np.radians(1.0)
    write_trajectory(
        out / "step.csv", t, pose, "step: 2 mm along x (left) and 1 deg about y at t = 1 s"
    )

    t = np.arange(0, 60.0 + 1e-9, 1 / 30)
    pose = np.zeros((t.size, 6))
    pose[:, 1] = 0.0015 * t / 60.0
    pose[:, 2] = 0.0002 * np.sin(2 * np.pi * 0.25 * t)
    pose[:, 3] = np.radians(0.3) * np.sin(2 * np.pi * 0.25 * t)
    write_trajectory(
        out / "drift-breathing.csv",
        t,
        pose,
        "drift: 1.5 mm superior over 60 s + breathing nod 0.3 deg about x, 0.2 mm along z at 0.25 Hz",
    )

    t = np.arange(0, 14.0 + 1e-9, 0.02)
    pose = np.zeros((t.size, 6))
    targets = [
        (0, 0.003),
        (1, -0.002),
        (2, 0.002),
        (3, np.radians(1.5)),
        (4, np.radians(-1.0)),
        (5, np.radians(1.0)),
    ]
    for k, (axis, amp) in enumerate(targets):
        pose[:, axis] = amp * smoothstep(t - (1.0 + 2.0 * k))
    write_trajectory(
        out / "multi-axis.csv",
        t,
        pose,
        "multi-axis: +3 mm x, -2 mm y, +2 mm z, +1.5 deg rx, -1 deg ry, +1 deg rz, one every 2 s",
    )


if __name__ == "__main__":
    main()
