"""Run controls and request checks of the derivatives job (``analysis.jobs.derivatives``).

Run controls: start values (``resolve_start``), initial states (``parse_x0``, ``x0_options``),
iteration limit and tolerance, the stabilisation gain of ``soe``, input interpolation and
output noise (``estimator_options``). Each is checked against the method before the run: a
control the method does not take is refused with one line. Request checks
(``check_model_fits``): the model against the maneuvers' type, axis and excited inputs.
"""

from __future__ import annotations

import json
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from analysis.estimation import EstimationError, Maneuver, Model
from analysis.estimation.simulation import INTERPOLATIONS
from analysis.jobs.derivatives_fit import type_mismatch

X0_MODES = ("estimate", "first", "smoothed")
START_KINDS = ("ee", "predicted")
NOISE_MODES = ("diagonal", "full")
# which run controls each method takes
TAKES = {
    "oe": {"start", "x0", "max_iter", "tol", "interpolation", "noise"},
    "soe": {"start", "x0", "max_iter", "tol", "interpolation", "noise", "gain"},
    "fem": {"start", "max_iter", "tol", "noise"},
    "ee": set(),
    "swr": set(),
}
CONTROLS = ("de", "da", "dr", "df", "throttle")
MIN_EXCITATION = np.radians(0.1)  # peak-to-peak control motion below this is no input [rad]


def _names(spec: str) -> dict[str, str]:
    """'a=1,b=x' -> {'a': '1', 'b': 'x'}; raises for an item without '='."""
    out = {}
    for item in filter(None, (s.strip() for s in spec.split(","))):
        key, eq, value = item.partition("=")
        if not eq or not key.strip() or not value.strip():
            raise EstimationError(f"{item!r}: use NAME=VALUE, e.g. 'alpha=0.05,q=first'")
        out[key.strip()] = value.strip()
    return out


def parse_x0(spec: str | Mapping[str, Any] | None, states: Sequence[str]) -> dict[str, Any]:
    """Per state: 'estimate', 'first' (fixed at the raw first sample), 'smoothed' (fixed at
    the smoothed first sample) or a value (fixed, in the state's SI unit). ``spec`` is one
    mode for every state, 'alpha=0.05,q=first' (the other states estimated) or a mapping;
    None: {} (the method's default)."""
    if spec is None:
        return {}
    if isinstance(spec, str):
        if spec.strip() in X0_MODES:
            return dict.fromkeys(states, spec.strip())
        spec = _names(spec)
    out: dict[str, Any] = {}
    for k, v in spec.items():
        if k not in states:
            raise EstimationError(f"x0: {k!r} is not a state of the model ({', '.join(states)})")
        if isinstance(v, str) and v in X0_MODES:
            out[k] = v
            continue
        try:
            out[k] = float(v)
        except (TypeError, ValueError):
            raise EstimationError(
                f"x0: {k}={v!r}: use a value or one of {', '.join(X0_MODES)}"
            ) from None
    return dict.fromkeys(states, "estimate") | out


def x0_options(x0: Mapping[str, Any], model: Model, mans: Sequence[Maneuver]) -> dict[str, Any]:
    """Estimator keywords (``x0_free``, ``x0_values`` per maneuver) for the parsed ``x0``."""
    if not x0:
        return {}
    free = [s for s in model.states if x0.get(s, "estimate") == "estimate"]
    values = []
    for m in mans:
        v = {}
        for s, ch in zip(model.states, model.state_channels, strict=True):
            mode = x0.get(s, "estimate")
            if mode == "first":
                m.require([ch], "x0 first")
                v[s] = float(m[ch][0])
            elif not isinstance(mode, str):
                v[s] = float(mode)
        values.append(v)
    return {"x0_free": free, "x0_values": values}


def parse_gain(gain: float | str | Mapping[str, float] | None, states: Sequence[str]) -> Any:
    """The ``soe`` gain K [1/s]: one value for every state or one per state ('alpha=3,q=5',
    the states not named at the default 5); None: the estimator's default."""
    if gain is None or isinstance(gain, int | float):
        return gain
    if isinstance(gain, str):
        try:
            return float(gain)
        except ValueError:
            gain = _names(gain)
    bad = [k for k in gain if k not in states]
    if bad:
        raise EstimationError(f"gain: {bad} are not states of the model ({', '.join(states)})")
    try:
        return [float(gain.get(s, 5.0)) for s in states]
    except (TypeError, ValueError):
        raise EstimationError(f"gain: values must be numbers, not {dict(gain)}") from None


