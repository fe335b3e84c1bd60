"""Job: drag polars of catalog maneuvers, written back as an analysis run with its polars.

Reads each maneuver's time histories through ``ftdb.runs.maneuver_data`` (on the fastest
rate group's time base, split where it jumps: one ``PolarManeuver`` per segment), takes
geometry, thrust table and mass (a ``mass`` channel, else the record's sidecar mass, else the
configuration's) from the catalog, computes thrust from the aircraft's ``[thrust]`` table when
the record has no ``thrust`` channel, runs ``analysis.polar.direct_polar`` or ``model_polar``
and records, via ``ftdb.runs.RunRecorder``: estimates CD0, k, e (per Mach band), one
``DragPolar`` row per band and the per-sample CL-CD points as one store file
(``AnalysisRun.store_path`` and each ``DragPolar.points_path``).

Compatibility corrections: pass ``corrections`` (sensor parameters such as ``ax_bias``,
``alpha_scale``: true = (measured - bias) / scale), or ``use_compatibility=True`` (default) to
take them from the newest passed or warned ``compatibility`` check result of the maneuver (or
its record), whose figures list the estimated ``<channel>_bias`` / ``<channel>_scale``.
Only channels the polar reads are corrected; lever arms (vane or accelerometer away from the
CG) are not applied here.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from analysis.jobs.jsonable import finite
from analysis.jobs.lookup import AircraftInfo, maneuver_aircraft, resolve_maneuvers
from analysis.polar import FilterCriteria, PolarError, PolarManeuver, direct_polar, polar_points
from analysis.polar.direct import PolarPoints
from analysis.polar.filtering import rejection_summary
from analysis.polar.model_based import model_polar
from analysis.polar.result import PolarFit
from analysis.thrust import ThrustTable, ThrustTableError
from ftdb.catalog import Catalog, CatalogError
from ftdb.query import ManeuverFilter, query_maneuvers
from ftdb.runs import apply_sensor_corrections, recorded_corrections, sensor_corrections

__all__ = ["PolarJobResult", "run_polar"]

REQUIRED = ("ax", "az", "alpha", "qbar", "mach")
OPTIONAL = ("ay", "beta", "p", "q", "r", "phi", "theta", "vtas", "h", "mass", "thrust")
SETTINGS = ("throttle", "rpm")
METHODS = ("direct", "model")


@dataclass(frozen=True)
class PolarJobResult:
    """What a polar job wrote: the run id, the polars per band (plain dicts), skipped bands,
    the store key of the CL-CD points and the maneuvers used."""

    run_id: int
    method: str
    bands: tuple[dict[str, Any], ...]
    skipped: tuple[str, ...]
    points_path: str | None
    maneuver_ids: tuple[int, ...]
    #: all samples and why they were not used (``analysis.polar.filtering.rejection_summary``)
    rejections: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON view."""
        return {
            "run_id": self.run_id,
            "method": self.method,
            "bands": list(self.bands),
            "skipped": list(self.skipped),
            "points_path": self.points_path,
            "maneuver_ids": list(self.maneuver_ids),
            "rejections": self.rejections,
        }


def _load(
    catalog: Catalog,
    maneuver_id: int,
    *,
    corrections: Mapping[str, float] | None,
    use_compatibility: bool,
) -> tuple[list[PolarManeuver], Any, AircraftInfo, dict[str, float]]:
    """The maneuver as one ``PolarManeuver`` per stretch between time-base jumps
    (``ftdb.runs.time_segments``), the raw data, the aircraft and the corrections applied."""
    from ftdb.runs import maneuver_data, time_segments

    raw = maneuver_data(catalog, maneuver_id)
    info = maneuver_aircraft(
        catalog,
        maneuver_id,
        raw.info.get("aircraft_id"),
        raw.info.get("configuration_id"),
        job="polar",
        record_id=raw.record_id,
    )
    absent = [c for c in REQUIRED if c not in raw.units]
    if absent:
        from ftdb.derivations import missing_channels_hint

        raise PolarError(f"maneuver {maneuver_id} {missing_channels_hint(absent)}")
    names = [c for c in (*REQUIRED, *OPTIONAL, *SETTINGS) if c in raw.units]
    frame = raw.on_time_base(names)
    ch = {n: frame[n].to_numpy(dtype=float) for n in names}
    corr = dict(corrections or {})
    if use_compatibility and not corr:
        corr = sensor_corrections(catalog, raw.record_id, maneuver_id)
    ch = apply_sensor_corrections(ch, corr)
    if "thrust" not in ch:
        setting = next((s for s in SETTINGS if s in ch), None)
        if info.thrust and setting and "h" in ch:
            try:
                table = ThrustTable.from_mapping(info.thrust)
            except ThrustTableError as exc:
                raise PolarError(f"aircraft {info.name!r}: {exc}") from exc
            if table.setting_name == setting:
                ch["thrust"] = table(ch["mach"], ch["h"], ch[setting])
    mass = ch.pop("mass", None)
    if mass is None:
        if info.mass is None:
            raise PolarError(f"{info.describe()}: no 'mass' channel and no configuration mass")
        mass = info.mass
    for s in SETTINGS:
        ch.pop(s, None)
    time = frame.index.to_numpy(dtype=float)
    parts = time_segments(time)
    data = [
        PolarManeuver.from_arrays(
            f"maneuver {maneuver_id}" + (f" segment {k + 1}" if len(parts) > 1 else ""),
            time=time[sl],
            mass=mass if np.ndim(mass) == 0 else np.asarray(mass)[sl],
            **{n: v[sl] for n, v in ch.items()},
        )  # fmt: skip
        for k, sl in enumerate(parts)
    ]
    return data, raw, info, corr


