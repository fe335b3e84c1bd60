"""Estimates and runs across the catalog as pandas DataFrames, with their flight conditions.

``estimates_frame`` answers "how does Cma vary with Mach over every run of this aircraft":
one row per estimate, with the run (id, kind, method, model, status), the maneuvers it used
and their flight condition. ``runs_frame`` is ``ftdb.runs.list_runs`` as a DataFrame.
Units are SI (altitude m, alpha rad, qbar Pa, vtas m/s); the estimate's unit is in ``unit``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd
from sqlalchemy import select

from ftdb.catalog import Catalog
from ftdb.models import AnalysisRun, Configuration, Estimate, Maneuver, RunInput
from ftdb.models.aircraft import Aircraft

__all__ = ["ESTIMATE_COLUMNS", "estimates_frame", "runs_frame"]

#: Columns of :func:`estimates_frame`, in order.
ESTIMATE_COLUMNS = (
    "run_id", "kind", "method", "model", "status", "aircraft", "configuration", "maneuvers",
    "parameter", "estimate", "std_error", "unit", "mach", "altitude", "alpha", "qbar", "vtas",
    "mach_lo", "mach_hi", "estimate_id",
)  # fmt: skip
# Flight-condition columns: maneuver attribute -> column.
_CONDITION = {"mach": "mach", "altitude": "altitude", "alpha_trim": "alpha", "qbar": "qbar",
              "vtas": "vtas"}  # fmt: skip


def _names(s: Any, entity: Any, ids: set[int]) -> dict[int, str]:
    if not ids:
        return {}
    return dict(s.execute(select(entity.id, entity.name).where(entity.id.in_(ids))).tuples().all())


def estimates_frame(
    catalog: Catalog,
    *,
    aircraft: str | int | None = None,
    model: str | None = None,
    parameter: str | list[str] | None = None,
    kind: str | None = None,
    status: str | list[str] | None = ("done", "warn"),
) -> pd.DataFrame:
    """One row per estimate of the runs that match, with the flight condition it was made at.

    ``aircraft`` name or id (an unknown one is a RequestError listing the names); ``model``
    (e.g. ``short_period``), ``parameter`` (one name or a list), ``kind`` (``derivatives``,
    ``polar``) and ``status`` (default done and warn; None for every status) filter the runs.
    Columns are :data:`ESTIMATE_COLUMNS`: ``maneuvers`` the run's input maneuver ids (a
    tuple); ``mach``, ``altitude`` [m], ``alpha`` (trim) [rad], ``qbar`` [Pa], ``vtas`` [m/s]
    the condition of the estimate's own maneuver when it has one, else the mean over the run's
    maneuvers (NaN where the maneuvers lack it); ``configuration`` the configuration name
    (names joined with ``+`` when the maneuvers differ); ``mach_lo``/``mach_hi`` the Mach band
    of a polar estimate (NaN otherwise); ``estimate_id`` the estimate's row id. Rows are
    ordered by parameter, then run id.
    """
    with catalog.session() as s:
        q = select(Estimate, AnalysisRun).join(AnalysisRun, AnalysisRun.id == Estimate.run_id)
        if model is not None:
            q = q.where(AnalysisRun.model == model)
        if kind is not None:
            q = q.where(AnalysisRun.kind == kind)
        if status is not None:
            q = q.where(AnalysisRun.status.in_([status] if isinstance(status, str) else status))
        if parameter is not None:
            names = [parameter] if isinstance(parameter, str) else list(parameter)
            q = q.where(Estimate.parameter.in_(names))
        ac_id = catalog.aircraft(s, aircraft).id if aircraft is not None else None
        pairs = s.execute(q.order_by(Estimate.parameter, AnalysisRun.id, Estimate.id)).all()
        run_ids = {run.id for _, run in pairs}
        inputs: dict[int, list[int]] = {}
        if run_ids:
            rows = s.execute(
                select(RunInput.run_id, RunInput.maneuver_id)
                .where(RunInput.run_id.in_(run_ids), RunInput.maneuver_id.is_not(None))
                .order_by(RunInput.id)
            ).tuples()
            for rid, mid in rows:
                inputs.setdefault(rid, []).append(int(mid))
        man_ids = {m for ms in inputs.values() for m in ms}
        man_ids |= {e.maneuver_id for e, _ in pairs if e.maneuver_id is not None}
        mans = {m.id: m for m in s.scalars(select(Maneuver).where(Maneuver.id.in_(man_ids)))}
        configs = _names(s, Configuration, {m.configuration_id for m in mans.values()} - {None})
        ac_ids = {m.aircraft_id for m in mans.values()} | {r.aircraft_id for _, r in pairs}
        aircraft_names = _names(s, Aircraft, ac_ids - {None})
        out = []
        for est, run in pairs:
            used = [mans[m] for m in inputs.get(run.id, []) if m in mans]
            own = [mans[est.maneuver_id]] if est.maneuver_id in mans else used
            run_ac = {run.aircraft_id} if run.aircraft_id is not None else set()
            acs = run_ac | {m.aircraft_id for m in used if m.aircraft_id is not None}
            if ac_id is not None and ac_id not in acs:
                continue
            cfg = sorted({configs[c] for m in own if (c := m.configuration_id) in configs})
            extra = est.extra or {}
            row = {
                "run_id": run.id, "kind": run.kind, "method": run.method, "model": run.model,
                "status": run.status,
                "aircraft": "+".join(sorted(aircraft_names[a] for a in acs if a in aircraft_names)),
                "configuration": "+".join(cfg) or None,
                "maneuvers": tuple(m.id for m in used),
                "parameter": est.parameter, "estimate": est.value, "std_error": est.std_error,
                "unit": est.unit,
                "mach_lo": extra.get("mach_lo", np.nan), "mach_hi": extra.get("mach_hi", np.nan),
                "estimate_id": est.id,
            }  # fmt: skip
            for attr, col in _CONDITION.items():
                vals = [getattr(m, attr) for m in own if getattr(m, attr) is not None]
                row[col] = float(np.mean(vals)) if vals else np.nan
            out.append(row)
    frame = pd.DataFrame(out, columns=list(ESTIMATE_COLUMNS))
    for col in ("estimate", "std_error", *_CONDITION.values(), "mach_lo", "mach_hi"):
        frame[col] = frame[col].astype(float)
    return frame


def runs_frame(
    catalog: Catalog, *, kind: str | None = None, status: str | None = None, limit: int = 200
) -> pd.DataFrame:
    """``ftdb.runs.list_runs`` as a DataFrame indexed by run id (newest first)."""
    from ftdb.runs import list_runs

    rows = list_runs(catalog, kind=kind, status=status, limit=limit)
    frame = pd.DataFrame(rows)
    return frame.set_index("id") if not frame.empty else frame
