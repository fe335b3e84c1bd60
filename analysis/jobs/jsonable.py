"""Values the jobs store as JSON in the catalog (run results, polar details): JSON has no
NaN or infinity, so a non-finite float (an undefined figure) is stored as null."""

from __future__ import annotations

import math
from typing import Any

__all__ = ["finite"]


def finite(v: Any) -> Any:
    """``v`` with every non-finite float, also inside dicts and lists, replaced by None."""
    if isinstance(v, dict):
        return {k: finite(x) for k, x in v.items()}
    if isinstance(v, list):
        return [finite(x) for x in v]
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v
