"""The catalog side of the joint compatibility fit: ``run_joint`` and the ingest step.

Selects maneuvers (given ones, every maneuver of some records, of a flight or of a
campaign), checks that they share the instrumentation (one aircraft, one channel profile),
reads their channels, fits them jointly (``joint.fit_joint``) with the profile's sharing
rules (``[compatibility.sharing]``) and stores one ``compatibility_joint`` check result per
sensor group and scope key (``channel`` = the group; ``figures``: the estimates with each
maneuver's share of their information, the limit checks, the maneuvers and records the
values cover, and the whole fit's summary). The analyses' corrections take these values
before any single-maneuver check (``ftdb.runs.sensor_corrections``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from ingest.quality import CheckResult

from .config import CompatibilityConfig
from .errors import CompatibilityError
from .joint import GroupVerdict, JointManeuver, JointResult, fit_joint
from .reconstruct import setup_maneuver
from .sharing import ManeuverKey, Sharing, parse_sharing
from .step import (
    COMPAT_CHANNELS,
    check_names,
    coerce_settings,
    config_from_profile,
    record_context,
    resolve_profile,
)

__all__ = ["CHECK_NAME", "JointRun", "joint_figures", "post_ingest_joint", "run_joint"]

CHECK_NAME = "compatibility_joint"


@dataclass(frozen=True)
class JointRun:
    """What ``run_joint`` stored: one dict per check (``id``, ``record_id``, ``group``,
    ``key``, ``verdict``, ``message``, ``figures``), the maneuvers and records fitted, the
    maneuvers left out (with why) and notes."""

    checks: tuple[dict[str, Any], ...]
    maneuvers: tuple[int, ...]
    records: tuple[int, ...]
    skipped: tuple[str, ...] = ()
    notes: tuple[str, ...] = field(default_factory=tuple)

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable form."""
        return {
            "checks": list(self.checks),
            "maneuvers": list(self.maneuvers),
            "records": list(self.records),
            "skipped": list(self.skipped),
            "notes": list(self.notes),
        }


def _num(x: float) -> float | None:
    return float(x) if np.isfinite(x) else None


def _mid(label: str) -> str:
    return label.removeprefix("maneuver ")


def joint_figures(res: JointResult, group: GroupVerdict, extra: Mapping[str, Any]) -> dict:
    """The stored figures of one group's result (JSON types)."""
    params = [
        {
            "name": p.name, "value": _num(p.value), "std_error": _num(p.std_error),
            "unit": p.unit, "free": p.free, "channel": p.channel, "scope": p.scope,
            "key": p.key, "reason": p.reason,
            "maneuver_id": int(_mid(p.key)) if p.scope == "maneuver" and _mid(p.key).isdigit()
            else None,
            "information": {_mid(k): round(v, 6) for k, v in p.information.items()},
        }
        for p in group.parameters
    ]  # fmt: skip
    checks = [
        {"name": c.name, "kind": c.kind, "channel": c.channel, "value": _num(c.value),
         "std_error": _num(c.std_error), "limit": _num(c.limit), "verdict": c.verdict,
         "message": c.message}
        for c in group.checks
    ]  # fmt: skip
    per_maneuver = [
        {
            "maneuver_id": m.key.maneuver_id, "record_id": m.key.record_id,
            "t_start": m.t_start, "t_end": m.t_end, "method": m.method,
            "fits": {f.name: {"rms": _num(f.rms), "tic": _num(f.tic), "n": f.n_samples}
                     for f in m.fits},
            "parameters": {p.name: [_num(p.value), _num(p.std_error)] for p in m.parameters},
        }
        for m in res.maneuvers
    ]  # fmt: skip
    return {
        "joint": True,
        "group": group.group,
        "scope": group.scope,
        "key": group.key,
        "method": res.method,
        "parameters": params,
        "checks": checks,
        "maneuvers": list(group.maneuver_ids),
        "records": list(group.record_ids),
        "consistency": [
            {"maneuver_id": _mid(lab), "chi2": round(x, 3), "dof": n, "p": p}
            for lab, x, n, p in group.consistency
        ],
        "fit": {
            "maneuvers": [m.key.maneuver_id for m in res.maneuvers],
            "records": sorted({m.key.record_id for m in res.maneuvers if m.key.record_id}),
            "converged": res.converged,
            "iterations": res.iterations,
            "warnings": list(res.warnings),
            "sharing": res.sharing.to_dict(),
            "per_maneuver": per_maneuver,
        },
        **dict(extra),
    }


