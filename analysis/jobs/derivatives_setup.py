"""Setup of the derivatives job (``analysis.jobs.derivatives``): defaults, loading a
maneuver's time histories, the model with its outputs and per-maneuver constants, and the
aircraft constants."""

from __future__ import annotations

import importlib
from collections.abc import Mapping, Sequence
from dataclasses import replace
from typing import Any

import numpy as np
from sqlalchemy import select

from analysis.estimation import (
    AircraftConstants,
    EstimationError,
    Maneuver,
    Model,
    available_models,
    get_model,
)
from analysis.jobs.lookup import AircraftInfo
from ftdb.catalog import Catalog, CatalogError
from ftdb.runs import ManeuverData

METHODS = ("oe", "ee", "swr", "fem", "soe")
BUILTIN_MODELS = ("short_period", "lateral", "longitudinal")
OPTIONAL = ("thrust", "phi", "theta", "q", "p", "r", "ax", "ay", "az", "mass", "alpha", "beta",
            "pdot", "qdot", "rdot")  # fmt: skip
# measured angular accelerations: equation error uses them instead of differentiating p, q, r
MEASURED_RATES = ("pdot", "qdot", "rdot")
MIN_SEGMENT_S = 2.0  # shortest stretch between time-base jumps that is estimated from
DEFAULT_BIASES = {"short_period": ("q", "az"), "lateral": ("beta", "ay"), "longitudinal": ()}
# Constant terms. A control-position sensor bias or a trim that differs between maneuvers is
# a constant moment: Clda * bias_da is a Cl0. Left out, it biases the derivatives (the demo
# jet's aileron doublet of 0.52 deg with a -0.1 deg aileron bias gave Clda -0.08 for -0.178).
# Output error (oe): Cl0 and Cn0 are estimated per maneuver (MOMENT_BIASES), like the
# initial states and output biases; CY0 is left out because a constant sideslip shift
# (x0[beta] + d, bias[beta] - d, CY0 - CYb d, Cl0 - Clb d, Cn0 - Cnb d) leaves every output
# unchanged when all of them are free (a singular information matrix). Equation error has
# no such shift (beta is a regressor): every equation keeps its constant term there.
DEFAULT_ABSENT = {"lateral": ("CY0",)}  # CYp, CYda: predicted (lateral.toml)
DEFAULT_ABSENT_REGRESSION: dict[str, tuple[str, ...]] = {}
MOMENT_BIASES = {"lateral": ("Cl0", "Cn0")}
FLIGHT_PHASE = {"short_period": "A", "lateral": "A", "longitudinal": "B"}
INERTIAL = ("mass", "ix", "iy", "iz")
# Terms fixed at the aircraft's predicted value: each model's own ``predicted`` terms (the
# built-in files: analysis/estimation/models/builtin/*.toml), see analysis.jobs.derivatives_prior.


def import_plugins(modules: Sequence[str] | None) -> None:
    """Import Python modules by name (e.g. ones that call ``register_model``)."""
    for name in modules or ():
        try:
            importlib.import_module(name)
        except ImportError as exc:
            raise EstimationError(f"cannot import model module {name!r}: {exc}") from exc


def _definition_position(
    definition: Mapping[str, Any] | None, sensor: str = "accelerometer"
) -> tuple[float, ...] | None:
    """``[sensor_positions] <sensor> = [x, y, z]`` [m, body axes from the CG] of an aircraft
    definition, or None."""
    pos = ((definition or {}).get("sensor_positions") or {}).get(sensor)
    if pos is None:
        return None
    try:
        xyz = tuple(float(v) for v in pos)
    except (TypeError, ValueError):
        xyz = ()
    if len(xyz) != 3 or not all(np.isfinite(xyz)):
        raise CatalogError(f"sensor_positions.{sensor} must be [x, y, z] in m, not {pos!r}")
    return xyz


VANE_INPUTS = ("p", "q", "r", "vtas")


