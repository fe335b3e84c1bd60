"""The catalog side of the compatibility check: the post-ingest step and ``run_on_record``.

Per maneuver (or over a whole record): read the channels over the time range, reconstruct the
flight path (:func:`ingest.compatibility.reconstruct`, or ``reconstruct_record`` in windows)
with the sensor geometry, free parameters and limits of the channel profile, write the
measured and reconstructed time histories as one store file (``result.signals()``: ``X`` and
``X_reconstructed`` columns) and store a ``compatibility`` check result whose figures are the
summary plus ``store_path``. At ingest (``--config compat=on``) this runs inside the record's
transaction; ``run_on_record`` runs it on a record already in the catalog, in a transaction of
its own. Store files written by a transaction that rolls back are deleted again (unless a
committed row points to the same content); a killed process leaves at most orphans for
``ftdb store gc``.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from ingest.quality import CheckResult

from .config import (
    INITIAL_STATES,
    METHODS,
    PRIORS,
    WIND_NAMES,
    CompatibilityConfig,
    CompatibilityLimits,
    SensorGeometry,
)
from .errors import CompatibilityError
from .method import choose_method, reconstruct_maneuver
from .parameters import PARAMETERS
from .result import CompatibilityResult

__all__ = [
    "COMPAT_CHANNELS",
    "CompatRun",
    "config_from_profile",
    "post_ingest_step",
    "run_on_record",
    "settings_names",
    "signals_table",
]

COMPAT_CHANNELS = (
    "ax",
    "ay",
    "az",
    "p",
    "q",
    "r",
    "vtas",
    "phi",
    "theta",
    "psi",
    "alpha_vane",
    "beta_vane",
    "alpha",
    "beta",
    "h",
    "vn",
    "ve",
    "vd",
    "qc",
    "ps",
    "sat",
    "tt",
)
SENSORS = ("alpha_vane", "beta_vane", "accelerometer", "pitot", "gps_antenna")
ReadWindow = Callable[[Sequence[str], float, float], tuple[np.ndarray, dict[str, np.ndarray]]]


@dataclass(frozen=True)
class _Target:
    """One time range to check: a maneuver (``maneuver_id``) or the whole record (None);
    ``flags`` are the maneuver's segmentation quality flags (``auto`` method)."""

    maneuver_id: int | None
    t_start: float
    t_end: float
    flags: tuple[str, ...] = ()


def _target(m: Any) -> _Target:
    """The target of a Maneuver row."""
    return _Target(m.id, m.t_start, m.t_end, tuple(getattr(m, "quality_flags", None) or ()))