def _tilt_and_uncertainty(info: AircraftInfo) -> tuple[float, float]:
    t = info.thrust
    return float(t.get("tilt", 0.0)), float(t.get("uncertainty", 0.0))


def _points_table(points: PolarPoints, maneuver_ids: Sequence[int]) -> Any:
    from ftdb.store import ChannelMeta, make_table, seconds_to_ns

    mids = np.asarray(maneuver_ids, dtype=float)[points.maneuver]
    cols = {
        "maneuver_id": mids,
        "mach": points.mach,
        "cl": points.cl,
        "cd": points.cd,
        "flags": points.flags.astype(float),
        "band": points.band.astype(float),
    }
    meta = {
        "maneuver_id": ChannelMeta(unit="1", derived=True),
        "mach": ChannelMeta(unit="1"),
        "cl": ChannelMeta(unit="1", derived=True),
        "cd": ChannelMeta(unit="1", derived=True),
        "flags": ChannelMeta(unit="1", derived=True),
        "band": ChannelMeta(unit="1", derived=True),
    }
    return make_table(seconds_to_ns(points.time), cols, meta, extra={"content": "polar points"})


def _band_dict(f: PolarFit) -> dict[str, Any]:
    return finite(f.to_dict())


def run_polar(
    catalog: Catalog,
    maneuvers: str | Sequence[int],
    *,
    method: str = "direct",
    bands: float | Sequence[tuple[float, float]] | None = None,
    criteria: FilterCriteria | None = None,
    thrust_uncertainty: float | None = None,
    corrections: Mapping[str, float] | None = None,
    use_compatibility: bool = True,
) -> PolarJobResult:
    """Estimate drag polars of ``maneuvers`` (ids or a query string) and record the run.

    method: ``direct`` or ``model``; bands: Mach bands (None: one band); thrust_uncertainty:
    1-sigma fraction (default: the aircraft table's ``uncertainty``). The run is recorded as
    failed, with the error, when the estimator raises (PolarError and others re-raised).
    """
    from ftdb.models import DragPolar
    from ftdb.permissions import check as check_permission
    from ftdb.runs import RunRecorder

    check_permission(catalog, "analyse")  # a viewer is refused before any work
    if method not in METHODS:
        raise PolarError(f"method must be one of {', '.join(METHODS)}, not {method!r}")
    ids = resolve_maneuvers(catalog, maneuvers)
    loaded = [
        _load(catalog, i, corrections=corrections, use_compatibility=use_compatibility) for i in ids
    ]
    infos = [x[2] for x in loaded]
    if len({i.name for i in infos}) > 1:
        raise PolarError("maneuvers of different aircraft cannot share one polar")
    info = infos[0]
    tilt, unc_table = _tilt_and_uncertainty(info)
    unc = unc_table if thrust_uncertainty is None else float(thrust_uncertainty)
    geo = {"s": info.s, "aspect_ratio": info.b**2 / info.s, "tilt": tilt}
    params = {
        "maneuvers": ids,
        "bands": bands,
        "thrust_uncertainty": unc,
        "criteria": (criteria or FilterCriteria()).__dict__,
        "configurations": sorted({str(i.configuration) for i in infos}),
        "corrections": {str(k): v for k, v in loaded[0][3].items()},
        # where the corrections come from (joint and single compatibility checks)
        "corrections_source": recorded_corrections(catalog, loaded[0][1].record_id, ids[0]).get(
            "compat_source"
        )
        if use_compatibility and not corrections
        else None,
    }
    data = [m for x in loaded for m in x[0]]
    data_ids = [i for i, x in zip(ids, loaded, strict=True) for _ in x[0]]
    split = {str(i): len(x[0]) for i, x in zip(ids, loaded, strict=True) if len(x[0]) > 1}
    if split:
        params["segments"] = split  # maneuvers whose time base jumps: segments each
    with RunRecorder(
        catalog, kind="polar", method=method, model="CD = CD0 + k CL^2", parameters=params,
        inputs=[x[1] for x in loaded],
    ) as run:  # fmt: skip
        kw = dict(thrust_uncertainty=unc, criteria=criteria, bands=bands, **geo)
        if method == "direct":
            res = direct_polar(data, **kw)
            points = res.points
        else:
            res = model_polar(data, **kw)
            points = polar_points(data, s=geo["s"], tilt=tilt, criteria=criteria)
        points_path = catalog.store.write(_points_table(points, data_ids)).path
        run.store_path = points_path
        band_dicts = tuple(_band_dict(f) for f in res.bands)
        for j, f in enumerate(res.bands):
            band = {"mach_lo": f.mach_lo, "mach_hi": f.mach_hi, "band": j}
            run.add_estimate("CD0", f.cd0, f.cd0_total_se, "1", **band, stat_se=f.cd0_se)
            run.add_estimate("k", f.k, f.k_total_se, "1", **band, stat_se=f.k_se)
            if math.isfinite(f.e):
                run.add_estimate("e", f.e, f.e_total_se, "1", **band, stat_se=f.e_se)
        rejections = rejection_summary(points.flags)
        run.result = {"bands": list(band_dicts), "skipped": list(res.skipped),
                      "rejections": rejections}  # fmt: skip
        with catalog.session() as s:
            for f, d in zip(res.bands, band_dicts, strict=True):
                s.add(
                    DragPolar(
                        run_id=run.run_id, mach_low=f.mach_lo, mach_high=f.mach_hi,
                        mach_mean=f.mach_mean, cd0=f.cd0, cd0_se=f.cd0_total_se, k=f.k,
                        k_se=f.k_total_se, cdmin=d["cdmin"], cl_dmin=d["cl_dmin"],
                        oswald_e=d["e"], ld_max=d["ld_max"], cl_ld_max=d["cl_ld_max"],
                        n_points=f.n_samples, details=d, points_path=points_path,
                    )
                )  # fmt: skip
    assert run.run_id is not None
    return PolarJobResult(
        run_id=run.run_id,
        method=method,
        bands=band_dicts,
        skipped=tuple(res.skipped),
        points_path=points_path,
        maneuver_ids=tuple(ids),
        rejections=rejections,
    )