def _sensor_geometry(catalog: Catalog, raw: ManeuverData) -> Any:
    """The vane and airspeed-probe positions of the maneuver's aircraft definition
    (``[sensor_positions] alpha_vane, beta_vane, pitot``) as a ``SensorGeometry``, or None
    when it has none of them (or the maneuver has no aircraft)."""
    from analysis.jobs.lookup import maneuver_aircraft
    from ingest.compatibility.config import SensorGeometry

    try:
        info = maneuver_aircraft(catalog, raw.maneuver_id, raw.info.get("aircraft_id"),
                                 raw.info.get("configuration_id"), job="estimator")  # fmt: skip
    except CatalogError:
        return None
    pos = {
        v: _definition_position(info.definition, v) for v in ("alpha_vane", "beta_vane", "pitot")
    }
    pos = {v: xyz for v, xyz in pos.items() if xyz is not None and any(xyz)}
    return SensorGeometry(**pos) if pos else None


def corrected_air_data(
    frame: Any, corrections: Mapping[str, Any], geometry: Any
) -> dict[str, np.ndarray]:
    """vtas [m/s], alpha and beta [rad] at the CG from the raw ``vtas``, ``p q r`` and
    ``alpha_vane``/``beta_vane`` columns of ``frame`` with the sensor corrections, as the
    compatibility check models the sensors: each sensor's errors removed first, then the
    airspeed moved from the probe (``geometry.pitot``; only when set: else no ``vtas`` key)
    and the vanes to the CG with the corrected rates and CG airspeed
    (``ingest.compatibility.corrections.flow_angles_from_vanes``). Ingest's derived alpha and
    beta moved the raw vanes with the raw airspeed; removing the vane errors after that move
    leaves 1 - 1 / (scale * raw V / V) of the lever-arm term."""
    from ftdb.runs import apply_sensor_corrections
    from ingest.compatibility.corrections import flow_angles_from_vanes, probe_to_cg

    aux = apply_sensor_corrections({c: frame[c].to_numpy(dtype=float) for c in VANE_INPUTS},
                                   dict(corrections))  # fmt: skip
    vanes = {v: frame[v].to_numpy(dtype=float) for v in ("alpha_vane", "beta_vane")
             if v in frame.columns}  # fmt: skip
    out: dict[str, np.ndarray] = {}
    if any(geometry.pitot):
        # the probe reads |V + omega x r|: V along the CG flow direction, which needs V; from
        # the vanes' directions first, then twice from the CG angles (exact when they agree)
        vp = aux["vtas"]
        aux["vtas"] = probe_to_cg(vp, vanes, corrections, aux, geometry)
        for _ in range(2):
            flow = flow_angles_from_vanes(aux["vtas"], aux, corrections, geometry, **vanes)
            aux["vtas"] = probe_to_cg(vp, flow, {}, aux, geometry)
        out["vtas"] = aux["vtas"]
    out.update(flow_angles_from_vanes(aux["vtas"], aux, corrections, geometry, **vanes))
    return out


def accelerations_at_cg(
    man: Maneuver, position: Sequence[float] | None, *, window_s: float = 0.2
) -> Maneuver:
    """``man`` with its accelerometer channels (ax, ay, az [m/s^2]) moved from the sensor at
    ``position`` [m, body axes from the CG] to the CG.

    The specific force at r is ``a_cg + omegadot x r + omega x (omega x r)`` (Klein & Morelli
    2006, sec. 10.2); the angular accelerations are the measured pdot, qdot, rdot where
    recorded, else the smoothed numerical derivatives of p, q, r (local cubic over
    ``window_s``, ``analysis.estimation.differentiate``).
    Unchanged when ``position`` is None or zero, or when p, q or r is not recorded.
    """
    from analysis.estimation.differentiate import smooth_derivative

    if position is None or not any(position) or not all(man.has(c) for c in ("p", "q", "r")):
        return man
    accels = [c for c in ("ax", "ay", "az") if man.has(c)]
    if not accels:
        return man
    x, y, z = (float(v) for v in position)
    p, q, r = man["p"], man["q"], man["r"]
    pd, qd, rd = (man[f"{c}dot"] if man.has(f"{c}dot") else
                  smooth_derivative(man[c], man.dt, window_s=window_s) for c in "pqr")  # fmt: skip
    c1, c2, c3 = q * z - r * y, r * x - p * z, p * y - q * x  # omega x r
    offset = {
        "ax": (qd * z - rd * y) + (q * c3 - r * c2),
        "ay": (rd * x - pd * z) + (r * c1 - p * c3),
        "az": (pd * y - qd * x) + (p * c2 - q * c1),
    }
    sig = dict(man.signals)
    for c in accels:
        sig[c] = sig[c] - offset[c]
    return replace(man, signals=sig)


