"""Host side of the reference firmware (CPython only, never flashed).

``plant``: a simulated pneumatic plant behind the firmware's own HAL; ``ptyrig``: the firmware's
controller behind a pseudo-terminal, so that ``iab run-schedule --rig /dev/pts/N`` drives it
through pyserial exactly as it drives a board. Import it with ``firmware/`` on ``sys.path``
(``FIRMWARE_DIR``), which also makes the firmware package ``iabfw`` importable.
"""

from pathlib import Path

FIRMWARE_DIR = Path(__file__).resolve().parent.parent

__all__ = ["FIRMWARE_DIR"]