DEMO_TYPES = ("roller_coaster", "windup_turn", "slowdown", "level_accel_decel")


def demo_plan(catalog: Catalog, *, quick: bool = False) -> list[dict[str, Any]]:
    """The polar runs of the demo catalog, not yet run: per aircraft and configuration, one
    over its drag maneuvers with the direct method (and one with the model-based method
    unless ``quick``). ``demo_run`` runs one."""
    df = query_maneuvers(catalog, ManeuverFilter(type=list(DEMO_TYPES)), with_runs=False)
    out: list[dict[str, Any]] = []
    for (aircraft, config), group in df.groupby(["aircraft", "configuration"], dropna=False):
        ids = [int(i) for i in group["id"]]
        for method in ("direct",) if quick else METHODS:
            out.append({"kind": "polar", "method": method, "aircraft": aircraft,
                        "configuration": config, "maneuvers": ids})  # fmt: skip
    return out


def demo_run(catalog: Catalog, item: Mapping[str, Any]) -> dict[str, Any]:
    """Run one ``demo_plan`` item; its summary with status, run id and bands. A run that
    fails is stored as failed; its error is in the summary."""
    summary = dict(item)
    try:
        res = run_polar(catalog, list(item["maneuvers"]), method=item["method"])
    except (PolarError, CatalogError, ThrustTableError) as exc:
        summary.update(status="failed", error=str(exc))
    else:
        summary.update(status="done", run_id=res.run_id, bands=list(res.bands))
    return summary


def demo_runs(catalog: Catalog, *, quick: bool = False) -> list[dict[str, Any]]:
    """Every ``demo_plan`` run, one after another (``ftdb demo`` runs them in parallel)."""
    return [demo_run(catalog, item) for item in demo_plan(catalog, quick=quick)]