# the first input of a derived qbar's route (``ingest.derived``) that makes it 0.5 rho vtas^2
QBAR_FROM_VTAS = ("vtas", "vn")  # the airspeed route from vtas; the ground-velocity route


def _qbar_from_vtas(catalog: Catalog, record_id: int) -> bool:
    """Whether the record's qbar was derived at ingest as 0.5 rho vtas^2 from its vtas (the
    derived channel's source name lists the route's inputs, first the airspeed it used)."""
    from ftdb.models import Channel

    with catalog.session() as s:
        src = s.scalars(select(Channel.source_name).where(
            Channel.record_id == record_id, Channel.name == "qbar", Channel.derived.is_(True)
        )).first()  # fmt: skip
    return src is not None and label_uses_vtas(src)


def label_uses_vtas(label: str) -> bool:
    """Whether a derived channel's source label (``"vtas, h; ISA temperature at h"``: the
    route's inputs, then its assumptions) is a route that computes 0.5 rho vtas^2."""
    return label.split(";")[0].split(",")[0].strip() in QBAR_FROM_VTAS


def _qbar_from_qc(catalog: Catalog, record_id: int) -> bool:
    """Whether the record's qbar was derived at ingest from ps and qc (the pressures route:
    its source label lists ``ps`` and ``qc`` as the inputs)."""
    from ftdb.models import Channel

    with catalog.session() as s:
        src = s.scalars(select(Channel.source_name).where(
            Channel.record_id == record_id, Channel.name == "qbar", Channel.derived.is_(True)
        )).first()  # fmt: skip
    return src is not None and label_uses_qc(src)


def _qc_from_joint(catalog: Catalog, corrections: Mapping[str, Any]) -> bool:
    """Whether the qc correction comes from a joint check of the ``pitot`` group (one wind
    over the flight). Single-maneuver checks estimate a wind each, with which the airspeed
    and so the qc calibration is nearly collinear (demo jet: qc_scale 0.98-1.00 per maneuver
    against 1.005; the joint fit 1.0056): their qc is not applied to qbar."""
    from ftdb.models import CheckResult

    ids = list((corrections.get("compat_source") or {}).get("joint_checks") or ())
    if not ids:
        return False
    with catalog.session() as s:
        rows = s.scalars(select(CheckResult).where(CheckResult.id.in_(ids))).all()
    return any(str((r.figures or {}).get("group") or r.channel) == "pitot" for r in rows)


def label_uses_qc(label: str) -> bool:
    """Whether a derived channel's source label is the route from ps and qc (``"ps, qc"``,
    ``"ps, qc, tt"``)."""
    inputs = [x.strip() for x in label.split(";")[0].split(",")]
    return inputs[:2] == ["ps", "qc"]


