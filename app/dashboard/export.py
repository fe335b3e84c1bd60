"""CSV text of what a plot shows, in the plot's display units (named in each column header).

``series_csv`` writes time histories whose channels have their own time bases (downsampled or
at different rates) on one time column, blank where a channel has no sample, like the demo's
flight CSV; ``pairs_csv`` writes measured, model and residual columns on a common time base.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd

from .plots import display_unit


def series_csv(
    series: Mapping[str, Mapping[str, Any]], *, time_title: str = "time [s]", prefix: str = ""
) -> str:
    """``{channel: {"t", "y", "unit"}}`` -> CSV with ``time [s]`` and ``channel [unit]``."""
    cols = []
    for name, s in series.items():
        unit, k = display_unit(s.get("unit", ""))
        t = np.asarray(s["t"], dtype=float)
        y = np.asarray(s["y"], dtype=float) * k
        keep = np.isfinite(t)
        col = pd.Series(y[keep], index=t[keep], name=f"{prefix}{name} [{unit}]")
        cols.append(col[~col.index.duplicated()])
    if not cols:
        return f"{time_title}\n"
    frame = pd.concat(cols, axis=1).sort_index()
    frame.index.name = time_title
    return frame.to_csv(float_format="%.9g")


def histories_csv(histories: Sequence[Mapping[str, Any]], channels: Sequence[str]) -> str:
    """Overlaid maneuvers (``maneuver_histories``) -> one column per maneuver and channel."""
    series = {}
    for h in histories:
        for ch in channels:
            if ch in h["series"]:
                series[f"{h['label']} {ch}"] = h["series"][ch]
    return series_csv(series, time_title="time since maneuver start [s]")


def pairs_csv(t: np.ndarray, pairs: Sequence[Mapping[str, Any]], units: Mapping[str, str]) -> str:
    """Measured, model and residual of each output against time [s]."""
    data: dict[str, Any] = {"time [s]": np.asarray(t, dtype=float)}
    for p in pairs:
        unit, k = display_unit(units.get(p["output"], ""))
        for key in ("measured", "model", "residual"):
            if p.get(key) is not None:
                data[f"{p['output']} {key} [{unit}]"] = np.asarray(p[key], dtype=float) * k
    return pd.DataFrame(data).to_csv(index=False, float_format="%.9g")
