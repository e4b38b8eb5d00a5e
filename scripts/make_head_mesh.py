#!/usr/bin/env python3
"""Generate the bundled head-like mesh ``mechanisms/heads/head-small.stl``.

The shape is defined in :mod:`iabcli.geometry.head_shape` (a smooth union of ellipsoids:
cranium, face, nose, chin, neck stub; sampled as a radial graph on a geodesic sphere). The
STL is binary, in metres, in the head frame (+x patient's left, +y superior, +z anterior).
The output is deterministic (no randomness): on one machine, reruns are byte-identical, and
tests/test_geometry_head_shape.py checks that a fresh run matches the committed file (faces
exactly, vertices to 1 um).

Usage:  python scripts/make_head_mesh.py [--out PATH] [--frequency N]
"""

from __future__ import annotations

import argparse
import hashlib
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from iabcli.fileio import atomic_write_bytes  # noqa: E402
from iabcli.geometry.head_shape import head_like_mesh  # noqa: E402

DEFAULT_OUT = ROOT / "mechanisms" / "heads" / "head-small.stl"


def stl_bytes(frequency: int = 14) -> bytes:
    """Binary STL of the head-like mesh (deterministic)."""
    return head_like_mesh(frequency).export(file_type="stl")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help="output STL path")
    parser.add_argument(
        "--frequency", type=int, default=14, help="geodesic frequency (faces = 20 f^2)"
    )
    args = parser.parse_args(argv)
    data = stl_bytes(args.frequency)
    atomic_write_bytes(args.out, data)
    print(f"wrote {args.out} ({len(data)} bytes, sha256 {hashlib.sha256(data).hexdigest()[:16]})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
