"""Array helpers shared by the model builders."""

from __future__ import annotations

import numpy as np


def stack_last(*cols) -> np.ndarray:
    """Columns stacked along a new last axis (faster than np.stack for small arrays)."""
    shapes = [np.shape(c) for c in cols]
    shape = shapes[0]
    if any(sh != shape for sh in shapes):
        shape = np.broadcast_shapes(*shapes)
    out = np.empty(shape + (len(cols),))
    for i, c in enumerate(cols):
        out[..., i] = c
    return out
