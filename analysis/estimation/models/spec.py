"""Model files (TOML): parsing and validation into a ``ModelSpec`` (format: docs/models.md).

Every error is one line naming the file and the key, and what is allowed there.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from analysis.estimation.errors import EstimationError

STRUCTURES = ("short_period", "longitudinal", "lateral", "linear")
STATUSES = ("free", "fixed", "absent", "predicted")
RATE_NORMALIZATIONS = {
    "short_period": ("cbar/2V", "cbar/V0"),
    "longitudinal": ("cbar/2V", "cbar/V0"),
    "lateral": ("b/2V", "b/V0"),
}
SPEED_NORMALIZATIONS = ("V/V0", "dV/V0")
QBAR_SOURCES = ("measured", "isa", "constant")
GRAVITY_FORMS = ("attitude", "level")
COEFFICIENTS = {
    "short_period": ("CL", "CD", "Cm"),
    "longitudinal": ("CL", "CD", "Cm"),
    "lateral": ("CY", "Cl", "Cn"),
}
# regressors every model of a structure knows; any input channel is a regressor too
REGRESSORS = {
    "short_period": ("1", "alpha", "qhat", "Vhat", "alphadot_hat"),
    "longitudinal": ("1", "alpha", "qhat", "Vhat", "alphadot_hat"),
    "lateral": ("1", "beta", "phat", "rhat", "Vhat"),
}
OUTPUTS = {
    "short_period": {"alpha": "rad", "q": "rad/s", "az": "m/s^2", "qdot": "rad/s^2", "nz": "1"},
    "longitudinal": {
        "vtas": "m/s",
        "alpha": "rad",
        "theta": "rad",
        "q": "rad/s",
        "ax": "m/s^2",
        "az": "m/s^2",
        "qdot": "rad/s^2",
    },
    "lateral": {
        "beta": "rad",
        "p": "rad/s",
        "r": "rad/s",
        "phi": "rad",
        "ay": "m/s^2",
        "pdot": "rad/s^2",
        "rdot": "rad/s^2",
    },
}
DEFAULT_OUTPUTS = {
    "short_period": ("alpha", "q"),
    "longitudinal": ("vtas", "alpha", "theta", "q", "ax", "az"),
    "lateral": ("beta", "p", "r", "phi", "ay"),
}
_TOP = {
    "name", "structure", "description", "outputs", "inputs", "gravity", "normalization",
    "dynamic_pressure", "thrust", "constants", "coefficients", "parameters", "states",
    "matrices",
}  # fmt: skip
_TOP_BY_STRUCTURE = {
    "linear": {"name", "structure", "description", "outputs", "inputs", "states",
               "matrices", "parameters"},
}  # fmt: skip
_PARAM_KEYS = ("status", "value", "fixed", "lower", "upper", "unit", "description")
MATRICES = ("A", "B", "C", "D", "F0", "Y0")


@dataclass(frozen=True)
class ParamSpec:
    """One parameter of a model file: status, start (or fixed) value, bounds, unit."""

    name: str
    status: str = "free"
    value: float | None = None
    lower: float = -math.inf
    upper: float = math.inf
    unit: str | None = None
    description: str = ""


@dataclass(frozen=True)
class ModelSpec:
    """A validated model file (``source`` names it in messages)."""

    source: str
    name: str
    structure: str
    description: str = ""
    outputs: tuple[str, ...] = ()
    inputs: tuple[str, ...] = ()
    gravity: str = "attitude"
    rates: str = ""
    speed: str = "dV/V0"
    v0: float | None = None
    qbar_source: str = "measured"
    density: float | None = None
    altitude_channel: str = "h"
    thrust_force: bool = True
    thrust_moment: bool = False
    constants: Mapping[str, float] = field(default_factory=dict)
    coefficients: Mapping[str, Mapping[str, str]] = field(default_factory=dict)
    parameters: Mapping[str, ParamSpec] = field(default_factory=dict)
    states: tuple[str, ...] = ()
    matrices: Mapping[str, Any] = field(default_factory=dict)

    def where(self, key: str) -> str:
        """'<file>: <key>' for messages."""
        return f"{self.source}: {key}"


def _fail(source: str, key: str, msg: str) -> EstimationError:
    return EstimationError(f"{source}: {key}: {msg}")


def _unknown(source: str, key: str, got, allowed) -> EstimationError:
    return _fail(source, key, f"unknown {got!r} (allowed: {', '.join(map(str, allowed))})")


def _str_list(source: str, key: str, v: Any) -> tuple[str, ...]:
    if not isinstance(v, list) or not all(isinstance(x, str) for x in v):
        raise _fail(source, key, "must be a list of channel names")
    return tuple(v)


def _number(source: str, key: str, v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise _fail(source, key, f"must be a number, not {v!r}")
    return float(v)


def _table(source: str, key: str, v: Any, allowed: tuple[str, ...]) -> dict[str, Any]:
    if not isinstance(v, dict):
        raise _fail(source, key, "must be a table")
    for k in v:
        if k not in allowed:
            raise _fail(source, f"{key}.{k}", f"unknown key (allowed: {', '.join(allowed)})")
    return v


def parse_parameter(source: str, name: str, v: Any) -> ParamSpec:
    """``"free"`` | ``"absent"`` | ``"predicted"`` | a number (fixed there) | a table with
    ``status``, ``value``, ``fixed``, ``lower``, ``upper``, ``unit``, ``description``."""
    key = f"parameters.{name}"
    if isinstance(v, str):
        if v not in STATUSES or v == "fixed":
            if v == "fixed":
                raise _fail(source, key, "'fixed' needs a value: write {fixed = 1.5}")
            raise _unknown(source, key, v, STATUSES)
        return ParamSpec(name, v)
    if isinstance(v, int | float) and not isinstance(v, bool):
        return ParamSpec(name, "fixed", float(v))
    t = _table(source, key, v, _PARAM_KEYS)
    status = t.get("status", "fixed" if "fixed" in t else "free")
    if status not in STATUSES:
        raise _unknown(source, f"{key}.status", status, STATUSES)
    if "fixed" in t and "value" in t:
        raise _fail(source, key, "give either fixed = or value =, not both")
    value = t.get("fixed", t.get("value"))
    value = None if value is None else _number(source, key, value)
    if status == "fixed" and value is None:
        raise _fail(source, key, "a fixed parameter needs value = or fixed =")
    lower = _number(source, f"{key}.lower", t.get("lower", -math.inf))
    upper = _number(source, f"{key}.upper", t.get("upper", math.inf))
    if lower > upper:
        raise _fail(source, key, f"lower {lower} is above upper {upper}")
    for k in ("unit", "description"):
        if k in t and not isinstance(t[k], str):
            raise _fail(source, f"{key}.{k}", "must be a string")
    return ParamSpec(name, status, value, lower, upper, t.get("unit"), t.get("description", ""))


def parse_spec(data: Mapping[str, Any], source: str) -> ModelSpec:
    """Validate a model file's TOML tables; ``source`` (the file name) is used in messages."""
    structure = data.get("structure")
    if structure not in STRUCTURES:
        raise _unknown(source, "structure", structure, STRUCTURES)
    allowed = _TOP_BY_STRUCTURE.get(structure, _TOP - {"states", "matrices"})
    for k in data:
        if k not in allowed:
            raise _fail(source, k, f"unknown key (allowed: {', '.join(sorted(allowed))})")
    name = data.get("name")
    if not isinstance(name, str) or not name:
        raise _fail(source, "name", 'a model file needs name = "..."')
    kw: dict[str, Any] = {"description": str(data.get("description", ""))}
    if "inputs" in data:
        kw["inputs"] = _str_list(source, "inputs", data["inputs"])
    if "outputs" in data:
        kw["outputs"] = _str_list(source, "outputs", data["outputs"])
    params = _table(
        source, "parameters", data.get("parameters", {}), tuple(data.get("parameters", {}))
    )
    kw["parameters"] = {n: parse_parameter(source, n, v) for n, v in params.items()}
    if structure == "linear":
        return _linear_spec(data, source, name, kw)
    out_allowed = OUTPUTS[structure]
    outs = kw.get("outputs", DEFAULT_OUTPUTS[structure])
    for o in outs:
        if o not in out_allowed:
            raise _unknown(source, "outputs", o, out_allowed)
    kw["outputs"] = tuple(outs)
    gravity = data.get("gravity", "attitude")
    if gravity not in GRAVITY_FORMS:
        raise _unknown(source, "gravity", gravity, GRAVITY_FORMS)
    if gravity != "attitude" and structure != "short_period":
        raise _fail(source, "gravity", 'only a short_period model takes gravity = "level"')
    kw["gravity"] = gravity
    norm = _table(source, "normalization", data.get("normalization", {}), ("rates", "speed", "v0"))
    kw["rates"] = norm.get("rates", RATE_NORMALIZATIONS[structure][0])
    if kw["rates"] not in RATE_NORMALIZATIONS[structure]:
        raise _unknown(source, "normalization.rates", kw["rates"], RATE_NORMALIZATIONS[structure])
    kw["speed"] = norm.get("speed", "dV/V0")
    if kw["speed"] not in SPEED_NORMALIZATIONS:
        raise _unknown(source, "normalization.speed", kw["speed"], SPEED_NORMALIZATIONS)
    if "v0" in norm:
        kw["v0"] = _number(source, "normalization.v0", norm["v0"])
        if not kw["v0"] > 0:
            raise _fail(source, "normalization.v0", "must be a positive airspeed [m/s]")
    dp = _table(source, "dynamic_pressure", data.get("dynamic_pressure", {}),
                ("source", "density", "altitude"))  # fmt: skip
    kw["qbar_source"] = dp.get("source", "measured")
    if kw["qbar_source"] not in QBAR_SOURCES:
        raise _unknown(source, "dynamic_pressure.source", kw["qbar_source"], QBAR_SOURCES)
    if kw["qbar_source"] == "constant":
        if "density" not in dp:
            raise _fail(source, "dynamic_pressure.density", "source = \"constant\" needs "
                        "density = <kg/m^3>")  # fmt: skip
        kw["density"] = _number(source, "dynamic_pressure.density", dp["density"])
        if not kw["density"] > 0:
            raise _fail(source, "dynamic_pressure.density", "must be positive [kg/m^3]")
    elif "density" in dp:
        raise _fail(source, "dynamic_pressure.density", 'only with source = "constant"')
    if "altitude" in dp:
        if kw["qbar_source"] != "isa" or not isinstance(dp["altitude"], str):
            raise _fail(source, "dynamic_pressure.altitude", "a channel name, only with "
                        "source = \"isa\"")  # fmt: skip
        kw["altitude_channel"] = dp["altitude"]
    th = _table(source, "thrust", data.get("thrust", {}), ("force", "moment"))
    for k in ("force", "moment"):
        if k in th and not isinstance(th[k], bool):
            raise _fail(source, f"thrust.{k}", "must be true or false")
    if structure == "lateral" and th:
        raise _fail(source, "thrust", "a lateral model has no thrust terms")
    kw["thrust_force"] = th.get("force", structure != "lateral")
    kw["thrust_moment"] = th.get("moment", False)
    consts = data.get("constants", {})
    if not isinstance(consts, dict):
        raise _fail(source, "constants", "must be a table of numbers")
    kw["constants"] = {k: _number(source, f"constants.{k}", v) for k, v in consts.items()}
    kw["coefficients"] = _coefficients(source, structure, data.get("coefficients"), kw)
    terms = {p for t in kw["coefficients"].values() for p in t}
    for n in kw["parameters"]:
        if n not in terms:
            raise _fail(source, f"parameters.{n}", f"{n!r} is no term of [coefficients]")
    return ModelSpec(source=source, name=name, structure=structure, **kw)


