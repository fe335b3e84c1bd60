"""Model files: loading (``load_model_file``), building a Model from a ``ModelSpec`` and the
built-in models, which are model files shipped in ``builtin/`` (format: docs/models.md)."""

from __future__ import annotations

import copy
import hashlib
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from functools import cache
from importlib import resources
from pathlib import Path
from typing import Any

from analysis.estimation.errors import EstimationError
from analysis.estimation.models.aero import build_aero_model
from analysis.estimation.models.base import Model, Parameter
from analysis.estimation.models.linear import linear_model
from analysis.estimation.models.spec import OUTPUTS, ModelSpec, parse_spec, read_spec

BUILTIN = ("short_period", "longitudinal", "lateral")


@dataclass(frozen=True)
class ModelFile:
    """A loaded model file: the model, the file's text and sha256, and its path."""

    model: Model
    text: str
    sha256: str
    path: str
    spec: ModelSpec

    def record(self) -> dict[str, str]:
        """What a run stores about the file: path, sha256 and text."""
        return {"path": self.path, "sha256": self.sha256, "text": self.text}


def build_model(spec: ModelSpec) -> Model:
    """The Model a validated model file describes."""
    if spec.structure != "linear":
        return build_aero_model(spec)
    params = {}
    for n, ps in spec.parameters.items():
        if ps.status == "predicted":
            raise EstimationError(
                f"{spec.where('parameters.' + n)}: 'predicted' needs a nondimensional "
                f"structure (short_period, longitudinal, lateral); give a value"
            )
        value = 0.0 if ps.value is None else ps.value
        params[n] = Parameter(n, ps.unit or "1", value, ps.status, ps.lower, ps.upper,
                              ps.description)  # fmt: skip
    m = spec.matrices
    model = linear_model(
        spec.name, states=spec.states, inputs=spec.inputs, outputs=spec.outputs or None,
        A=m["A"], B=m.get("B"), C=m.get("C"), D=m.get("D"), F0=m.get("F0"), Y0=m.get("Y0"),
        parameters=params, where=spec.source, key_prefix="matrices.",
    )  # fmt: skip
    if spec.description:
        model = replace(model, description=spec.description)
    return model


def load_model_file(path: str | Path, *, outputs: Sequence[str] | None = None) -> ModelFile:
    """Read, validate and build the model file at ``path``; ``outputs`` (when given) replace
    the file's outputs (nondimensional structures; a linear model's are set by its C)."""
    p = Path(path)
    try:
        raw = p.read_bytes()
    except OSError as exc:
        raise EstimationError(f"{p}: cannot read model file ({exc.strerror})") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise EstimationError(f"{p}: a model file must be UTF-8 text") from None
    spec = read_spec(text, str(p))
    if outputs and tuple(outputs) != spec.outputs:
        spec = _with_outputs(spec, tuple(outputs))
    return ModelFile(build_model(spec), text, hashlib.sha256(raw).hexdigest(), str(p), spec)


def _with_outputs(spec: ModelSpec, outputs: tuple[str, ...]) -> ModelSpec:
    if spec.structure == "linear":
        raise EstimationError(
            f"{spec.where('outputs')}: a linear model's outputs are set by the file "
            f"({list(spec.outputs or spec.states)}); change them there, not with outputs"
        )
    allowed = OUTPUTS[spec.structure]
    bad = [o for o in outputs if o not in allowed]
    if bad:
        raise EstimationError(
            f"{spec.where('outputs')}: unknown output(s) {bad} for structure "
            f"{spec.structure!r} (allowed: {', '.join(allowed)})"
        )
    return replace(spec, outputs=outputs)


def is_model_file(name: str) -> bool:
    """Whether a ``--model`` value names a model file (ends in .toml) rather than a model."""
    return str(name).lower().endswith(".toml")


