"""Recording of a derivatives run (``analysis.jobs.derivatives``): modal characteristics,
fit quality and the time histories written to the store."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from analysis.estimation import EstimationError, Maneuver, Model
from analysis.jobs.jsonable import finite
from ftdb.catalog import Catalog


def _has_modes(model: Model) -> bool:
    """Whether ``analysis.modal`` can rate the model: lateral states, or longitudinal states
    with the nondimensional CLa (for n/alpha)."""
    states, names = set(model.states), set(model.parameter_names)
    return {"beta", "p", "r", "phi"} <= states or ({"alpha", "q"} <= states and "CLa" in names)


def _modes(model, estimates, consts, man: Maneuver, hq_class: str, category: str) -> dict:
    from analysis.modal import modes_from_estimates

    if not _has_modes(model):
        return {}
    inputs = {k: float(np.mean(man[k][: max(5, man.n // 20)])) for k in model.inputs}
    for k in model.optional_inputs:
        if man.has(k):
            inputs[k] = float(np.mean(man[k][: max(5, man.n // 20)]))
    x_trim = {s: float(man[c][0]) for s, c in zip(model.states, model.state_channels, strict=True)
              if man.has(c)}  # fmt: skip
    try:
        m = modes_from_estimates(
            model, estimates, consts, inputs=inputs, x_trim=x_trim, hq_class=hq_class,
            category=category,
        )  # fmt: skip
    except (EstimationError, KeyError) as exc:
        return {"error": str(exc)}

    def mode(md) -> dict[str, float]:
        return {
            "omega_n": md.omega_n, "zeta": md.zeta, "time_constant": md.time_constant,
            "period": md.period, "time_to_half": md.time_to_half,
            "time_to_double": md.time_to_double,
        }  # fmt: skip

    out: dict[str, Any] = {"levels": dict(m.levels), "hq_class": hq_class, "category": category}
    if hasattr(m, "short_period"):
        out["short_period"] = mode(m.short_period)
        out["cap"], out["n_alpha"] = m.cap, m.n_alpha
        if m.phugoid is not None:
            out["phugoid"] = mode(m.phugoid)
    else:
        out.update(dutch_roll=mode(m.dutch_roll), roll=mode(m.roll), spiral=mode(m.spiral))
    return {k: finite(v) for k, v in out.items()}


@dataclass(frozen=True)
class Series:
    """Measured ``z`` and model ``y`` (N, ny) of one maneuver's outputs (or, for equation
    error, of its coefficient equations) on time ``t`` [s since the maneuver start]."""

    maneuver_id: int
    names: tuple[str, ...]
    t: np.ndarray
    z: np.ndarray
    y: np.ndarray
    validation: bool = False


def write_series(catalog: Catalog, series: Sequence[Series], units: Mapping[str, str]) -> str:
    """Write one Parquet store file for a run and return its key.

    Rows are the samples of every maneuver, one after the other; columns: ``time`` (the
    store's int64 ns, time since the maneuver start), ``maneuver_id``, ``validation`` (1 for
    a held-out maneuver predicted with the estimates, else 0), and per output ``X``
    (measured), ``X_model`` and ``X_residual`` = measured - model (NaN where a maneuver has
    no such output). Units (SI) in the field metadata.
    """
    from ftdb.store import ChannelMeta, make_table, seconds_to_ns

    names = list(dict.fromkeys(n for s in series for n in s.names))
    n_all = sum(s.t.size for s in series)
    cols: dict[str, np.ndarray] = {
        "maneuver_id": np.concatenate([np.full(s.t.size, float(s.maneuver_id)) for s in series]),
        "validation": np.concatenate([np.full(s.t.size, float(s.validation)) for s in series]),
    }
    for n in names:
        for suffix in ("", "_model", "_residual"):
            cols[n + suffix] = np.full(n_all, np.nan)
    start = 0
    for s in series:
        sl = slice(start, start + s.t.size)
        for j, n in enumerate(s.names):
            cols[n][sl] = s.z[:, j]
            cols[n + "_model"][sl] = s.y[:, j]
            cols[n + "_residual"][sl] = s.z[:, j] - s.y[:, j]
        start += s.t.size
    meta = {k: ChannelMeta(unit=units.get(k.removesuffix("_model").removesuffix("_residual"),
                                          ""))
            for k in cols}  # fmt: skip
    meta["maneuver_id"] = meta["validation"] = ChannelMeta(unit="1")
    t = np.concatenate([s.t for s in series])
    return catalog.store.write(make_table(seconds_to_ns(t), cols, meta)).path


def _output_units(model: Model) -> dict[str, str]:
    from ftdb.vocab import CHANNELS_BY_NAME

    out = {}
    for j, name in enumerate(model.outputs):
        if model.output_units:
            out[name] = model.output_units[j]
        elif name in CHANNELS_BY_NAME:
            out[name] = CHANNELS_BY_NAME[name].unit
    for r in model.regressions:
        out[r.name] = r.unit
    return out


def _quality(names: Sequence[str], q) -> dict[str, dict[str, float]]:
    return {
        "tic": dict(zip(names, np.asarray(q.tic, float).tolist(), strict=True)),
        "r_squared": dict(zip(names, np.asarray(q.r_squared, float).tolist(), strict=True)),
    }


def _split(values: np.ndarray, mans: Sequence[Maneuver]) -> list[np.ndarray] | None:
    sizes = [m.n for m in mans]
    if sum(sizes) != values.size:
        return None
    return np.split(values, np.cumsum(sizes)[:-1])


def _regression_series(ids, mans, regs: Mapping[str, Any]) -> list[Series]:
    """Per maneuver: measured coefficient (fitted + residual) and the fit, per equation."""
    out = []
    names = tuple(regs)
    parts = {k: (_split(r.fitted, mans), _split(r.residuals, mans)) for k, r in regs.items()}
    if not names or any(f is None or v is None for f, v in parts.values()):
        return out
    for i, (mid, man) in enumerate(zip(ids, mans, strict=True)):
        y = np.column_stack([parts[k][0][i] for k in names])
        z = y + np.column_stack([parts[k][1][i] for k in names])
        out.append(Series(mid, names, man.t, z, y))
    return out