def qbar_with_corrected_qc(
    ps: np.ndarray, qc_raw: np.ndarray, corrections: Mapping[str, Any]
) -> np.ndarray:
    """qbar [Pa] = (gamma/2) ps M^2 with M from ps [Pa] and the corrected impact pressure
    qc = (qc_raw - qc_bias) / qc_scale [Pa] (the check's pitot calibration), as ingest derives
    it from the raw qc (``ingest.derived.air_data_channels``)."""
    from ftdb.atmosphere import dynamic_pressure, mach_from_pressures
    from ftdb.runs import apply_sensor_corrections

    qc = apply_sensor_corrections({"qc": np.asarray(qc_raw, float)}, dict(corrections))["qc"]
    ps = np.asarray(ps, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        return dynamic_pressure(ps, mach_from_pressures(qc, ps))


def qbar_with_corrected_airspeed(
    qbar: np.ndarray, vtas_raw: np.ndarray, corrections: Mapping[str, Any]
) -> np.ndarray:
    """A qbar [Pa] derived at ingest from the raw vtas [m/s] (0.5 rho vtas^2) with the
    airspeed correction applied to it too: qbar (vtas_corrected / vtas_raw)^2, vtas_corrected
    = (vtas_raw - vtas_bias) / vtas_scale. Correcting vtas alone leaves qbar with twice the
    airspeed's error (2 % for the demo's 1 % scale factor)."""
    from ftdb.runs import apply_sensor_corrections

    v = np.asarray(vtas_raw, dtype=float)
    vc = apply_sensor_corrections({"vtas": v}, dict(corrections))["vtas"]
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.asarray(qbar, dtype=float) * (vc / v) ** 2


def correction_warnings(corrections: Mapping[str, Any], channels: Sequence[str]) -> list[str]:
    """Reasons to doubt the corrected airspeed of a maneuver whose model uses ``channels``
    (its inputs and outputs), from its ``recorded_corrections``: none with no corrections
    applied or no vtas used. Single-maneuver checks estimate a wind per maneuver, with which
    vtas_bias and vtas_scale are nearly collinear (demo sorties, clean legs: vtas 0.84 % low
    on ftdb-light, not identified and 1.2 % high on ftdb-jet; a joint fit with one wind over
    the flight: within 0.2 %)."""
    if not corrections or "vtas" not in channels:
        return []
    source = corrections.get("compat_source") or {}
    if source.get("joint_checks"):
        return []
    fix = "run `ftdb records compat RECORD --joint` (one wind over the flight)"
    if not any(k in corrections for k in ("vtas_bias", "vtas_scale")):
        return [f"vtas not corrected: no compatibility check identified the airspeed errors "
                f"(the derivatives scale with qbar and 1/V); {fix}"]  # fmt: skip
    return [f"vtas corrected from single-maneuver checks, each with its own wind (the "
            f"airspeed errors are nearly collinear with it; on the demo light aircraft 0.8 % "
            f"off); {fix}"]  # fmt: skip


def _load(
    catalog: Catalog,
    maneuver_id: int,
    needed: Sequence[str],
    use_compat: bool,
    optional: Sequence[str] = OPTIONAL,
    min_segment_s: float = MIN_SEGMENT_S,
) -> tuple[list[Maneuver], ManeuverData, dict[str, Any]]:
    """The maneuver's samples as one ``Maneuver`` per stretch between time-base jumps
    (``ftdb.runs.time_segments``; time [s] since the maneuver's first sample, each segment
    on its own uniform time base), the raw data and the sensor corrections applied."""
    from ftdb.runs import apply_sensor_corrections, maneuver_data, recorded_corrections

    raw = maneuver_data(catalog, maneuver_id)
    units = raw.units
    chans = list(needed)
    if "alpha" in chans and "alpha" not in units and "alpha_vane" in units:
        chans[chans.index("alpha")] = "alpha_vane"
    if "beta" in chans and "beta" not in units and "beta_vane" in units:
        chans[chans.index("beta")] = "beta_vane"
    absent = [c for c in chans if c not in units]
    if absent:
        from ftdb.derivations import missing_channels_hint

        raise EstimationError(f"maneuver {maneuver_id} {missing_channels_hint(absent)}")
    extra = [c for c in dict.fromkeys(optional) if c in units and c not in chans]
    corr = recorded_corrections(catalog, raw.record_id, maneuver_id) if use_compat else {}
    # vtas and flow angles from the raw probe and vanes: corrected first, then moved to the
    # CG (corrected_air_data); only with corrections, sensor positions and p, q, r, vtas
    angles = [a for a in ("alpha", "beta") if f"{a}_vane" in units
              and (a in chans + extra or f"{a}_vane" in chans)]  # fmt: skip
    geometry = None
    if corr and (angles or "vtas" in chans + extra) and all(c in units for c in VANE_INPUTS):
        geometry = _sensor_geometry(catalog, raw)
    aux = [c for c in (*VANE_INPUTS, "alpha_vane", "beta_vane") if c in units] if geometry else []
    rescale_qbar = bool(corr) and "qbar" in chans + extra and "vtas" in units \
        and _qbar_from_vtas(catalog, raw.record_id)  # fmt: skip
    # a qbar derived from ps and qc is recomputed from the calibrated qc (issue 19: the demo
    # jet's qc scale 1.005 made every derivative 0.4 % small)
    qc_qbar = (not rescale_qbar and any(k in corr for k in ("qc_bias", "qc_scale"))
               and "qbar" in chans + extra and "ps" in units and "qc" in units
               and _qbar_from_qc(catalog, raw.record_id)
               and _qc_from_joint(catalog, corr))  # fmt: skip
    cols = list(dict.fromkeys(chans + extra + aux + (["vtas"] if rescale_qbar else [])
                              + (["ps", "qc"] if qc_qbar else [])))  # fmt: skip
    frames = raw.segments(cols)
    t_first = float(frames[0].index[0])
    mans = []
    for k, frame in enumerate(frames):
        t = frame.index.to_numpy(dtype=float)
        if len(frames) > 1 and (t[-1] - t[0] < min_segment_s or t.size < 10):
            gap = t[0] - float(frames[k - 1].index[-1]) if k else float(frames[1].index[0]) - t[-1]
            raise EstimationError(
                f"maneuver {maneuver_id}: its time base jumps by {gap:.3g} s "
                f"{'before' if k else 'after'} t = {t[0] - t_first:.3f} s, leaving a "
                f"{t[-1] - t[0]:.3g} s segment (under {min_segment_s:g} s): trim the maneuver "
                f"to its long segments"
            )
        sig = {c.removesuffix("_vane"): frame[c].to_numpy(dtype=float) for c in chans + extra}
        sig = apply_sensor_corrections(sig, corr)
        if geometry is not None:
            at_cg = corrected_air_data(frame, corr, geometry)
            sig.update({a: at_cg[a] for a in (*angles, "vtas") if a in at_cg and a in sig})
        if rescale_qbar:
            sig["qbar"] = qbar_with_corrected_airspeed(sig["qbar"], frame["vtas"].to_numpy(float),
                                                       corr)  # fmt: skip
        if qc_qbar:
            sig["qbar"] = qbar_with_corrected_qc(frame["ps"].to_numpy(float),
                                                 frame["qc"].to_numpy(float), corr)  # fmt: skip
        # a uniform time base within the segment (the estimators integrate at one data rate)
        tu = np.linspace(t[0], t[-1], t.size)
        if not np.allclose(tu, t, rtol=0, atol=1e-9):
            sig = {c: np.interp(tu, t, v) for c, v in sig.items()}
        name = f"maneuver {maneuver_id}" + (f" segment {k + 1}" if len(frames) > 1 else "")
        meta = {"maneuver_id": maneuver_id, "segment": k + 1, "segments": len(frames)}
        mans.append(Maneuver(tu - t_first, sig, name, meta))
    return mans, raw, corr


OUTPUTS = {
    "short_period": ("alpha", "q", "az"),
    "lateral": ("beta", "p", "r", "phi", "ay"),
    "longitudinal": ("vtas", "alpha", "theta", "q", "ax", "az"),
}
CORE_OUTPUTS = {"short_period": 2, "lateral": 4, "longitudinal": 4}


def _outputs(catalog: Catalog, maneuver_id: int, model: str) -> tuple[str, ...]:
    """A built-in model's outputs: its state channels plus the accelerations the record has."""
    from ftdb.models import Channel
    from ftdb.models import Maneuver as ManeuverRow

    with catalog.session() as s:
        m = s.get(ManeuverRow, maneuver_id)
        if m is None:
            raise CatalogError(f"no maneuver {maneuver_id}")
        have = set(s.scalars(select(Channel.name).where(Channel.record_id == m.record_id)))
    have |= {c.removesuffix("_vane") for c in have}
    outs = OUTPUTS[model]
    core = CORE_OUTPUTS[model]
    return outs[:core] + tuple(o for o in outs[core:] if o in have)


def check_request(*, method: str | None = None, model: str | None = None) -> None:
    """Raise EstimationError unless ``method`` (when given) is one of ``METHODS`` and
    ``model`` (when given) a registered model or a model file (``.toml``)."""
    from analysis.estimation.models import is_model_file

    if method is not None and method not in METHODS:
        raise EstimationError(f"method must be one of {', '.join(METHODS)}, not {method!r}")
    if model is not None and not is_model_file(model) and model not in available_models():
        raise EstimationError(
            f"model must be one of {', '.join(available_models())}, a model file (.toml, "
            f"docs/models.md) or one registered with analysis.estimation.register_model, "
            f"not {model!r}"
        )


def _build_model(
    catalog: Catalog, first_id: int, model: str, outputs: Sequence[str] | None
) -> Model:
    """The registered model ``model``; built-in ones with ``outputs`` (default: states plus
    the recorded accelerations), user models with their own outputs unless given."""
    check_request(model=model)
    if model in OUTPUTS:
        outs = tuple(outputs) if outputs else _outputs(catalog, first_id, model)
        return get_model(model, outputs=outs)
    if not outputs:
        return get_model(model)
    try:
        return get_model(model, outputs=tuple(outputs))
    except TypeError:
        mdl = get_model(model)
        if tuple(outputs) != mdl.outputs:
            raise EstimationError(
                f"model {model!r} has fixed outputs {list(mdl.outputs)}; --outputs cannot "
                f"change them"
            ) from None
        return mdl


def _constants(
    infos: Sequence[AircraftInfo],
    mass_channel: np.ndarray | None,
    required: Sequence[str] = INERTIAL,
) -> AircraftConstants:
    """The constants of the estimate, from the first maneuver's aircraft and configuration
    (mass: the mean of the ``mass`` channel when every maneuver has one); raises when a
    maneuver's configuration lacks a ``required`` value."""
    need = [k for k in INERTIAL if k in required and not (k == "mass" and mass_channel is not None)]
    for i in infos:
        missing = i.lacking(need)
        if missing:
            raise EstimationError(
                f"{i.describe()} lacks {', '.join(missing)} (needed for the derivative estimate)"
            )
    info = infos[0]
    mass = float(np.mean(mass_channel)) if mass_channel is not None else info.mass
    have = {"mass": mass, "ix": info.ix, "iy": info.iy, "iz": info.iz}
    # constants the model does not use may be unknown: NaN, so any use of them shows
    vals = {k: (np.nan if v is None else float(v)) for k, v in have.items()}
    return AircraftConstants(
        s=info.s, b=info.b, cbar=info.cbar, mass=vals["mass"], ix=vals["ix"], iy=vals["iy"],
        iz=vals["iz"], ixz=info.ixz or 0.0, thrust_tilt=float(info.thrust.get("tilt", 0.0)),
        thrust_arm=_optional(info.thrust.get("arm")), g=info.gravity,
    )  # fmt: skip


def _optional(value: Any) -> float | None:
    return None if value is None else float(value)


def with_maneuver_constants(model: Model, names: Sequence[str]) -> Model:
    """``model`` with the parameters ``names`` (constant terms of the state equations, e.g. Cl0
    and Cn0) estimated per maneuver.

    Each becomes an extra state with zero derivative (state augmentation), so the output-error
    estimator fits its value per maneuver as one more initial state (``x0[Cl0]@maneuver``);
    the shared parameters become absent. Start value: the maneuver's channel of that name, if
    any, else 0. The named parameters must enter the state equations only: the output
    equations see them only through the state derivatives.
    """
    names = tuple(names)
    for n in names:
        model.parameter(n)  # raises for unknown names
    if not names:
        return model
    nx = len(model.states)
    base_f, base_h, transform = model.state_fn, model.output_fn, model.param_transform

    def _sub(x: np.ndarray, p: Mapping[str, Any]) -> dict[str, Any]:
        p2 = dict(p)
        for j, n in enumerate(names):
            v = x[..., nx + j]
            # constant in time: over a whole history (nb, N) one value per batch row (nb, 1)
            p2[n] = v[..., :1] if v.ndim >= 2 else v
        return dict(transform(p2)) if transform is not None else p2

    def f(x, u, p, c):
        xd = base_f(x[..., :nx], u, _sub(x, p), c)
        out = np.zeros(xd.shape[:-1] + (nx + len(names),))
        out[..., :nx] = xd
        return out

    def h(x, xdot, u, p, c):
        return base_h(x[..., :nx], xdot[..., :nx], u, _sub(x, p), c)

    base = model.with_parameters(absent=names)
    return replace(
        base,
        states=(*model.states, *names),
        state_channels=(*model.state_channels, *names),
        state_fn=f,
        output_fn=h,
        param_transform=None,
        description=f"{model.description}; {', '.join(names)} per maneuver",
    )
