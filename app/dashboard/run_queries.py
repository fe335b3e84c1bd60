"""Catalog queries of the dashboard about analysis runs: runs, a run's detail and stored time
histories, estimates across runs, drag polars (Catalog in, DataFrames and dicts out, SI)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd
from sqlalchemy import func, select

from ftdb.catalog import Catalog, CatalogError
from ftdb.models import (
    Aircraft,
    AnalysisRun,
    Configuration,
    DragPolar,
    Estimate,
    Maneuver,
    RunInput,
)
from ftdb.reviews import list_reviews, review_status

REVIEW_COLUMNS = ["id", "verdict", "applies_to", "comment", "reviewer", "created_at"]


# -- analysis runs and estimates --------------------------------------------------------------
def runs(cat: Catalog, *, kind: str | None = None, limit: int | None = 5000) -> pd.DataFrame:
    """Analysis runs with aircraft, estimate count and review status (ftdb.reviews)."""
    n_est = select(Estimate.run_id, func.count().label("n")).group_by(Estimate.run_id).subquery()
    q = (
        select(
            AnalysisRun.id,
            AnalysisRun.kind,
            AnalysisRun.method,
            AnalysisRun.model,
            Aircraft.name.label("aircraft"),
            AnalysisRun.status,
            func.coalesce(n_est.c.n, 0).label("estimates"),
            AnalysisRun.started_at,
            AnalysisRun.created_by,
        )
        .outerjoin(Aircraft, Aircraft.id == AnalysisRun.aircraft_id)
        .outerjoin(n_est, n_est.c.run_id == AnalysisRun.id)
        .order_by(AnalysisRun.id.desc())
    )
    if kind:
        q = q.where(AnalysisRun.kind == kind)
    if limit:
        q = q.limit(limit)
    df = _frame(cat, q)
    with cat.session() as s:
        verdict = review_status(s, df["id"].tolist() if len(df) else [])
    df["review"] = [verdict.get(i, "") for i in df["id"]] if len(df) else []
    return df


def maneuver_runs(cat: Catalog, maneuver_id: int) -> pd.DataFrame:
    """The analysis runs that used one maneuver, with their review status, newest first."""
    q = (
        select(AnalysisRun.id, AnalysisRun.kind, AnalysisRun.method, AnalysisRun.model,
               AnalysisRun.status, AnalysisRun.started_at)
        .join(RunInput, RunInput.run_id == AnalysisRun.id)
        .where(RunInput.maneuver_id == maneuver_id)
        .order_by(AnalysisRun.id.desc())
    )  # fmt: skip
    df = _frame(cat, q)
    with cat.session() as s:
        verdict = review_status(s, df["id"].tolist() if len(df) else [])
    df["review"] = [verdict.get(int(i), "") for i in df["id"]] if len(df) else []
    return df


def run_kinds(cat: Catalog) -> list[str]:
    with cat.session() as s:
        return list(s.scalars(select(AnalysisRun.kind).distinct().order_by(AnalysisRun.kind)))


def run_detail(cat: Catalog, run_id: int) -> dict[str, Any]:
    """One run: its fields, estimates (value, Cramér–Rao bound), inputs, result and reviews."""
    with cat.session() as s:
        run = s.get(AnalysisRun, run_id)
        if run is None:
            raise CatalogError(f"no analysis run {run_id}")
        ac = s.get(Aircraft, run.aircraft_id) if run.aircraft_id else None
        base_cols = ["id", "parameter", "value", "std_error", "relative_pct", "unit",
                     "maneuver_id"]  # fmt: skip
        est = pd.DataFrame(
            [
                {
                    "id": e.id,
                    "parameter": e.parameter,
                    "value": e.value,
                    "std_error": e.std_error,
                    "relative_pct": (
                        100.0 * abs(e.std_error / e.value)
                        if e.std_error is not None and e.value
                        else None
                    ),
                    "unit": e.unit,
                    "maneuver_id": e.maneuver_id,
                    # Scalar extras (e.g. the Mach band of a polar estimate) as columns.
                    **{
                        k: v
                        for k, v in (e.extra or {}).items()
                        if k not in base_cols and (v is None or isinstance(v, int | float | str))
                    },
                }
                for e in run.estimates
            ]
        )
        if est.empty:
            est = pd.DataFrame(columns=base_cols)
        return {
            "id": run.id,
            "kind": run.kind,
            "method": run.method,
            "model": run.model,
            "aircraft": ac.name if ac else None,
            "aircraft_id": run.aircraft_id,
            "status": run.status,
            "error": run.error,
            "parameters": dict(run.parameters or {}),
            "code_version": run.code_version,
            "started_at": run.started_at,
            "duration_s": run.duration_s,
            "created_by": run.created_by,
            "result": dict(run.result or {}),
            "store_path": run.store_path,
            "estimates": est,
            "inputs": [i.maneuver_id for i in run.inputs if i.maneuver_id is not None],
            "review": review_status(s, [run.id]).get(run.id, ""),
            "reviews": pd.DataFrame(list_reviews(s, run.id), columns=REVIEW_COLUMNS),
        }


def run_series(cat: Catalog, store_path: str | None) -> pd.DataFrame | None:
    """The time histories a run stored (measured, model, residual columns), or None."""
    if not store_path:
        return None
    if not cat.store.exists(store_path):
        raise CatalogError(f"store file {store_path} of this run is missing")
    return cat.store.read_frame(store_path)


RUN_SERIES_KEYS = ("maneuver_id", "validation")


def split_run_series(frame: pd.DataFrame) -> dict[str, pd.DataFrame]:
    """A stored run frame per maneuver: ``{"maneuver 3": frame, "maneuver 7 (validation)":
    ...}`` when it has a ``maneuver_id`` column (the derivatives job's layout), else
    ``{"all": frame}``; the key columns (``maneuver_id``, ``validation``) are dropped."""
    if "maneuver_id" not in frame.columns:
        return {"all": frame}
    out: dict[str, pd.DataFrame] = {}
    for mid, g in frame.groupby("maneuver_id", sort=False):
        held = "validation" in g.columns and bool(g["validation"].max() > 0)
        label = f"maneuver {int(mid)}" + (" (validation)" if held else "")
        out[label] = g.drop(columns=[c for c in RUN_SERIES_KEYS if c in g.columns])
    return out


def pair_series(columns: Sequence[str]) -> list[dict[str, str | None]]:
    """Group stored run columns into outputs: measured, model and residual column names.

    Recognised names: ``X`` or ``X_measured`` / ``X_meas`` (measured), ``X_model`` / ``X_pred``
    (model output; ``X_reconstructed`` for compatibility checks), ``X_residual`` / ``X_res``.
    """
    cols = set(columns)
    suffix = {
        "_measured": "measured",
        "_meas": "measured",
        "_model": "model",
        "_pred": "model",
        "_reconstructed": "model",
        "_residual": "residual",
        "_res": "residual",
    }
    groups: dict[str, dict[str, str | None]] = {}
    for c in columns:
        for suf, role in suffix.items():
            if c.endswith(suf):
                base = c[: -len(suf)]
                groups.setdefault(base, {"output": base})[role] = c
                break
    for base, g in groups.items():
        if "measured" not in g and base in cols:
            g["measured"] = base
    return [
        {
            "output": g["output"],
            "measured": g.get("measured"),
            "model": g.get("model"),
            "residual": g.get("residual"),
        }
        for g in groups.values()
        if g.get("model") or g.get("residual")
    ]


def series_pairs(frame: pd.DataFrame) -> tuple[np.ndarray, list[dict[str, Any]]]:
    """Time [s] and, per output, the measured / model / residual arrays of a stored frame
    (residual = measured - model when not stored)."""
    t = frame.index.to_numpy(dtype=float)
    out = []
    for g in pair_series(list(frame.columns)):
        meas = frame[g["measured"]].to_numpy(dtype=float) if g["measured"] else None
        model = frame[g["model"]].to_numpy(dtype=float) if g["model"] else None
        if g["residual"]:
            res = frame[g["residual"]].to_numpy(dtype=float)
        else:
            res = meas - model if meas is not None and model is not None else None
        out.append({"output": g["output"], "measured": meas, "model": model, "residual": res})
    return t, out


def parameters(cat: Catalog, kind: str | None = "derivatives") -> list[str]:
    """Parameter names estimated by runs (of one kind)."""
    q = select(Estimate.parameter).distinct().order_by(Estimate.parameter)
    if kind:
        q = q.join(AnalysisRun, AnalysisRun.id == Estimate.run_id).where(AnalysisRun.kind == kind)
    with cat.session() as s:
        return list(s.scalars(q))


def estimates_across(
    cat: Catalog, parameter: str, *, kind: str | None = "derivatives", aircraft: str | None = None
) -> pd.DataFrame:
    """Every estimate of ``parameter`` with the flight condition and configuration it came from.

    The condition is the estimate's maneuver, or the first input maneuver of its run.
    Columns: estimate_id, run_id, value, std_error, maneuver_id, mach, altitude [m],
    alpha_trim [rad], configuration, aircraft, aircraft_id, review (latest run verdict).
    """
    first_input = (
        select(RunInput.run_id, func.min(RunInput.maneuver_id).label("mid"))
        .group_by(RunInput.run_id)
        .subquery()
    )
    mid = func.coalesce(Estimate.maneuver_id, first_input.c.mid)
    q = (
        select(
            Estimate.id.label("estimate_id"),
            Estimate.run_id,
            Estimate.value,
            Estimate.std_error,
            Estimate.unit,
            mid.label("maneuver_id"),
            AnalysisRun.aircraft_id,
            Aircraft.name.label("aircraft"),
        )
        .join(AnalysisRun, AnalysisRun.id == Estimate.run_id)
        .outerjoin(first_input, first_input.c.run_id == Estimate.run_id)
        .outerjoin(Aircraft, Aircraft.id == AnalysisRun.aircraft_id)
        .where(Estimate.parameter == parameter)
        .order_by(Estimate.id)
    )
    if kind:
        q = q.where(AnalysisRun.kind == kind)
    if aircraft:
        q = q.where(Aircraft.name == aircraft)
    df = _frame(cat, q)
    cols = ["mach", "altitude", "alpha_trim", "configuration"]
    if df.empty:
        for c in cols + ["review"]:
            df[c] = []
        return df
    mids = [int(m) for m in df["maneuver_id"].dropna().unique()]
    cond_q = (
        select(
            Maneuver.id,
            Maneuver.mach,
            Maneuver.altitude,
            Maneuver.alpha_trim,
            Configuration.name.label("configuration"),
        )
        .outerjoin(Configuration, Configuration.id == Maneuver.configuration_id)
        .where(Maneuver.id.in_(mids))
    )
    cond = _frame(cat, cond_q).rename(columns={"id": "maneuver_id"})
    df = df.merge(cond, on="maneuver_id", how="left")
    df["configuration"] = df["configuration"].fillna("unknown")
    with cat.session() as s:
        verdict = review_status(s, df["run_id"].unique().tolist())
    df["review"] = [verdict.get(int(r), "") for r in df["run_id"]]
    return df


def predicted_curve(
    cat: Catalog, aircraft_id: int | None, parameter: str, x_name: str
) -> dict[str, Any] | None:
    """The predicted (wind-tunnel / CFD) value of a derivative from Aircraft.predicted.

    A number gives a constant; a table ``{x_name: [...], "value": [...]}`` (or
    ``{x_name: [...], parameter: [...]}``) gives a curve. None when not predicted.
    """
    if aircraft_id is None:
        return None
    with cat.session() as s:
        ac = s.get(Aircraft, aircraft_id)
        pred = dict(ac.predicted or {}) if ac else {}
    value = pred.get(parameter)
    if isinstance(value, int | float) and not isinstance(value, bool):
        return {"constant": float(value)}
    if isinstance(value, dict) and x_name in value:
        ys = value.get("value", value.get(parameter))
        if ys is not None:
            return {"x": [float(v) for v in value[x_name]], "y": [float(v) for v in ys]}
    return None


def faired_curve(
    x: np.ndarray, y: np.ndarray, se: np.ndarray | None = None, *, degree: int = 2, n: int = 50
) -> tuple[np.ndarray, np.ndarray] | None:
    """A weighted least-squares polynomial fairing y(x) (weights 1/se) for display, or None
    when there are too few distinct points."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    ok = np.isfinite(x) & np.isfinite(y)
    w = None
    if se is not None:
        se = np.asarray(se, dtype=float)
        ok &= np.isfinite(se) & (se > 0)
    x, y = x[ok], y[ok]
    deg = min(degree, np.unique(x).size - 1)
    if deg < 1:
        return None
    if se is not None:
        w = 1.0 / se[ok]
    coef = np.polyfit(x, y, deg, w=w)
    xs = np.linspace(x.min(), x.max(), n)
    return xs, np.polyval(coef, xs)


# -- drag polars ------------------------------------------------------------------------------
def polars(cat: Catalog) -> pd.DataFrame:
    """Drag polars with their run, aircraft and figures (CD0, k, e, (L/D)max)."""
    q = (
        select(
            DragPolar.id,
            DragPolar.run_id,
            AnalysisRun.method,
            Aircraft.name.label("aircraft"),
            DragPolar.mach_low,
            DragPolar.mach_high,
            DragPolar.mach_mean,
            DragPolar.cd0,
            DragPolar.cd0_se,
            DragPolar.k,
            DragPolar.k_se,
            DragPolar.oswald_e,
            DragPolar.ld_max,
            DragPolar.cl_ld_max,
            DragPolar.n_points,
            DragPolar.points_path,
            DragPolar.details,
        )
        .join(AnalysisRun, AnalysisRun.id == DragPolar.run_id)
        .outerjoin(Aircraft, Aircraft.id == AnalysisRun.aircraft_id)
        .order_by(DragPolar.run_id, DragPolar.id)
    )
    df = _frame(cat, q)
    # The polar job writes one row per fitted band in band order: the points file's ``band``.
    df["band"] = df.groupby("run_id").cumcount() if len(df) else []
    return df


def polar_points(
    cat: Catalog,
    points_path: str | None,
    *,
    band: int | None = None,
    mach_range: tuple[float, float] | None = None,
) -> pd.DataFrame | None:
    """The CL–CD points of one polar band (columns CL, CD and, when stored, mach), or None
    when the run stored none for it.

    A points file of the polar job holds every band of the run: the points used in band
    ``band`` are those with ``band == band`` and ``flags == 0``. A model-based run assigns
    no points to bands; then (as without a ``band`` column) the unflagged points inside
    ``mach_range`` are taken.
    """
    if not points_path or not cat.store.exists(points_path):
        return None
    df = cat.store.read_frame(points_path)
    df = df.rename(columns={c: c.upper() for c in df.columns if c.lower() in ("cl", "cd")})
    if "flags" in df.columns:
        df = df[df["flags"] == 0]
    in_band = df["band"] == band if band is not None and "band" in df.columns else None
    if in_band is not None and in_band.any():
        df = df[in_band]
    elif mach_range is not None and "mach" in df.columns:
        df = df[(df["mach"] >= mach_range[0]) & (df["mach"] <= mach_range[1])]
    elif in_band is not None:
        df = df[in_band]
    ok = np.isfinite(df["CL"]) & np.isfinite(df["CD"]) if {"CL", "CD"} <= set(df) else None
    return df[ok] if ok is not None and ok.any() else None


def polar_curve(
    cd0: float,
    k: float,
    cl: np.ndarray,
    *,
    cd0_se: float | None = None,
    k_se: float | None = None,
    cov_cd0_k: float = 0.0,
    z: float = 1.959963984540054,
) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
    """CD = CD0 + k CL^2 over ``cl`` with a ``z``-sigma confidence band (None without SEs).

    var(CD) = se(CD0)^2 + CL^4 se(k)^2 + 2 CL^2 cov(CD0, k).
    """
    cl = np.asarray(cl, dtype=float)
    cd = cd0 + k * cl**2
    if cd0_se is None or k_se is None or not (math.isfinite(cd0_se) and math.isfinite(k_se)):
        return cd, None, None
    var = cd0_se**2 + cl**4 * k_se**2 + 2.0 * cl**2 * (cov_cd0_k or 0.0)
    half = z * np.sqrt(np.maximum(var, 0.0))
    return cd, cd - half, cd + half


# -- helpers -----------------------------------------------------------------------------------
def _frame(cat: Catalog, q: Any) -> pd.DataFrame:
    with cat.engine.connect() as conn:
        res = conn.execute(q)
        return pd.DataFrame(res.all(), columns=list(res.keys()))
