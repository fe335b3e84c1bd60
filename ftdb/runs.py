"""Analysis runs with provenance: what data (maneuvers and their data hashes), what code
(version), what settings; estimates written back; failures stored with their error.

A job (``analysis/jobs/...``) does::

    data = maneuver_data(cat, maneuver_id, ["alpha", "q", "de"])   # samples + data hash
    with RunRecorder(cat, kind="derivatives", method="oe", model="short_period",
                     parameters={...}, inputs=[data]) as run:
        ...                                                         # estimate
        run.add_estimate("Cma", value, std_error, "1/rad")
        run.result = {"cost": ..., "tic": ...}
    # on exit: status done (or failed, with the exception text), timings, code version

A job that finishes but doubts its result (``run.warn(reason)``, e.g. fit diagnostics that
warn) ends as ``warn`` with the reasons in ``result["warnings"]``: its estimates are stored
and can be reviewed like a done run's.
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from types import TracebackType
from typing import TYPE_CHECKING, Any

import numpy as np
from sqlalchemy import select

import ftdb
from ftdb.catalog import Catalog, CatalogError
from ftdb.leases import StoreLeaseHolder
from ftdb.liveness import Heartbeat, sweep_abandoned, this_host
from ftdb.models import (
    AnalysisRun,
    Channel,
    Estimate,
    Maneuver,
    RecordFile,
    RunInput,
    utcnow,
)
from ftdb.reviews import REVIEW_VERDICTS as REVIEW_VERDICTS  # re-exported
from ftdb.reviews import add_review as add_review  # re-exported
from ftdb.reviews import list_reviews, review_status
from ftdb.store_integrity import StoreIntegrityError

if TYPE_CHECKING:  # pandas loads with the first frame made (the store's reads make them)
    import pandas as pd


@cache
def code_version() -> str:
    """The package version plus the git commit (and '+dirty') when run from a checkout."""
    version = ftdb.__version__
    root = Path(__file__).resolve().parents[1]
    try:
        sha = subprocess.run(
            ["git", "-C", str(root), "rev-parse", "--short=12", "HEAD"],
            capture_output=True,
            text=True,
            timeout=5,
        ).stdout.strip()
        if sha:
            dirty = subprocess.run(
                ["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                capture_output=True,
                text=True,
                timeout=5,
            ).stdout.strip()
            version += f"+g{sha}" + (".dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        pass
    return version


GAP_INTERVALS = 3.0  # a time step longer than this many median sample intervals is a jump


@dataclass(frozen=True)
class ManeuverData:
    """Samples of one maneuver: per rate group a DataFrame indexed by time [s since record
    start], SI units; the channels' units; and a hash of exactly what was read."""

    maneuver_id: int
    record_id: int
    t_start: float
    t_end: float
    groups: dict[str, pd.DataFrame]
    units: dict[str, str]
    data_hash: str
    info: dict[str, Any] = field(default_factory=dict)

    def channel(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """(time [s], values) of one channel."""
        for df in self.groups.values():
            if name in df.columns:
                return df.index.to_numpy(), df[name].to_numpy()
        raise CatalogError(f"maneuver {self.maneuver_id} has no channel {name!r}")

    def on_time_base(self, names: list[str], t: np.ndarray | None = None) -> pd.DataFrame:
        """Channels on one time base (default: the fastest group's), linearly interpolated."""
        if t is None:
            fastest = max((df for df in self.groups.values() if len(df)), key=len, default=None)
            if fastest is None:
                raise CatalogError(f"maneuver {self.maneuver_id} has no samples")
            t = fastest.index.to_numpy()
        import pandas as pd

        out = {}
        for n in names:
            tn, vn = self.channel(n)
            out[n] = vn if len(tn) == len(t) and np.array_equal(tn, t) else np.interp(t, tn, vn)
        return pd.DataFrame(out, index=pd.Index(t, name="time"))

    def segments(self, names: list[str], *, max_gap: float = GAP_INTERVALS) -> list[pd.DataFrame]:
        """``on_time_base(names)`` split where its time base jumps (``time_segments``): one
        frame per stretch of evenly spaced samples, never re-spaced across a jump."""
        frame = self.on_time_base(names)
        t = frame.index.to_numpy(dtype=float)
        return [frame.iloc[sl] for sl in time_segments(t, max_gap=max_gap)]


def time_segments(t: np.ndarray, *, max_gap: float = GAP_INTERVALS) -> list[slice]:
    """Slices of ``t`` [s] between its jumps: steps longer than ``max_gap`` median sample
    intervals (e.g. two maneuvers of one record 30 s apart in one time base)."""
    t = np.asarray(t, dtype=float)
    if t.size < 3:
        return [slice(0, t.size)]
    d = np.diff(t)
    jumps = np.flatnonzero(d > max_gap * float(np.median(d))) + 1
    edges = [0, *jumps.tolist(), t.size]
    return [slice(a, b) for a, b in zip(edges[:-1], edges[1:], strict=True)]


def maneuver_data(
    catalog: Catalog, maneuver_id: int, channels: list[str] | None = None, *, pad: float = 0.0
) -> ManeuverData:
    """Read a maneuver's channels (all when None) over its time range (plus ``pad`` s)."""
    with catalog.session() as s:
        m = s.get(Maneuver, maneuver_id)
        if m is None:
            raise CatalogError(f"no maneuver {maneuver_id}")
        units = dict(
            s.execute(select(Channel.name, Channel.unit).where(Channel.record_id == m.record_id))
            .tuples()
            .all()
        )
        file_hashes = sorted(
            s.scalars(select(RecordFile.sha256).where(RecordFile.record_id == m.record_id))
        )
        info = {
            "type": m.type,
            "axis": m.axis,
            "aircraft_id": m.aircraft_id,
            "configuration_id": m.configuration_id,
            "mach": m.mach,
            "altitude": m.altitude,
        }
        rec_id, t0, t1 = m.record_id, m.t_start - pad, m.t_end + pad
        from ftdb.store import session_segments  # the record's stretches between time jumps

        info["segments"] = session_segments(s, rec_id, t0, t1)
    if channels is not None:
        absent = [c for c in channels if c not in units]
        if absent:
            raise CatalogError(
                f"maneuver {maneuver_id} (record {rec_id}) lacks channel(s) {', '.join(absent)}"
            )
    try:  # each file is checked against its content address before it is trusted
        groups = catalog.read_channels(rec_id, channels, t0, t1)
    except StoreIntegrityError as exc:
        raise CatalogError(
            f"maneuver {maneuver_id}, record {rec_id}: {exc} (`ftdb store verify {rec_id}`)"
        ) from None
    h = hashlib.sha256()
    h.update(f"{rec_id}:{t0!r}:{t1!r}:{sorted(channels or units)}".encode())
    for fh in file_hashes:
        h.update(fh.encode())
    for name in sorted(groups):  # and the samples exactly as read
        df = groups[name]
        h.update(name.encode())
        h.update(np.ascontiguousarray(df.index.to_numpy(dtype=np.float64)).tobytes())
        for col in sorted(df.columns):
            h.update(col.encode())
            h.update(np.ascontiguousarray(df[col].to_numpy(dtype=np.float64)).tobytes())
    return ManeuverData(
        maneuver_id=maneuver_id,
        record_id=rec_id,
        t_start=t0,
        t_end=t1,
        groups=groups,
        units={k: units[k] for k in (channels or units)},
        data_hash=h.hexdigest(),
        info=info,
    )


class RunRecorder:
    """Context manager that writes one analysis run: 'running' at entry, then done, warn
    (finished, with the reasons of ``warn``) or failed."""

    def __init__(
        self,
        catalog: Catalog,
        *,
        kind: str,
        method: str = "",
        model: str = "",
        parameters: dict[str, Any] | None = None,
        inputs: list[ManeuverData] | None = None,
        aircraft_id: int | None = None,
    ) -> None:
        self.catalog = catalog
        self.kind, self.method, self.model = kind, method, model
        self.parameters = parameters or {}
        self.inputs = inputs or []
        self.aircraft_id = aircraft_id or next(
            (d.info.get("aircraft_id") for d in self.inputs if d.info.get("aircraft_id")), None
        )
        self.result: dict[str, Any] = {}
        self.store_path: str | None = None
        self._estimates: list[dict[str, Any]] = []
        self.warnings: list[str] = []
        self.run_id: int | None = None
        self._heartbeat: Heartbeat | None = None
        self._lease: StoreLeaseHolder | None = None
        self._t0 = 0.0

    def add_estimate(
        self,
        parameter: str,
        value: float,
        std_error: float | None,
        unit: str = "1/rad",
        maneuver_id: int | None = None,
        **extra: Any,
    ) -> None:
        """Queue an estimate; written with the run when it finishes."""
        if not np.isfinite(value):
            raise CatalogError(f"estimate {parameter} is not finite ({value})")
        self._estimates.append(
            {
                "parameter": parameter,
                "value": float(value),
                "std_error": None if std_error is None else float(std_error),
                "unit": unit,
                "maneuver_id": maneuver_id,
                "extra": extra,
            }
        )

    def warn(self, reason: str) -> None:
        """Mark the run as doubtful: it ends as 'warn' with ``reason`` in its warnings."""
        self.warnings.append(str(reason))

    def __enter__(self) -> RunRecorder:
        self._t0 = time.perf_counter()
        with self.catalog.session() as s:
            author = self.catalog.require(s, "analyse").name  # a viewer is refused here
            run = AnalysisRun(
                kind=self.kind,
                method=self.method,
                model=self.model,
                aircraft_id=self.aircraft_id,
                parameters=self.parameters,
                code_version=code_version(),
                status="running",
                created_by=author,
                pid=os.getpid(),
                host=this_host(),
                heartbeat_at=utcnow(),
            )
            for d in self.inputs:
                run.inputs.append(
                    RunInput(
                        maneuver_id=d.maneuver_id, record_id=d.record_id, data_hash=d.data_hash
                    )
                )
            s.add(run)
            s.flush()
            self.run_id = run.id
            self.catalog.audit(s, "analysis_run", run.id, "create", {
                "kind": self.kind, "method": self.method, "model": self.model,
                "inputs": len(self.inputs),
            })  # fmt: skip
        self._heartbeat = Heartbeat(self.catalog.engine, self.run_id).start()
        # the run's store files (series, points) are gc-protected until its row is committed
        self._lease = self.catalog.store_lease(f"{self.kind} run {self.run_id}").take()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> bool:
        elapsed = time.perf_counter() - self._t0
        if self._heartbeat is not None:
            self._heartbeat.stop()
        try:
            with self.catalog.session() as s:
                run = s.get(AnalysisRun, self.run_id)
                assert run is not None
                run.finished_at = utcnow()
                run.duration_s = elapsed
                run.result = self.result
                run.store_path = self.store_path
                if exc is None:
                    run.status = "warn" if self.warnings else "done"
                    if self.warnings:
                        run.result = {**(self.result or {}), "warnings": list(self.warnings)}
                    for e in self._estimates:
                        run.estimates.append(Estimate(**e))
                else:
                    run.status = "failed"
                    run.error = f"{type(exc).__name__}: {exc}"
        finally:
            if self._lease is not None:
                self._lease.release()
        return False  # re-raise


ESTIMATE_BOUNDS = ("std_error_plain", "std_error_corrected", "std_error_is")


def run_summary(catalog: Catalog, run_id: int) -> dict[str, Any]:
    """A run with its inputs, estimates, review status and reviews, as plain data (a running
    run whose process died is marked abandoned first: ``ftdb.liveness``)."""
    sweep_abandoned(catalog.engine)
    with catalog.session() as s:
        run = s.get(AnalysisRun, run_id)
        if run is None:
            raise CatalogError(f"no analysis run {run_id}")
        return {
            "id": run.id,
            "kind": run.kind,
            "method": run.method,
            "model": run.model,
            "status": run.status,
            "error": run.error,
            "code_version": run.code_version,
            "parameters": run.parameters,
            "duration_s": run.duration_s,
            "started_at": run.started_at,
            "finished_at": run.finished_at,
            "heartbeat_at": run.heartbeat_at,
            "pid": run.pid,
            "host": run.host,
            "inputs": [
                {
                    "maneuver_id": i.maneuver_id,
                    "record_id": i.record_id,
                    "data_hash": i.data_hash,
                    "removed": i.removed,
                }  # fmt: skip
                for i in run.inputs
            ],
            "estimates": [
                {
                    "parameter": e.parameter,
                    "value": e.value,
                    "std_error": e.std_error,
                    "unit": e.unit,
                    "maneuver_id": e.maneuver_id,
                    # both bounds where the job stored them: plain (Cramer-Rao /
                    # white-residual) and coloured-residual corrected; std_error is one
                    # of them (std_error_is)
                    **{k: (e.extra or {}).get(k) for k in ESTIMATE_BOUNDS},
                }
                for e in run.estimates
            ],
            "result": run.result,
            "review": review_status(s, [run.id]).get(run.id),
            "reviews": list_reviews(s, run.id),
        }


#: The columns of :func:`list_runs`, in order (see :func:`run_rows`).
LIST_FIELDS = ("id", "kind", "method", "model", "status", "maneuvers", "review", "duration_s",
               "code_version", "started_at", "error")  # fmt: skip


def run_rows(
    s: Any,
    runs: Sequence[AnalysisRun],
    fields: Sequence[str] = LIST_FIELDS,
    *,
    maneuver_ids: bool = False,
    unreviewed: str | None = None,
) -> list[dict[str, Any]]:
    """One plain row a run (in the order of ``runs``) with ``fields`` in order: an
    ``AnalysisRun`` column, ``"maneuvers"`` (its number of inputs, or with ``maneuver_ids``
    the maneuver ids of its inputs in input order) or ``"review"`` (the roll-up of
    ``ftdb.reviews.review_status``, ``unreviewed`` when there is no review). ``s``: a session."""
    ids = [r.id for r in runs]
    inputs: dict[int, list[int | None]] = {}
    if ids and "maneuvers" in fields:
        q = (
            select(RunInput.run_id, RunInput.maneuver_id)
            .where(RunInput.run_id.in_(ids))
            .order_by(RunInput.id)
        )
        for rid, mid in s.execute(q).tuples():
            inputs.setdefault(rid, []).append(mid)
    verdict = review_status(s, ids) if "review" in fields else {}

    def value(r: AnalysisRun, name: str) -> Any:
        if name == "maneuvers":
            got = inputs.get(r.id, [])
            return [int(m) for m in got if m is not None] if maneuver_ids else len(got)
        if name == "review":
            return verdict.get(r.id, unreviewed)
        return getattr(r, name)

    return [{name: value(r, name) for name in fields} for r in runs]


def list_runs(
    catalog: Catalog, *, kind: str | None = None, status: str | None = None, limit: int = 200
) -> list[dict[str, Any]]:
    """Recent analysis runs (newest first; :data:`LIST_FIELDS` of :func:`run_rows`: input
    count, review status); running runs whose process died are marked abandoned first
    (``ftdb.liveness``)."""
    sweep_abandoned(catalog.engine)
    with catalog.session() as s:
        q = select(AnalysisRun).order_by(AnalysisRun.id.desc()).limit(limit)
        if kind:
            q = q.where(AnalysisRun.kind == kind)
        if status:
            q = q.where(AnalysisRun.status == status)
        return run_rows(s, s.scalars(q).all())


# Channels whose compatibility-check biases and scale factors the analysis jobs apply.
CORRECTABLE = (
    "ax", "ay", "az", "p", "q", "r", "alpha", "beta", "vtas", "phi", "theta", "h", "qc",
)  # fmt: skip


def _is_correction(p: dict[str, Any]) -> bool:
    name = str(p.get("name", ""))
    return (
        p.get("value") is not None
        and p.get("window") is None
        and name.endswith(("_bias", "_scale"))
    )


JOINT_CHECK = "compatibility_joint"  # ingest.compatibility.joint_step.CHECK_NAME


def _joint_corrections(s: Any, record_id: int, maneuver_id: int) -> tuple[dict[str, float], list]:
    """Values of the newest passed or warned joint check of each sensor group that covers
    the record (and, for per-maneuver values, the maneuver), and those checks' ids."""
    from ftdb.models import CheckResult

    q = (
        select(CheckResult)
        .where(CheckResult.name == JOINT_CHECK, CheckResult.verdict.in_(("pass", "warn")))
        .order_by(CheckResult.id.desc())
        .limit(2000)
    )
    out: dict[str, float] = {}
    ids: list[int] = []
    seen: set[str] = set()
    for row in s.scalars(q):
        f = row.figures or {}
        group = str(f.get("group") or row.channel)
        if group in seen or record_id not in (f.get("records") or ()):
            continue
        params = [
            p for p in f.get("parameters") or ()
            if p.get("value") is not None
            and (p.get("maneuver_id") is None or p.get("maneuver_id") == maneuver_id)
        ]  # fmt: skip
        if not params:
            continue
        seen.add(group)
        ids.append(int(row.id))
        out.update({str(p["name"]): float(p["value"]) for p in params})
    return out, ids


def recorded_corrections(catalog: Catalog, record_id: int, maneuver_id: int) -> dict[str, Any]:
    """``sensor_corrections`` and, under ``compat_source`` when there are any, where they
    come from (``joint_checks``, ``checks``: the check ids): what a run records and applies
    (``apply_sensor_corrections`` reads only the parameter names)."""
    corr, source = _corrections(catalog, record_id, maneuver_id)
    return {**corr, "compat_source": source} if corr else {}


def sensor_corrections(catalog: Catalog, record_id: int, maneuver_id: int) -> dict[str, float]:
    """Sensor biases and scale factors of the maneuver (``_corrections``)."""
    return _corrections(catalog, record_id, maneuver_id)[0]


def _corrections(
    catalog: Catalog, record_id: int, maneuver_id: int
) -> tuple[dict[str, float], dict[str, Any]]:
    """Sensor biases and scale factors (``<channel>_bias``, ``<channel>_scale``) of the record,
    the same for every maneuver of it (the sensors' errors do not change between maneuvers);
    ``maneuver_id`` only names the maneuver asked for. {} if the record has no passed or
    warned compatibility check.

    The newest passed or warned whole-record check gives them when there is one. Else they are
    pooled over the newest passed or warned check of each maneuver of the record: per
    parameter the inverse-variance weighted mean of the estimates the checks identified
    (free, finite standard error); a parameter a check fixed as unidentifiable (``reason``)
    adds nothing, and one no check identified is left out (nominal), unless a check held it
    at a requested value (fixed without a reason), which is then used. Per-maneuver values
    applied as they are made the channels disagree between maneuvers (demo jet, clean: the
    alpha level moved by +-0.0027 rad from maneuver to maneuver, Clr and Cnr +16 %).

    A passed or warned joint check (``ftdb records compat --joint``) covering the record
    takes precedence for the sensor groups it holds (newest per group; per-maneuver values
    for the maneuver); the single checks give the rest. Also returns the source: the ids of
    the joint and single checks used.
    """
    from ftdb.models import CheckResult

    with catalog.session() as s:
        joint, joint_ids = _joint_corrections(s, record_id, maneuver_id)
        base = select(CheckResult).where(
            CheckResult.name == "compatibility",
            CheckResult.record_id == record_id,
            CheckResult.verdict.in_(("pass", "warn")),
        )
        newest = CheckResult.id.desc()
        whole = s.scalars(base.where(CheckResult.maneuver_id.is_(None)).order_by(newest)).first()
        if whole is not None:
            rows = [whole]
        else:
            per: dict[int, CheckResult] = {}
            for row in s.scalars(base.where(CheckResult.maneuver_id.is_not(None)).order_by(newest)):
                per.setdefault(int(row.maneuver_id), row)
            rows = list(per.values())
        checks = [[p for p in (r.figures or {}).get("parameters", []) if _is_correction(p)]
                  for r in rows]  # fmt: skip
        source: dict[str, Any] = {"joint_checks": joint_ids, "checks": [int(r.id) for r in rows]}
    if whole is not None:
        return {**{str(p["name"]): float(p["value"]) for p in checks[0]}, **joint}, source
    weighted: dict[str, list[tuple[float, float]]] = {}
    requested: dict[str, float] = {}
    for params in checks:  # newest check first
        for p in params:
            name, value, se = str(p["name"]), float(p["value"]), p.get("std_error")
            if p.get("free") and se is not None and np.isfinite(se) and se > 0:
                weighted.setdefault(name, []).append((value, 1.0 / float(se) ** 2))
            elif not p.get("free") and not p.get("reason"):
                requested.setdefault(name, value)
    out = {n: v for n, v in requested.items() if n not in weighted}
    for name, pairs in weighted.items():
        vals, wts = np.array(pairs).T
        out[name] = float(np.sum(vals * wts) / np.sum(wts))
    return {**out, **joint}, source


def apply_sensor_corrections(
    channels: dict[str, np.ndarray], corrections: dict[str, float]
) -> dict[str, np.ndarray]:
    """Channels with true = (measured - bias) / scale applied to the CORRECTABLE ones present
    (a new dict; the measured arrays are left as they are). ``qc`` is the impact pressure
    [Pa] (``qc_bias`` [Pa], ``qc_scale``: the compatibility check's pitot calibration); a
    qbar derived from it is recomputed by the jobs (``analysis.jobs.derivatives_setup``)."""
    out = dict(channels)
    for ch in CORRECTABLE:
        if ch in out:
            bias = float(corrections.get(f"{ch}_bias", 0.0))
            scale = float(corrections.get(f"{ch}_scale", 1.0))
            out[ch] = (out[ch] - bias) / scale
    return out
