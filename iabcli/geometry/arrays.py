"""Array type aliases shared by the numeric core (geometry, grasp).

numpy's own generic ``ndarray`` leaves the dtype as ``Any``; these aliases name the dtype so that
mypy checks what a function returns. Shapes and units stay in the numpydoc docstrings.
"""

from __future__ import annotations

from typing import TypeAlias

import numpy as np
from numpy.typing import NDArray

__all__ = ["BoolArray", "FloatArray", "IntArray"]

#: Real-valued array (lengths in m, forces in N, ...), dtype float64.
FloatArray: TypeAlias = NDArray[np.float64]
#: Boolean mask.
BoolArray: TypeAlias = NDArray[np.bool_]
#: Integer indices or counts, dtype int64.
IntArray: TypeAlias = NDArray[np.int64]
