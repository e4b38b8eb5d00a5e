"""Record golden JSON outputs of the bundled example commands (the tests compare them).

Run from anywhere: ``python scripts/record_golden.py [AREA | NAME ...]`` (default: every case;
areas ``mechanics``, ``grasp``, ``control``). The cases, their tolerances and the file formats
are in tests/golden_harness.py (the one harness of tests/test_golden*.py); a re-recording changes
behaviour on purpose and says so in its commit message.
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

from golden_harness import record_all

if __name__ == "__main__":
    record_all(sys.argv[1:])