@dataclass(frozen=True)
class CompatRun:
    """What ``run_on_record`` stored: one dict per check result (``id``, ``maneuver_id``,
    ``verdict``, ``message``, ``store_path``, ``figures``) and notes."""

    record_id: int
    checks: tuple[dict[str, Any], ...]
    notes: tuple[str, ...] = field(default_factory=tuple)

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable form."""
        return {"record_id": self.record_id, "checks": list(self.checks), "notes": list(self.notes)}


def config_from_profile(
    profile: Any,
    *,
    free: Sequence[str] | None = None,
    fixed: Mapping[str, float] | None = None,
    settings: Mapping[str, Any] | None = None,
    notes: list[str] | None = None,
    calm_air: bool = False,
) -> CompatibilityConfig:
    """The check's configuration from a channel profile: ``[positions]`` give the sensor
    geometry, ``[compatibility]`` the config fields and ``[compatibility.limits]`` the limits.

    ``free`` replaces the profile's free set; ``fixed`` (name -> value) is merged over its
    ``values`` and held fixed; ``settings`` (other config fields, e.g. ``attitude_biases``)
    are merged over the profile's. ``calm_air`` (the record's sidecar flag) fixes the wind at
    zero unless the settings or ``fixed`` say otherwise about the wind. A bad profile table is
    noted in ``notes`` and its defaults used; settings, ``free`` or ``fixed`` the config
    refuses raise ``CompatibilityError``.
    """
    notes = notes if notes is not None else []
    comp = dict(profile.compatibility) if profile is not None else {}
    pos = {k: v for k in SENSORS if (v := profile.position(k) if profile else None)}
    geometry = SensorGeometry(**pos)
    limits_kw = comp.get("limits", {})
    try:
        limits = CompatibilityLimits(**limits_kw) if limits_kw else CompatibilityLimits()
    except TypeError as exc:
        notes.append(f"compatibility: bad [compatibility.limits] in profile: {exc}")
        limits = CompatibilityLimits()
    cfg_kw = {k: v for k, v in comp.items() if k != "limits"}
    cfg_kw.update(settings or {})
    if free is not None:
        cfg_kw["free"] = tuple(free)
    elif cfg_kw.get("free") is not None:
        cfg_kw["free"] = tuple(cfg_kw["free"])
    if fixed:
        cfg_kw["values"] = {**dict(cfg_kw.get("values", {})), **dict(fixed)}
        cfg_kw["fixed"] = tuple(dict.fromkeys((*cfg_kw.get("fixed", ()), *fixed)))
    for key in ("sharing", "joint"):  # the joint fit's rules (ingest.compatibility.sharing)
        cfg_kw.pop(key, None)
    user_wind = {"estimate_wind", "calm_air"} & set(settings or {}) or set(WIND_NAMES) & set(
        fixed or {}
    )
    if calm_air and not user_wind and not cfg_kw.get("estimate_wind"):
        cfg_kw["calm_air"] = True
        notes.append("compatibility: wind fixed at zero (sidecar calm_air)")
    try:
        return CompatibilityConfig(geometry=geometry, limits=limits, **cfg_kw)
    except (TypeError, ValueError) as exc:
        if settings or free is not None or fixed:
            raise CompatibilityError(f"bad request: {exc}") from None
        notes.append(f"compatibility: bad [compatibility] in profile: {exc}")
        return CompatibilityConfig(geometry=geometry, limits=limits)


def signals_table(result: CompatibilityResult) -> Any:
    """The store table of a result's measured and reconstructed time histories: ``time`` [ns
    since record start] and ``result.signals()`` (``X``, ``X_reconstructed``), SI units."""
    from ftdb.store import ChannelMeta, make_table, seconds_to_ns
    from ftdb.vocab import CHANNELS_BY_NAME

    sig = result.signals()
    for axis in "ned":  # the filter-error method's wind time history
        wind = result.reconstructed.get(f"wind_{axis}")
        if wind is not None:
            sig[f"wind_{axis}_reconstructed"] = np.asarray(wind, float)
    meta = {}
    for name in sig:
        base = name.removesuffix("_reconstructed")
        ch = CHANNELS_BY_NAME.get(base) or CHANNELS_BY_NAME.get(base.removesuffix("_vane"))
        unit = ch.unit if ch else ("m/s" if base.startswith("wind_") else "")
        meta[name] = ChannelMeta(unit=unit, source_name=base, derived=name != base)
    return make_table(seconds_to_ns(result.t), sig, meta, {"ftdb_content": "compatibility"})


def _track_written(catalog: Any, session: Any) -> list[str]:
    """Store keys written in ``session``'s transaction; deleted again if it rolls back
    (unless a committed row references the same content-addressed file)."""
    from sqlalchemy import event

    written: list[str] = []

    def discard(_session: Any) -> None:
        if not written:
            return
        try:
            used = catalog.referenced_store_keys()
            for key in dict.fromkeys(written):
                if key not in used and catalog.store.exists(key):
                    catalog.store.delete(key)
        except Exception:  # noqa: BLE001 - best effort; `ftdb store gc` removes the rest
            pass
        written.clear()

    event.listen(session, "after_rollback", discard)
    return written


def _run_checks(
    *,
    catalog: Any,
    read_window: ReadWindow,
    add_check: Callable[[CheckResult, int | None], None],
    written: list[str],
    config: CompatibilityConfig,
    targets: Iterable[_Target],
    window_s: float | None = None,
    strict: bool = False,
    extra: Mapping[str, Any] | None = None,
    prior_std_errors: Mapping[str, float] | None = None,
) -> None:
    """Check each target and store its result (failures as a ``fail`` check, as at ingest).

    ``window_s``: whole-record fit in windows of that length. ``strict``: a problem with the
    requested parameters (a ``CompatibilityError`` naming parameters) raises instead.
    ``prior_std_errors``: standard errors of the ``config.values`` priors (their consider part).
    """
    for tg in targets:
        where = f"maneuver {tg.maneuver_id}" if tg.maneuver_id is not None else "the record"
        method, reason = choose_method(config.method, tg.flags, whole_record=window_s is not None)
        how = {"method": method, "method_reason": reason}
        t, chans = read_window(COMPAT_CHANNELS, tg.t_start, tg.t_end)
        try:
            try:
                res, fe_figures = reconstruct_maneuver(
                    t, chans, config=config, method=method, window_s=window_s,
                    prior_std_errors=prior_std_errors,
                )  # fmt: skip
            except CompatibilityError as exc:
                if not (config.method == "auto" and method == "filter_error"):
                    raise
                # auto: the filter cannot run here (e.g. parameters it cannot separate);
                # output error still checks the maneuver, and the reason says so
                how = {
                    "method": "output_error",
                    "method_reason": f"{reason}; filter error could not run ({exc}); "
                    "output error instead",
                }
                res, fe_figures = reconstruct_maneuver(
                    t, chans, config=config, method="output_error", window_s=window_s,
                    prior_std_errors=prior_std_errors,
                )  # fmt: skip
        except Exception as exc:  # noqa: BLE001 - one maneuver must not sink the record
            if strict and isinstance(exc, CompatibilityError) and exc.parameters:
                err = CompatibilityError(f"{where}: {exc}")
                err.channel, err.parameters = exc.channel, exc.parameters
                raise err from None
            problem = getattr(exc, "problem", None) or str(exc)
            add_check(
                CheckResult(
                    "compatibility",
                    "fail",
                    {"error": str(problem)[:500], **how, **(extra or {})},
                    f"compatibility could not run on {where}: {str(exc)[:300]}",
                ),
                tg.maneuver_id,
            )
            continue
        stored = catalog.store.write(signals_table(res))
        written.append(stored.path)
        figures = {
            **res.summary(),
            **how,
            **fe_figures,
            "t_start": float(tg.t_start),
            "t_end": float(tg.t_end),
            **(extra or {}),
            "store_path": stored.path,
        }
        add_check(
            CheckResult("compatibility", res.verdict, figures, f"compatibility {res.verdict} "
                        f"on {where}"),
            tg.maneuver_id,
        )  # fmt: skip


def record_priors(
    figures: Mapping[str, Any], config: CompatibilityConfig
) -> tuple[dict[str, float], dict[str, float]]:
    """(values, standard errors) of a whole-record check's sensor parameters (no states or
    wind) that it estimated with a finite standard error; names ``config.fixed`` holds are
    left out (they keep their given values)."""
    values: dict[str, float] = {}
    std_errors: dict[str, float] = {}
    for p in figures.get("parameters") or ():
        name = p.get("name")
        spec = PARAMETERS.get(name)
        if spec is None or spec.local or not p.get("free") or name in config.fixed:
            continue
        value, se = p.get("value"), p.get("std_error")
        if value is None or se is None or not (np.isfinite(value) and np.isfinite(se)):
            continue
        values[name], std_errors[name] = float(value), float(se)
    return values, std_errors


def post_ingest_step(ctx: Any) -> None:
    """Data compatibility (flight-path reconstruction) per maneuver, when ``compat`` is on,
    then jointly over the record's maneuvers when the profile's ``[compatibility] joint`` is
    true (``joint_step.post_ingest_joint``).

    ``ctx`` is the pipeline's ``IngestContext`` (inside the record's transaction).
    """
    if not ctx.options.compat:
        return
    if not ctx.maneuvers:
        ctx.notes.append("compatibility: no maneuvers to check")
        return
    calm = bool(ctx.sidecar is not None and ctx.sidecar.calm_air)
    config = config_from_profile(ctx.profile, notes=ctx.notes, calm_air=calm)
    _run_checks(
        catalog=ctx.catalog,
        read_window=ctx.read_window,
        add_check=lambda c, mid: ctx.add_check(c, maneuver_id=mid),
        written=_track_written(ctx.catalog, ctx.session),
        config=config,
        targets=[_target(m) for m in ctx.maneuvers],
        extra={"run": "ingest"},
    )
    # the joint fit over the record's maneuvers, when the profile asks for it
    from .joint_step import post_ingest_joint

    post_ingest_joint(ctx)


def resolve_profile(record: Any, profile: Any, notes: list[str]) -> Any:
    """The profile given, else the built-in one the record was ingested with, else None."""
    from ingest.profiles import ProfileError, builtin_profiles, load_profile

    if profile is not None:
        try:
            prof = load_profile(profile)
        except (ProfileError, OSError) as exc:
            raise CompatibilityError(f"profile {exc}") from None
        if record.profile_hash and prof.content_hash != record.profile_hash:
            notes.append(
                f"profile {prof.label} differs from the one record {record.id} was ingested with"
                f" ({record.profile_name} {record.profile_version or ''})".rstrip()
            )
        return prof
    if not record.profile_name:
        notes.append("record ingested without a profile: sensor positions zero, default limits")
        return None
    path = builtin_profiles().get(record.profile_name)
    if path is None:
        raise CompatibilityError(
            f"record {record.id} was ingested with profile {record.profile_name!r}, which is not"
            " built in: give it (--profile FILE) for its sensor positions and limits"
        )
    prof = load_profile(path)
    if record.profile_hash and prof.content_hash != record.profile_hash:
        notes.append(f"built-in profile {record.profile_name} changed since ingest; used as is")
    return prof


def check_names(free: Sequence[str] | None, fixed: Mapping[str, float]) -> None:
    names = [*(free or ()), *fixed]
    unknown = tuple(dict.fromkeys(n for n in names if n not in PARAMETERS))
    if unknown:
        raise CompatibilityError(
            f"unknown parameter name(s); known: {', '.join(PARAMETERS)}", parameters=unknown
        )
    both = tuple(n for n in (free or ()) if n in fixed)
    if both:
        raise CompatibilityError("both free and fixed", parameters=both)
    bad = tuple(n for n, v in fixed.items() if not np.isfinite(float(v)))
    if bad:
        raise CompatibilityError("fixed value not finite", parameters=bad)


_NOT_SETTINGS = frozenset({"geometry", "limits", "free", "values", "fixed", "priors"})


def settings_names() -> tuple[str, ...]:
    """``CompatibilityConfig`` fields ``run_on_record(settings=...)`` accepts."""
    return tuple(f.name for f in fields(CompatibilityConfig) if f.name not in _NOT_SETTINGS)


def coerce_settings(settings: Mapping[str, Any] | None) -> dict[str, Any]:
    """Settings with values of the field's type (strings such as ``on``/``off``/``0.5`` from
    the command line converted); an unknown name or a bad value raises CompatibilityError."""
    out: dict[str, Any] = {}
    default = CompatibilityConfig()
    for key, value in (settings or {}).items():
        if key not in settings_names():
            raise CompatibilityError(
                f"unknown setting {key!r}; known: {', '.join(settings_names())}"
            )
        ref = getattr(default, key)
        text = str(value).strip().lower()
        if key in ("method", "initial_states"):
            known = METHODS if key == "method" else INITIAL_STATES
            if text not in known:
                raise CompatibilityError(
                    f"setting {key}={value!r}: expected one of {', '.join(known)}"
                )
            out[key] = text
            continue
        try:
            if isinstance(ref, bool) or ref is None:
                if isinstance(value, bool):
                    out[key] = value
                elif text in {"on", "true", "yes", "1"}:
                    out[key] = True
                elif text in {"off", "false", "no", "0"}:
                    out[key] = False
                elif ref is None and text in {"auto", "none"}:
                    out[key] = None
                else:
                    raise ValueError(value)
            elif isinstance(ref, int):
                out[key] = int(value)
            else:
                out[key] = float(value)
        except (TypeError, ValueError):
            kind = "on or off" if isinstance(ref, bool) or ref is None else type(ref).__name__
            raise CompatibilityError(f"setting {key}={value!r}: expected {kind}") from None
    return out


def record_context(catalog: Any, session: Any, rec: Any, profile: Any) -> Any:
    """An ``IngestContext`` over a record already in the catalog (its ``read_window`` reads
    the record's stored channels)."""
    from sqlalchemy import select

    from ftdb.models import Aircraft, Flight, RecordFile
    from ftdb.models import Channel as ChannelRow
    from ingest.pipeline import IngestContext, IngestOptions

    s = session
    rows = s.scalars(select(RecordFile).where(RecordFile.record_id == rec.id))
    files = {f.group: f for f in rows}
    by_id = {f.id: f.group for f in files.values()}
    chan_q = select(ChannelRow.name, ChannelRow.file_id).where(ChannelRow.record_id == rec.id)
    channels = {n: by_id[fid] for n, fid in s.execute(chan_q).tuples() if fid in by_id}
    flight = s.get(Flight, rec.flight_id) if rec.flight_id is not None else None
    return IngestContext(
        catalog=catalog,
        session=s,
        path=Path(rec.source_path or rec.source_name),
        record=rec,
        flight=flight,
        aircraft=s.get(Aircraft, flight.aircraft_id) if flight is not None else None,
        configuration=None,
        profile=profile,
        sidecar=None,
        options=IngestOptions(compat=True),
        files=files,
        channels=channels,
    )


def run_on_record(
    catalog: Any,
    record_id: int,
    *,
    maneuver_ids: Sequence[int] | None = None,
    whole_record: bool = False,
    window_s: float = 60.0,
    free: Sequence[str] | None = None,
    fixed: Mapping[str, float] | None = None,
    settings: Mapping[str, Any] | None = None,
    profile: str | Path | Any | None = None,
    priors: str | None = None,
) -> CompatRun:
    """Run the compatibility check on a record already in the catalog and store the results
    (check results with their time histories, one transaction) the same way as at ingest.

    ``maneuver_ids``: the record's maneuvers to check (default: all of them);
    ``whole_record``: one fit over the whole record in windows of about ``window_s`` s (the
    result belongs to the record, not a maneuver); ``free``: the parameters to estimate
    (replaces the default and the profile's set; see ``PARAMETERS``); ``fixed``: parameters
    held at the given values; ``settings``: other ``CompatibilityConfig`` fields over the
    profile's (``settings_names()``, e.g. ``attitude_biases=True``); ``profile``: channel
    profile (default: the built-in profile the record was ingested with); ``priors``:
    ``whole`` fits the whole record first (stored as with ``whole_record``) and gives each
    maneuver check the record's sensor estimates as ``config.values`` and their standard
    errors as ``prior_std_errors`` (a consider part in both methods), so a
    parameter a maneuver cannot identify is fixed at the record estimate; ``none`` the
    nominal priors; default: the profile's ``[compatibility] priors`` (else ``none``).

    Bad requests raise ``CompatibilityError`` (one line) and store nothing: unknown record, a
    maneuver of another record, unknown parameter or setting names, or requested parameters
    the data cannot identify. A maneuver whose channels do not allow the check gets a
    ``fail`` check naming the problem, as at ingest.
    """
    from sqlalchemy import select

    from ftdb.models import CheckResult as CheckRow
    from ftdb.models import Maneuver, Record

    fixed = {str(k): float(v) for k, v in (fixed or {}).items()}
    free = None if free is None else tuple(free)
    check_names(free, fixed)
    settings = coerce_settings(settings)
    if whole_record and maneuver_ids:
        raise CompatibilityError("give maneuvers or the whole record, not both")
    if priors is not None:
        priors = str(priors).strip().lower()
        if priors not in PRIORS:
            raise CompatibilityError(f"priors {priors!r}: expected one of {', '.join(PRIORS)}")
        if whole_record and priors == "whole":
            raise CompatibilityError("priors from the whole record are for maneuvers: not --whole")
    if (whole_record or priors == "whole") and not window_s > 0:
        raise CompatibilityError("window_s must be positive")
    notes: list[str] = []
    strict = free is not None or bool(fixed) or bool(settings)
    # the checks' signal files are gc-protected until their rows are committed
    with catalog.store_lease(f"compatibility record {record_id}"), catalog.session() as s:
        rec = s.get(Record, int(record_id))
        if rec is None:
            raise CompatibilityError(f"no record {record_id}")
        if whole_record:
            targets = [_Target(None, 0.0, float(rec.duration))]
        else:
            q = select(Maneuver).where(Maneuver.record_id == rec.id)
            if maneuver_ids:
                q = select(Maneuver).where(Maneuver.id.in_([int(i) for i in maneuver_ids]))
            rows = {m.id: m for m in s.scalars(q.order_by(Maneuver.t_start, Maneuver.id))}
            for mid in maneuver_ids or ():
                m = rows.get(int(mid))
                if m is None:
                    raise CompatibilityError(f"no maneuver {mid}")
                if m.record_id != rec.id:
                    raise CompatibilityError(
                        f"maneuver {mid} belongs to record {m.record_id}, not record {rec.id}"
                    )
            if not rows:
                raise CompatibilityError(
                    f"record {rec.id} has no maneuvers: check the whole record instead"
                )
            targets = [_target(m) for m in rows.values()]
        prof = resolve_profile(rec, profile, notes)
        calm = bool(((rec.meta or {}).get("values") or {}).get("calm_air", False))
        config = config_from_profile(
            prof, free=free, fixed=fixed, settings=settings, notes=notes, calm_air=calm
        )
        # priors from the whole record: asked for, or the profile's (not for --whole itself)
        with_priors = (priors or config.priors) == "whole" and not whole_record
        ctx = record_context(catalog, s, rec, prof)
        request = {
            "run": "request",
            "free": list(free) if free is not None else None,
            "fixed": dict(fixed),
            "settings": dict(settings),
            "whole_record": bool(whole_record),
            "window_s": float(window_s) if whole_record else None,
            "profile": prof.label if prof is not None else None,
        }
        if with_priors:
            request["priors"] = "whole"
        added: list[CheckRow] = []

        def add(c: CheckResult, maneuver_id: int | None) -> None:
            row = CheckRow(record_id=rec.id, maneuver_id=maneuver_id, name=c.name,
                           channel=c.channel, verdict=c.verdict, figures=dict(c.figures),
                           message=c.message)  # fmt: skip
            s.add(row)
            added.append(row)

        written = _track_written(catalog, s)
        prior_se: dict[str, float] | None = None
        extra = request
        if with_priors:
            config, prior_se, extra = _record_priors_run(
                catalog=catalog, session=s, read_window=ctx.read_window, add=add,
                added=added, written=written, config=config, duration=float(rec.duration),
                window_s=float(window_s), strict=strict, request=request, notes=notes,
            )  # fmt: skip
        _run_checks(
            catalog=catalog,
            read_window=ctx.read_window,
            add_check=add,
            written=written,
            config=config,
            targets=targets,
            window_s=float(window_s) if whole_record else None,
            strict=strict,
            extra=extra,
            prior_std_errors=prior_se,
        )
        s.flush()
        checks = tuple(
            {
                "id": c.id,
                "maneuver_id": c.maneuver_id,
                "verdict": c.verdict,
                "message": c.message,
                "store_path": (c.figures or {}).get("store_path"),
                "figures": dict(c.figures or {}),
            }
            for c in added
        )
        catalog.audit(
            s,
            "record",
            rec.id,
            "compatibility",
            {**request, "checks": [c["id"] for c in checks], "notes": notes},
        )
    return CompatRun(int(record_id), checks, tuple(notes))


def _record_priors_run(
    *,
    catalog: Any,
    session: Any,
    read_window: ReadWindow,
    add: Callable[[CheckResult, int | None], None],
    added: Sequence[Any],
    written: list[str],
    config: CompatibilityConfig,
    duration: float,
    window_s: float,
    strict: bool,
    request: Mapping[str, Any],
    notes: list[str],
) -> tuple[CompatibilityConfig, dict[str, float], dict[str, Any]]:
    """The whole-record fit of ``priors="whole"`` (stored as with ``whole_record``), then the
    maneuver checks' config (record estimates over ``values``), prior standard errors and
    figures (``priors``: the record check they came from)."""
    record_extra = {**request, "whole_record": True, "window_s": window_s, "priors": None}
    # whole-record fits are output error ("auto" says so; "filter_error" would refuse)
    _run_checks(
        catalog=catalog,
        read_window=read_window,
        add_check=add,
        written=written,
        config=replace(config, method="auto"),
        targets=[_Target(None, 0.0, duration)],
        window_s=window_s,
        strict=strict,
        extra=record_extra,
    )
    session.flush()
    row = added[-1]
    values, std_errors = record_priors(row.figures or {}, config)
    if not values:
        notes.append(
            f"priors: record check {row.id} ({row.verdict}) gave no sensor estimates; "
            "maneuvers checked with nominal priors"
        )
        return config, {}, {**request, "priors": f"none (record check {row.id}: no estimates)"}
    if config.method == "filter_error":
        notes.append("priors: filter error uses the record values without their standard errors")
    cfg = replace(config, values={**dict(config.values), **values})
    extra = {**request, "priors": f"record check {row.id}", "prior_std_errors": std_errors}
    return cfg, std_errors, extra