def _select(s: Any, record_ids, maneuver_ids, flight, campaign) -> list[Any]:
    """Maneuver rows of the request, in record and time order."""
    from sqlalchemy import select

    from ftdb.models import Campaign, Flight, Maneuver, Record

    asked = [bool(record_ids), bool(maneuver_ids), flight is not None, campaign is not None]
    if sum(asked) != 1:
        raise CompatibilityError("give one of: records, maneuvers, a flight or a campaign")
    q = select(Maneuver).order_by(Maneuver.record_id, Maneuver.t_start, Maneuver.id)
    if maneuver_ids:
        ids = [int(i) for i in maneuver_ids]
        rows = list(s.scalars(q.where(Maneuver.id.in_(ids))))
        missing = sorted(set(ids) - {m.id for m in rows})
        if missing:
            raise CompatibilityError(f"no maneuver {missing[0]}")
        return rows
    if record_ids:
        ids = [int(i) for i in record_ids]
        for rid in ids:
            if s.get(Record, rid) is None:
                raise CompatibilityError(f"no record {rid}")
    elif flight is not None:
        text = str(flight)
        row = s.get(Flight, int(text)) if text.isdigit() else None
        row = row or s.scalars(select(Flight).where(Flight.sortie == text)).first()
        if row is None:
            raise CompatibilityError(f"no flight {text!r} (give its id or sortie)")
        ids = list(s.scalars(select(Record.id).where(Record.flight_id == row.id)))
    else:
        text = str(campaign)
        row = s.get(Campaign, int(text)) if text.isdigit() else None
        row = row or s.scalars(select(Campaign).where(Campaign.name == text)).first()
        if row is None:
            raise CompatibilityError(f"no campaign {text!r} (give its id or name)")
        fl = select(Flight.id).where(Flight.campaign_id == row.id)
        ids = list(s.scalars(select(Record.id).where(Record.flight_id.in_(fl))))
    rows = list(s.scalars(q.where(Maneuver.record_id.in_(ids))))
    if not rows:
        raise CompatibilityError("the records asked for have no maneuvers")
    return rows


def _instrumentation(s: Any, records: Sequence[Any], profile: Any, notes: list[str]) -> Any:
    """The one profile of ``records`` (refused when they differ in aircraft or profile)."""
    from ftdb.models import Flight

    aircraft = {s.get(Flight, r.flight_id).aircraft_id for r in records if r.flight_id}
    if len(aircraft) > 1:
        raise CompatibilityError(
            "the records belong to different aircraft: a joint fit needs one instrumentation"
        )
    names = {r.profile_name for r in records}
    if profile is None and len(names) > 1:
        raise CompatibilityError(
            f"records were ingested with different profiles ({', '.join(map(str, names))}): "
            "give --profile FILE if they share the instrumentation"
        )
    return resolve_profile(records[0], profile, notes)


def _sharing_of(prof: Any, overrides: Mapping[str, str] | None) -> Sharing:
    table = dict(prof.compatibility).get("sharing", {}) if prof is not None else {}
    try:
        return parse_sharing(table, **dict(overrides or {}))
    except ValueError as exc:
        where = f"profile {prof.label} [compatibility.sharing]" if prof is not None else "sharing"
        raise CompatibilityError(f"{where}: {exc}") from None


