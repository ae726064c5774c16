"""Small helpers shared by the model's dataclasses."""
from __future__ import annotations

import numpy as np


def frozen_array(values: object, dtype: type | np.dtype = np.float64) -> np.ndarray:
    """A read-only contiguous copy of ``values`` as ``dtype``."""
    array = np.array(values, dtype=dtype, copy=True, order="C")
    array.setflags(write=False)
    return array