def _coefficients(source: str, structure: str, table: Any, kw: Mapping[str, Any]):
    if not isinstance(table, dict) or not table:
        allowed = ", ".join(COEFFICIENTS[structure])
        raise _fail(source, "coefficients", f"a table of coefficients ({allowed}) is needed")
    allowed_regs = (*REGRESSORS[structure], *kw.get("inputs", ()))
    out: dict[str, dict[str, str]] = {}
    seen: set[str] = set()
    for coef, terms in table.items():
        key = f"coefficients.{coef}"
        if coef not in COEFFICIENTS[structure]:
            raise _unknown(source, key, coef, COEFFICIENTS[structure])
        if not isinstance(terms, dict):
            raise _fail(source, key, 'must be a table of parameter = "regressor"')
        for pname, reg in terms.items():
            if pname in seen:
                raise _fail(source, f"{key}.{pname}", "parameter named twice")
            seen.add(pname)
            if not isinstance(reg, str) or reg not in allowed_regs:
                raise _unknown(source, f"{key}.{pname}", reg,
                               [*allowed_regs, "(or a channel listed in inputs)"])  # fmt: skip
        out[coef] = dict(terms)
    return out


def _linear_spec(data: Mapping[str, Any], source: str, name: str, kw: dict) -> ModelSpec:
    states = _str_list(source, "states", data.get("states"))
    if not states:
        raise _fail(source, "states", "a linear model needs states = [...]")
    kw["states"] = states
    kw.setdefault("inputs", ())
    mats = _table(source, "matrices", data.get("matrices", {}), MATRICES)
    if "A" not in mats:
        raise _fail(source, "matrices.A", "a linear model needs the matrix A")
    kw["matrices"] = dict(mats)
    return ModelSpec(source=source, name=name, structure="linear", **kw)


def read_spec(text: str, source: str) -> ModelSpec:
    """Parse TOML text of a model file."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise EstimationError(f"{source}: not valid TOML: {exc}") from None
    return parse_spec(data, source)