def _gather(
    reads: Mapping[int, Any], rows: Sequence[Any], config: CompatibilityConfig
) -> tuple[list[JointManeuver], list[str]]:
    """The maneuvers' samples; those the check cannot use are left out with the reason."""
    out, skipped = [], []
    for m in rows:
        t, chans = reads[m.record_id](COMPAT_CHANNELS, m.t_start, m.t_end)
        try:
            setup_maneuver(t, chans, config)
        except CompatibilityError as exc:
            skipped.append(f"maneuver {m.id} ({m.type}): {exc}")
            continue
        key = ManeuverKey(m.id, m.record_id, m.flight_id, None, f"maneuver {m.id}")
        rough = "turbulence" in (getattr(m, "quality_flags", None) or ())
        out.append(JointManeuver(t, chans, key, turbulent=rough))
    return out, skipped


def _campaigns(s: Any, items: list[JointManeuver]) -> list[JointManeuver]:
    from ftdb.models import Flight

    cache: dict[int, int | None] = {}
    out = []
    for jm in items:
        fid = jm.key.flight_id
        if fid is not None and fid not in cache:
            f = s.get(Flight, fid)
            cache[fid] = f.campaign_id if f is not None else None
        key = replace(jm.key, campaign_id=cache.get(fid) if fid is not None else None)
        out.append(replace(jm, key=key))
    return out


def _turbulence(
    config: CompatibilityConfig,
    items: Sequence[JointManeuver],
    settings: Mapping[str, Any],
    notes: list[str],
) -> CompatibilityConfig:
    """The config for maneuvers flagged turbulent: filter error for them (``auto``, after
    output error), or, with ``method=output_error``, coloured-residual standard errors."""
    rough = [jm.key.maneuver_id for jm in items if jm.turbulent]
    if not rough:
        return config
    if config.method == "output_error":
        notes.append("output error: turbulence flagged on some maneuvers, gusts taken as noise")
        if "colored_residuals" not in settings:
            notes.append("standard errors corrected for coloured residuals (turbulence)")
            return replace(config, colored_residuals=True)
        return config
    if config.method == "auto":
        notes.append(f"filter error (after output error) for the {len(rough)} maneuvers "
                     "flagged turbulent")  # fmt: skip
    return config


def _store(
    res: JointResult, add: Any, extra: Mapping[str, Any], fallback_record: int
) -> list[tuple[GroupVerdict, dict[str, Any]]]:
    out = []
    for g in res.groups:
        figures = joint_figures(res, g, extra)
        rid = g.record_ids[0] if g.record_ids else fallback_record
        n = len(g.maneuver_ids)
        msg = f"joint compatibility {g.verdict}: {g.group} ({g.key}, {n} maneuvers)"
        add(CheckResult(CHECK_NAME, g.verdict, figures, msg, channel=g.group), rid)
        out.append((g, figures))
    return out


