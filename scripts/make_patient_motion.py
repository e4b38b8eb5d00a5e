"""Generate the bundled patient-motion files in mechanisms/patient-motion/ (trajectory CSVs).

Each is the head's own motion during a fraction, unknown to the controller (``iab simulate
--closed-loop --patient-motion FILE``): the motion the head would make if the IAB pressures were
held (the simulator turns it into the patient's wrench on the held head). Axes: x left,
y superior, z anterior; rotations about them. Figures: docs/references.md ("Intrafraction head
motion") and docs/pneumatics.md ("Patient motion").

- drift.csv: a 20 min fraction of slow drift at 0.05 mm/min (0.03 mm/min superior, 0.04 mm/min
  posterior: 1.0 mm at the end) with 0.015 deg/min of nodding (0.3 deg), sampled at 1 Hz (the
  motion is linear: the trajectory's linear interpolation is exact).
- breathing.csv: 60 s of breathing-coupled nodding at 0.25 Hz (15 breaths/min): 0.2 deg about x
  and 0.15 mm along z, with a slow 5 % breath-to-breath amplitude change.
- swallow.csv: 20 s; a swallow at t = 8 s: a 2.5 mm superior and 1 mm anterior bump with a
  0.8 deg nod over 1 s (raised cosine), on breathing.
- cough.csv: 20 s; a cough at t = 8 s: a fast 5 mm anterior-superior excursion (0.1 s rise,
  0.4 s decay) with a 2 deg nod, which must trigger a beam hold.

Run: python scripts/make_patient_motion.py
"""

from pathlib import Path

import numpy as np

from iabcli.layout.trajectory import write_trajectory

RATE_HZ = 100.0


def breathing(t, nod_deg=0.2, z_mm=0.15, f_hz=0.25):
    amp = 1.0 + 0.05 * np.sin(2 * np.pi * 0.02 * t)
    pose = np.zeros((t.size, 6))
    pose[:, 2] = 1e-3 * z_mm * amp * np.sin(2 * np.pi * f_hz * t)
    pose[:, 3] = np.radians(nod_deg) * amp * np.sin(2 * np.pi * f_hz * t)
    return pose


def bump(t, t0, width):
    """Raised-cosine bump of unit height from t0 over ``width`` seconds."""
    u = np.clip((t - t0) / width, 0.0, 1.0)
    return 0.5 * (1.0 - np.cos(2 * np.pi * u))


def cough_shape(t, t0, rise=0.1, decay=0.4):
    """Fast rise (raised cosine over ``rise``) then exponential return (time constant decay)."""
    up = 0.5 * (1.0 - np.cos(np.pi * np.clip((t - t0) / rise, 0.0, 1.0)))
    down = np.where(t > t0 + rise, np.exp(-(t - t0 - rise) / decay), 1.0)
    return np.where(t < t0, 0.0, up * down)


def main() -> None:
    out = Path(__file__).resolve().parent.parent / "mechanisms" / "patient-motion"
    out.mkdir(parents=True, exist_ok=True)

    t = np.arange(0.0, 20 * 60.0 + 1e-9, 1.0)
    minutes = t / 60.0
    pose = np.zeros((t.size, 6))
    pose[:, 1] = 0.03e-3 * minutes  # superior
    pose[:, 2] = -0.04e-3 * minutes  # posterior: |(0.03, 0.04)| = 0.05 mm/min
    pose[:, 3] = np.radians(0.015) * minutes
    write_trajectory(
        out / "drift.csv",
        t,
        pose,
        "patient motion: 20 min drift at 0.05 mm/min (0.03 superior, 0.04 posterior; 1 mm at "
        "the end) + 0.015 deg/min nod",
    )

    t = np.arange(0.0, 60.0 + 1e-9, 1 / RATE_HZ)

    write_trajectory(
        out / "breathing.csv",
        t,
        breathing(t),
        "patient motion: breathing-coupled nodding, 0.25 Hz, 0.2 deg about x, 0.15 mm along z",
    )

    t = np.arange(0.0, 20.0 + 1e-9, 1 / RATE_HZ)
    pose = breathing(t)
    b = bump(t, 8.0, 1.0)
    pose[:, 1] += 2.5e-3 * b
    pose[:, 2] += 1.0e-3 * b
    pose[:, 3] += np.radians(0.8) * b
    write_trajectory(
        out / "swallow.csv",
        t,
        pose,
        "patient motion: swallow at 8 s, 2.5 mm superior / 1 mm anterior / 0.8 deg over 1 s, "
        "on breathing",
    )

    pose = breathing(t)
    c = cough_shape(t, 8.0)
    pose[:, 1] += 3.0e-3 * c
    pose[:, 2] += 4.0e-3 * c  # |(3, 4)| = 5 mm
    pose[:, 3] += np.radians(2.0) * c
    write_trajectory(
        out / "cough.csv",
        t,
        pose,
        "patient motion: cough at 8 s, 5 mm anterior-superior in 0.1 s, 0.4 s return, 2 deg nod",
    )


if __name__ == "__main__":
    main()