def parse_noise(noise: str | Mapping[str, float] | None, outputs: Sequence[str]) -> Any:
    """Output noise: 'diagonal' or 'full' (R estimated, diagonal or full; oe, soe), or a fixed
    1-sigma per output ('alpha=0.002,q=0.001', SI; fem); None: the method's default."""
    if noise is None or (isinstance(noise, str) and noise in NOISE_MODES):
        return noise
    vals = _names(noise) if isinstance(noise, str) else dict(noise)
    missing = [o for o in outputs if o not in vals]
    bad = [k for k in vals if k not in outputs]
    if missing or bad:
        raise EstimationError(
            f"noise: give a 1-sigma for each output ({', '.join(outputs)}); "
            f"missing {missing}, unknown {bad}"
        )
    try:
        sig = {o: float(vals[o]) for o in outputs}
    except (TypeError, ValueError):
        raise EstimationError(f"noise: values must be numbers, not {vals}") from None
    if not all(np.isfinite(v) and v > 0 for v in sig.values()):
        raise EstimationError(f"noise: every 1-sigma must be positive, not {sig}")
    return sig


def check_controls(method: str, given: Mapping[str, Any]) -> None:
    """Refuse a run control (given: name -> value, None for not given) the method lacks."""
    bad = [k for k, v in given.items() if v is not None and k not in TAKES[method]]
    if bad:
        which = {k: sorted(m for m, t in TAKES.items() if k in t) for k in bad}
        raise EstimationError(
            f"method {method} does not take {', '.join(bad)}: "
            + "; ".join(f"{k} is for {', '.join(v)}" for k, v in which.items())
        )
    interp = given.get("interpolation")
    if interp is not None and interp not in INTERPOLATIONS:
        raise EstimationError(f"interpolation must be {', '.join(INTERPOLATIONS)}, not {interp!r}")
    noise = given.get("noise")
    if isinstance(noise, str) and method == "fem" and noise in NOISE_MODES:
        raise EstimationError("fem estimates its noise; to fix it give a 1-sigma per output")
    if method in ("oe", "soe") and noise is not None and noise not in NOISE_MODES:
        raise EstimationError(f"{method} estimates R: noise must be 'diagonal' or 'full'")
    for k in ("max_iter", "tol"):
        v = given.get(k)
        if v is not None and not v > 0:
            raise EstimationError(f"{k} must be positive, not {v}")


def estimator_options(method: str, c: Mapping[str, Any], model: Model) -> dict[str, Any]:
    """Estimator keywords of the checked controls ``c`` (x0 aside: ``x0_options``)."""
    kw: dict[str, Any] = {}
    if c.get("max_iter") is not None:
        kw["max_iter"] = int(c["max_iter"])
    if c.get("tol") is not None:
        kw["tol_cost"] = float(c["tol"])
    if c.get("interpolation") is not None:
        kw["interpolation"] = c["interpolation"]
    if c.get("gain") is not None:
        kw["gain"] = c["gain"]
    noise = c.get("noise")
    if noise in NOISE_MODES:
        kw["full_r"] = noise == "full"
    elif noise is not None:
        kw["measurement_noise_cov"] = np.diag([noise[o] ** 2 for o in model.outputs])
    return kw


def _read_values(path: Path) -> dict[str, float]:
    """name = value pairs of a TOML or JSON file."""
    import tomllib

    try:
        text = path.read_text(encoding="utf-8")
        data = json.loads(text) if path.suffix.lower() == ".json" else tomllib.loads(text)
    except (OSError, ValueError) as exc:
        raise EstimationError(f"start file {path}: {exc}") from exc
    out = {}
    for k, v in data.items():
        if not isinstance(v, int | float) or isinstance(v, bool) or not np.isfinite(v):
            raise EstimationError(f"start file {path}: {k!r} must be a number, not {v!r}")
        out[k] = float(v)
    return out