def run_joint(
    catalog: Any,
    *,
    record_ids: Sequence[int] = (),
    maneuver_ids: Sequence[int] = (),
    flight: str | int | None = None,
    campaign: str | int | None = None,
    free: Sequence[str] | None = None,
    fixed: Mapping[str, float] | None = None,
    settings: Mapping[str, Any] | None = None,
    profile: str | Path | Any | None = None,
    sharing: Mapping[str, str] | None = None,
) -> JointRun:
    """Fit the selected maneuvers jointly and store one result per sensor group and key.

    Selection: exactly one of ``record_ids`` (every maneuver of them), ``maneuver_ids``,
    ``flight`` (id or sortie) or ``campaign`` (id or name). ``free``, ``fixed``, ``settings``
    and ``profile`` as for ``run_on_record``; ``sharing``: scopes over the profile's
    ``[compatibility.sharing]`` (keys ``default``, ``wind`` and sensor-group names). The
    records' sidecar ``calm_air`` fixes the wind at zero when every record has it. Bad
    requests raise ``CompatibilityError`` (one line) and store nothing; maneuvers the check
    cannot use (no forward flight, missing channels) are left out and named in ``skipped``.
    """
    from ftdb.models import CheckResult as CheckRow
    from ftdb.models import Record

    fixed = {str(k): float(v) for k, v in (fixed or {}).items()}
    check_names(free, fixed)
    settings = coerce_settings(settings)
    notes: list[str] = []
    with catalog.session() as s:
        rows = _select(s, record_ids, maneuver_ids, flight, campaign)
        records = [s.get(Record, rid) for rid in dict.fromkeys(m.record_id for m in rows)]
        prof = _instrumentation(s, records, profile, notes)
        calm = [bool(((r.meta or {}).get("values") or {}).get("calm_air")) for r in records]
        if any(calm) and not all(calm):
            notes.append("calm_air on some records only: the wind is estimated on all")
        config = config_from_profile(prof, free=free, fixed=fixed, settings=settings,
                                     notes=notes, calm_air=all(calm))  # fmt: skip
        shares = _sharing_of(prof, sharing)
        reads = {r.id: record_context(catalog, s, r, prof).read_window for r in records}
        items, skipped = _gather(reads, rows, config)
        if not items:
            raise CompatibilityError(
                "no maneuver the check can use: " + "; ".join(skipped[:3]) if skipped else ""
            )
        items = _campaigns(s, items)
        config = _turbulence(config, items, settings, notes)
        res = fit_joint(items, config=config, sharing=shares)
        request = {
            "run": "request",
            "free": list(free) if free is not None else None,
            "fixed": dict(fixed),
            "settings": dict(settings),
            "profile": prof.label if prof is not None else None,
            "skipped": skipped,
            "notes": notes,
        }
        added: list[Any] = []

        def add(c: CheckResult, record_id: int) -> None:
            from ingest.post_steps import json_safe

            row = CheckRow(record_id=record_id, maneuver_id=None, name=c.name, channel=c.channel,
                           verdict=c.verdict, figures=json_safe(dict(c.figures)),
                           message=c.message)  # fmt: skip
            s.add(row)
            added.append(row)

        stored = _store(res, add, request, records[0].id)
        s.flush()
        checks = tuple(
            {"id": row.id, "record_id": row.record_id, "group": g.group, "key": g.key,
             "verdict": row.verdict, "message": row.message, "figures": dict(row.figures)}
            for row, (g, _) in zip(added, stored, strict=True)
        )  # fmt: skip
        for r in records:
            catalog.audit(s, "record", r.id, CHECK_NAME,
                          {**request, "checks": [c["id"] for c in checks]})  # fmt: skip
    return JointRun(
        checks,
        tuple(int(jm.key.maneuver_id) for jm in items),
        tuple(r.id for r in records),
        tuple(skipped),
        tuple(notes),
    )


def post_ingest_joint(ctx: Any) -> None:
    """At ingest (``compat`` on and ``[compatibility] joint = true`` in the profile): the
    record's maneuvers fitted jointly, inside the record's transaction."""
    comp = dict(ctx.profile.compatibility) if ctx.profile is not None else {}
    if not ctx.options.compat or not comp.get("joint"):
        return
    rows = list(ctx.maneuvers)
    if not rows:
        return
    calm = bool(ctx.sidecar is not None and ctx.sidecar.calm_air)
    config = config_from_profile(ctx.profile, notes=ctx.notes, calm_air=calm)
    try:
        shares = _sharing_of(ctx.profile, None)
        items, skipped = _gather({ctx.record.id: ctx.read_window}, rows, config)
        if not items:
            raise CompatibilityError("no maneuver the check can use")
        config = _turbulence(config, items, {}, ctx.notes)
        res = fit_joint(items, config=config, sharing=shares)
    except CompatibilityError as exc:
        msg = f"joint compatibility could not run: {str(exc)[:300]}"
        figures = {"error": str(exc)[:500], "joint": True}
        ctx.add_check(CheckResult(CHECK_NAME, "fail", figures, msg))
        return
    _store(res, lambda c, _rid: ctx.add_check(c), {"run": "ingest", "skipped": skipped},
           ctx.record.id)  # fmt: skip