def load_if_model_file(model: str, outputs: Sequence[str] | None = None) -> ModelFile | None:
    """The loaded model file when ``model`` names one (``is_model_file``), else None."""
    return load_model_file(model, outputs=outputs) if is_model_file(model) else None


@cache
def _builtin_text(name: str) -> str:
    return (resources.files("analysis.estimation.models") / "builtin" / f"{name}.toml").read_text(
        encoding="utf-8"
    )


def builtin_file(name: str) -> ModelFile:
    """The shipped model file of built-in model ``name``."""
    text = _builtin_text(name)
    source = f"builtin/{name}.toml"
    spec = read_spec(text, source)
    sha = hashlib.sha256(text.encode("utf-8")).hexdigest()
    return ModelFile(build_model(spec), text, sha, source, spec)


def _builtin(name: str, edit: Mapping[str, Any], statuses: Mapping[str, str]) -> Model:
    """Built-in model ``name`` with top-level keys replaced (``edit``; nested dicts merged)
    and parameter statuses changed (``statuses``)."""
    data = copy.deepcopy(tomllib.loads(_builtin_text(name)))
    for k, v in edit.items():
        if isinstance(v, dict):
            data.setdefault(k, {}).update(v)
        else:
            data[k] = v
    params = data.setdefault("parameters", {})
    for n, st in statuses.items():
        entry = params.get(n, {})
        entry = dict(entry) if isinstance(entry, dict) else {}
        entry["status"] = st
        entry.pop("fixed", None)
        params[n] = entry
    return build_model(parse_spec(data, f"builtin/{name}.toml"))


def short_period(
    *,
    outputs: Sequence[str] = ("alpha", "q"),
    alpha_dot: bool = False,
    gravity: str = "attitude",
) -> Model:
    """Built-in short-period model (``builtin/short_period.toml``); outputs from alpha, q, az,
    qdot, nz; ``gravity="level"`` assumes zero flight-path angle, wings level;
    ``alpha_dot`` frees Cmadot."""
    statuses = {"Cmadot": "free"} if alpha_dot else {}
    return _builtin("short_period", {"outputs": list(outputs), "gravity": gravity}, statuses)


def longitudinal(
    *,
    outputs: Sequence[str] = ("vtas", "alpha", "theta", "q", "ax", "az"),
    alpha_dot: bool = False,
    speed_terms: bool = False,
    v_ref: float | None = None,
) -> Model:
    """Built-in full longitudinal model (``builtin/longitudinal.toml``); ``speed_terms`` frees
    CLV, CDV, CmV with V0 = ``v_ref`` [m/s] or each maneuver's first airspeed sample."""
    statuses = {"Cmadot": "free"} if alpha_dot else {}
    if speed_terms:
        statuses.update(CLV="free", CDV="free", CmV="free")
    edit: dict[str, Any] = {"outputs": list(outputs)}
    if v_ref is not None:
        edit["normalization"] = {"v0": float(v_ref)}
    return _builtin("longitudinal", edit, statuses)


def lateral(
    *,
    outputs: Sequence[str] = ("beta", "p", "r", "phi", "ay"),
    absent: Sequence[str] = (),
) -> Model:
    """Built-in lateral-directional model (``builtin/lateral.toml``); ``absent`` names the
    terms left out; CYp and CYda, unless named there, are ``predicted`` (fixed at the
    aircraft's prediction by the derivatives job, else left out); every other term is free."""
    base = builtin_file("lateral").spec
    names = [n for t in base.coefficients.values() for n in t]
    unknown = [a for a in absent if a not in names]
    if unknown:
        raise EstimationError(f"lateral: unknown parameter(s) {unknown} in absent (has: {names})")
    predicted = {n for n, ps in base.parameters.items() if ps.status == "predicted"}
    statuses = {n: ("absent" if n in absent else "free") for n in names
                if n in absent or n not in predicted}  # fmt: skip
    return _builtin("lateral", {"outputs": list(outputs)}, statuses)