def _run_values(catalog: Any, run_id: int) -> dict[str, float]:
    """The estimates of a done derivatives run."""
    from sqlalchemy import select

    from ftdb.models import AnalysisRun, Estimate

    with catalog.session() as s:
        run = s.get(AnalysisRun, run_id)
        if run is None or run.kind != "derivatives":
            raise EstimationError(f"--start run:{run_id}: no derivatives run {run_id}")
        if run.status == "failed":
            raise EstimationError(f"--start run:{run_id}: the run failed; give a done run")
        rows = s.execute(select(Estimate.parameter, Estimate.value).where(
            Estimate.run_id == run_id)).tuples().all()  # fmt: skip
    return {k: float(v) for k, v in rows if v is not None and np.isfinite(v)}


def resolve_start(
    catalog: Any,
    spec: str | Mapping[str, float] | None,
    model: Model,
    predicted: Mapping[str, Any],
) -> tuple[str, dict[str, float] | None]:
    """(what, values) of the start: ``spec`` 'ee' (equation error: values None), 'predicted'
    (the aircraft's [predicted] values), 'run:ID' (a run's estimates), a TOML/JSON file of
    name = value, or a mapping. Default: 'ee' where the model has an equation-error form,
    else 'predicted'. Free parameters without a given value start at the model's value;
    refused when every free parameter would start at zero."""
    if spec is None:
        spec = "ee" if model.regressions else "predicted"
    if isinstance(spec, str):
        what = spec.strip()
        if what == "ee":
            if not model.regressions:
                raise EstimationError(
                    f"--start ee: model {model.name!r} has no equation-error form; use "
                    f"--start predicted, run:ID or a file"
                )
            return "ee", None
        if what == "predicted":
            vals = {k: float(v) for k, v in predicted.items()
                    if isinstance(v, int | float) and not isinstance(v, bool)}  # fmt: skip
        elif re.fullmatch(r"run:\d+", what):
            vals = _run_values(catalog, int(what[4:]))
        else:
            path = Path(what)
            if not path.is_file():
                raise EstimationError(
                    f"--start {what!r}: not a file; use ee, predicted, run:ID or a TOML/JSON "
                    f"file of name = value"
                )
            vals = _read_values(path)
            unknown = [k for k in vals if k not in model.parameter_names]
            if unknown:
                raise EstimationError(
                    f"start file {path}: {', '.join(unknown)} not parameters of {model.name!r}"
                )
    else:
        what, vals = "given", {k: float(v) for k, v in spec.items()}
        unknown = [k for k in vals if k not in model.parameter_names]
        if unknown:
            raise EstimationError(f"start: {', '.join(unknown)} not parameters of {model.name!r}")
    vals = {k: v for k, v in vals.items() if k in model.free}
    base = model.values()
    if model.free and all((vals.get(n, base[n]) or 0.0) == 0.0 for n in model.free):
        raise EstimationError(
            f"start {what}: every free parameter of {model.name!r} would start at 0; give "
            f"--start FILE (name = value) or run:ID"
        )
    return what, vals


def check_model_fits(
    model: str,
    mdl: Model,
    infos: Sequence[tuple[int, Mapping[str, Any]]],
    mans: Sequence[Maneuver],
) -> None:
    """Refuse (one line) a model on maneuvers that do not excite it: a built-in model on a
    maneuver type or axis of the other axes, or any model whose control inputs do not move
    on a maneuver. ``infos``: (maneuver id, ``ManeuverData.info``)."""
    msg = type_mismatch(model, infos)
    if msg:
        raise EstimationError(msg)
    controls = [u for u in mdl.inputs if u in CONTROLS]
    for m in mans:
        still = [u for u in controls if m.has(u) and np.ptp(m[u]) < MIN_EXCITATION]
        if controls and len(still) == len(controls):
            raise EstimationError(
                f"{m.name}: the model's control input(s) {', '.join(still)} do not move "
                f"(< {np.degrees(MIN_EXCITATION):g} deg peak to peak): pick maneuvers that "
                f"excite them, or --force"
            )
