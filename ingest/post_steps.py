"""Post-ingest steps: what runs inside the record's DB transaction after its files,
channels and checks are added (sidecar maneuvers, segmentation, compatibility), and the
registry ``POST_INGEST_STEPS`` that plugs more in."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ingest.quality import CheckResult

if TYPE_CHECKING:
    from ingest.options import IngestOptions
    from ingest.profiles import Profile
    from ingest.sidecar import Sidecar


def json_safe(obj: Any) -> Any:
    """``obj`` with only JSON types (NaN and infinities as None, unknown objects as str)."""
    if isinstance(obj, dict):
        return {str(k): json_safe(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [json_safe(v) for v in obj]
    if isinstance(obj, float | np.floating):
        f = float(obj)
        return f if math.isfinite(f) else None
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, str | int | bool) or obj is None:
        return obj
    return str(obj)


@dataclass
class IngestContext:
    """What a post-ingest step sees, inside the record's DB transaction.

    ``session``: the open SQLAlchemy session (add rows; do not commit). ``record``: the new
    Record row (flushed, has an id). ``files``: group name -> RecordFile row. ``channels``:
    stored name -> group name. ``maneuvers``: Maneuver rows added so far by earlier steps.
    ``checks``: append CheckResult rows' data here via :meth:`add_check`.
    """

    catalog: Any
    session: Any
    path: Path
    record: Any
    flight: Any
    aircraft: Any
    configuration: Any
    profile: Profile | None
    sidecar: Sidecar | None
    options: IngestOptions
    files: dict[str, Any]
    channels: dict[str, str]
    maneuvers: list[Any] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    extra_checks: list[CheckResult] = field(default_factory=list)

    def add_check(self, result: CheckResult, maneuver_id: int | None = None) -> None:
        """Store a check result on this record (optionally on one maneuver)."""
        from ftdb.models import CheckResult as CheckRow

        self.session.add(
            CheckRow(
                record_id=self.record.id,
                maneuver_id=maneuver_id,
                name=result.name,
                channel=result.channel,
                verdict=result.verdict,
                figures=json_safe(dict(result.figures)),
                message=result.message,
            )
        )
        self.extra_checks.append(result)

    def read_window(
        self, names: Sequence[str], t0: float, t1: float
    ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Channels over [t0, t1] s on the time base of the fastest group holding one of them.

        Other groups are linearly interpolated onto it (NaN outside their span). Returns
        ``(t [s], {name: values})``; absent names are left out.
        """
        from ftdb.store import column_numpy

        store = self.catalog.store
        by_group: dict[str, list[str]] = {}
        for n in names:
            g = self.channels.get(n)
            if g is not None:
                by_group.setdefault(g, []).append(n)
        if not by_group:
            return np.empty(0), {}
        tables = {
            g: store.read(self.files[g].path, cols, int(t0 * 1e9), int(t1 * 1e9))
            for g, cols in by_group.items()
        }
        host = max(tables, key=lambda g: (self.files[g].sample_rate or 0.0, tables[g].num_rows))
        t_host = column_numpy(tables[host], "time")
        out: dict[str, np.ndarray] = {}
        for g, table in tables.items():
            tg = column_numpy(table, "time")
            for n in by_group[g]:
                v = column_numpy(table, n).astype(np.float64, copy=False)
                if g == host:
                    out[n] = v
                else:
                    ok = np.isfinite(v)
                    out[n] = (
                        np.interp(t_host, tg[ok], v[ok], left=np.nan, right=np.nan)
                        if ok.sum() >= 2
                        else np.full(t_host.shape, np.nan)
                    )
        return t_host * 1e-9, out


PostIngestStep = Callable[[IngestContext], None]


def _sidecar_maneuvers(ctx: IngestContext) -> None:
    """Maneuvers listed in the sidecar become Maneuver rows (source ``sidecar``)."""
    if ctx.sidecar is None or not ctx.sidecar.maneuvers:
        return
    from ftdb.models import Maneuver
    from ftdb.vocab import AXES, INPUT_TYPES, MANEUVER_TYPES
    from ingest.options import IngestError

    end = float(ctx.record.duration or 0.0)
    for i, m in enumerate(ctx.sidecar.maneuvers):
        where = f"{ctx.sidecar.path}: maneuvers[{i}]"
        if end > 0 and float(m["t_start"]) >= end:
            raise IngestError(
                ctx.path, f"{where}: t_start {m['t_start']} s is after the record's end ({end:g} s)"
            )
        if end > 0 and float(m["t_end"]) > end + 1e-6:
            ctx.notes.append(f"{where}: t_end {m['t_end']} s is after the record's end ({end:g} s)")
        mtype = str(m.get("type", "other"))
        if mtype not in MANEUVER_TYPES:
            ctx.notes.append(f"sidecar maneuver {i}: type {mtype!r} unknown, stored as 'other'")
            mtype = "other"
        itype = str(m.get("input_type", "none"))
        axis = str(m.get("axis", "none"))
        row = Maneuver(
            record_id=ctx.record.id,
            flight_id=ctx.flight.id if ctx.flight is not None else None,
            aircraft_id=ctx.aircraft.id if ctx.aircraft is not None else None,
            t_start=float(m["t_start"]),
            t_end=float(m["t_end"]),
            type=mtype,
            input_type=itype if itype in INPUT_TYPES else "none",
            axis=axis if axis in AXES else "none",
            configuration_id=ctx.configuration.id if ctx.configuration is not None else None,
            source="sidecar",
            name=str(m.get("name", "")),
        )
        ctx.session.add(row)
        ctx.maneuvers.append(row)
    ctx.session.flush()


def _compatibility(ctx: IngestContext) -> None:
    """Data compatibility per maneuver (ingest.compatibility.step), when ``compat`` is on."""
    from ingest.compatibility.step import post_ingest_step

    post_ingest_step(ctx)


def _segmentation(ctx: IngestContext) -> None:
    """Maneuver detection (ingest.segmentation.step), after the sidecar maneuvers."""
    from ingest.segmentation.step import post_ingest_step

    post_ingest_step(ctx)


POST_INGEST_STEPS: list[tuple[str, PostIngestStep]] = [
    ("sidecar_maneuvers", _sidecar_maneuvers),
    ("segment", _segmentation),
    ("compatibility", _compatibility),
]


def register_post_ingest_step(
    name: str, step: PostIngestStep, *, before: str | None = None
) -> None:
    """Add (or replace) a named post-ingest step, at the end or before step ``before``."""
    global POST_INGEST_STEPS
    steps = [(n, s) for n, s in POST_INGEST_STEPS if n != name]
    idx = next((i for i, (n, _) in enumerate(steps) if n == before), len(steps))
    steps.insert(idx, (name, step))
    POST_INGEST_STEPS[:] = steps
