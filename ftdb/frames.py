"""DataFrames built column by column from database rows.

The dtypes are the ones ``pandas.DataFrame(rows)`` infers from the same rows (and the same
values), without its per-cell object inference: integers give int64, or float64 with NaN for
NULLs; floats give float64; a column of NULLs only stays object (None); anything else object.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from typing import Any, Literal

import numpy as np
import pandas as pd

Kind = Literal["int", "float", "object", "json", "ids"]


def column_array(values: Sequence[Any], kind: Kind) -> np.ndarray:
    """One column's values as the array pandas would infer for them (see the module doc).

    ``int`` and ``float`` columns hold Python ints / floats or None; ``json`` holds JSON text
    (or None for NULL), decoded with one ``json.loads`` call; ``ids`` holds comma-joined
    integer ids (or None), given as sorted lists of ints ([] for None); ``object`` is kept as
    is.
    """
    n = len(values)
    if kind == "json":
        values = _json_values(values)
        kind = "object"
    elif kind == "ids":
        values = [sorted(map(int, v.split(","))) if v else [] for v in values]
        kind = "object"
    if kind == "object" or n == 0 or all(v is None for v in values):
        return np.fromiter(values, dtype=object, count=n)
    if kind == "int" and None not in values:
        return np.fromiter(values, dtype=np.int64, count=n)
    return np.array(values, dtype=np.float64)  # None -> NaN


def _json_values(texts: Sequence[str | None]) -> list[Any]:
    """Decoded JSON texts (None for NULL), one ``json.loads`` of the joined texts."""
    joined = ",".join("null" if t is None else t for t in texts)
    return json.loads(f"[{joined}]")


def frame_from_columns(
    columns: Sequence[Sequence[Any]], names: Sequence[str], kinds: Sequence[Kind]
) -> pd.DataFrame:
    """A DataFrame of equally long ``columns`` named ``names``, each typed by its kind.

    The frame holds the new arrays without a copy (one block per column until pandas
    consolidates them).
    """
    arrays = {
        name: column_array(col, kind) for name, col, kind in zip(names, columns, kinds, strict=True)
    }
    return pd.DataFrame(arrays, copy=False)
