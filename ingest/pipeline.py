"""The ingest pipeline: one file in, one record (all or nothing) out.

``ingest_path(catalog, path, ...)`` for one file, ``ingest_paths(catalog, paths, ...)`` for files
and folders (recursive; goes on past a bad file and reports it). Per file:

1. SHA-256 of the bytes first: a file already in the catalog is skipped (``force``: a new
   version of the record is ingested instead).
2. Sidecar ``<stem>.flight.json`` (aircraft, sortie, date, crew, notes, configuration, profile,
   maneuvers); explicit arguments win over it. Profile: ``profile``, else the sidecar's, else
   the built-in profile named like the aircraft (``ftdb-light``, ``ftdb-jet``), else none.
3. Read through the readers registry (``fmt`` overrides detection); plan the channel mapping
   from the profile (headers only); a profile naming absent channels is an error.
4. Stream every rate group in chunks (bounded memory): map to canonical names and SI, derive
   air data and CG flow angles, run the quality checks, write the group's Parquet file
   (the write of one chunk overlaps the checks of the next).
5. One DB transaction: record, store files, channels, check results, and the post-ingest steps
   (``POST_INGEST_STEPS``: sidecar maneuvers, then compatibility per maneuver when
   ``config={"compat": "on"}``; segmentation plugs in here). A failure or a kill before the
   commit leaves nothing visible: at most orphan store files, which ``ftdb store gc`` removes
   (files this ingest wrote are deleted on an ordinary failure).
"""

from __future__ import annotations

import contextlib
import gc
import hashlib
import math
import os
import time
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ingest.derived import air_data_channels, flow_angles_at_cg
from ingest.profiles import MappingPlan, Profile, ProfileError, load_profile, plan_mapping
from ingest.profiles.mapping import ChannelPlan
from ingest.quality import BlockChecks, ChannelChecks, CheckResult, Thresholds, TimeChecks, worst
from ingest.record import RateGroup, ReaderError
from ingest.sidecar import Sidecar, SidecarError, find_sidecar, read_sidecar

__all__ = [
    "CHUNK_ROWS",
    "POST_INGEST_STEPS",
    "IngestContext",
    "IngestError",
    "IngestOptions",
    "IngestResult",
    "ProgressCallback",
    "hash_file",
    "ingest_path",
    "ingest_paths",
    "iter_files",
    "register_post_ingest_step",
]

CHUNK_ROWS = 65_536
SIDECAR_SUFFIX = ".flight.json"
# Not data: skipped when walking folders (a file named explicitly is always tried).
SKIP_SUFFIXES = frozenset({".toml", ".json", ".md", ".txt", ".log", ".yaml", ".yml", ".ini"})
ProgressCallback = Callable[[str, float, str], None]
"""``progress(path, fraction_done, message)``."""


class IngestError(ReaderError):
    """A file that cannot be ingested; ``str()`` is one line naming the file (and channel)."""


@dataclass(frozen=True)
class IngestOptions:
    """Options from ``config`` (``--config KEY=VALUE``).

    ``checks`` (on): quality checks; ``derive`` (on): derived channels; ``compat`` (off):
    compatibility per maneuver; ``chunk_rows``: rows per streamed chunk; ``configuration``:
    aircraft configuration name (overrides the sidecar); ``<step>=off`` for any post-ingest
    step name (e.g. ``segment=off``) skips that step.
    """

    checks: bool = True
    derive: bool = True
    compat: bool = False
    chunk_rows: int = CHUNK_ROWS
    configuration: str | None = None
    disabled_steps: frozenset[str] = frozenset()

    @classmethod
    def from_config(cls, config: Mapping[str, Any] | None) -> IngestOptions:
        """Parse a KEY=VALUE mapping; unknown keys and bad values raise ValueError."""
        if not config:
            return cls()
        steps = {n for n, _ in POST_INGEST_STEPS} - {"compatibility"}
        known = {"checks", "derive", "compat", "chunk_rows", "configuration"} | steps
        bad = sorted(set(config) - known)
        if bad:
            raise ValueError(f"unknown --config key(s) {bad}; known: {sorted(known)}")

        def flag(key: str, default: bool) -> bool:
            v = config.get(key, default)
            if isinstance(v, bool):
                return v
            s = str(v).strip().lower()
            if s in {"on", "true", "yes", "1"}:
                return True
            if s in {"off", "false", "no", "0"}:
                return False
            raise ValueError(f"--config {key}={v!r}: expected on or off")

        try:
            rows = int(config.get("chunk_rows", CHUNK_ROWS))
        except (TypeError, ValueError):
            raise ValueError(
                f"--config chunk_rows={config['chunk_rows']!r}: not an integer"
            ) from None
        if rows < 16:
            raise ValueError("--config chunk_rows must be >= 16")
        cfg = config.get("configuration")
        return cls(
            checks=flag("checks", True),
            derive=flag("derive", True),
            compat=flag("compat", False),
            chunk_rows=rows,
            configuration=None if cfg in (None, "") else str(cfg),
            disabled_steps=frozenset(n for n in steps if n in config and not flag(n, True)),
        )

    def runs_step(self, name: str) -> bool:
        """Whether post-ingest step ``name`` runs: not switched off, and ``compatibility``
        only with ``compat`` on (so that its libraries are not even imported otherwise)."""
        if name == "compatibility" and not self.compat:
            return False
        return name not in self.disabled_steps


@dataclass(frozen=True)
class IngestResult:
    """What happened to one file. ``status``: ingested, skipped (already there) or failed."""

    path: str
    status: str
    record_id: int | None = None
    version: int | None = None
    sha256: str | None = None
    format: str | None = None
    channels: int = 0
    derived: int = 0
    duration_s: float = 0.0
    checks: Mapping[str, int] = field(default_factory=dict)
    verdict: str | None = None
    error: str | None = None
    elapsed_s: float = 0.0
    notes: tuple[str, ...] = ()
    check_results: tuple[CheckResult, ...] = field(default=(), repr=False)

    def as_dict(self, *, with_checks: bool = False) -> dict[str, Any]:
        """JSON-serialisable summary (``with_checks``: every check result too)."""
        out = {
            "path": self.path,
            "status": self.status,
            "record_id": self.record_id,
            "version": self.version,
            "sha256": self.sha256,
            "format": self.format,
            "channels": self.channels,
            "derived": self.derived,
            "duration_s": self.duration_s,
            "checks": dict(self.checks),
            "verdict": self.verdict,
            "error": self.error,
            "elapsed_s": self.elapsed_s,
            "notes": list(self.notes),
        }
        if with_checks:
            out["check_results"] = [c.as_dict() for c in self.check_results]
        return out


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
                figures=_json_safe(dict(result.figures)),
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

    for i, m in enumerate(ctx.sidecar.maneuvers):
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


def _pos(profile: Profile | None, sensor: str) -> tuple[float, float, float] | None:
    return profile.position(sensor) if profile is not None else None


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


# --------------------------------------------------------------------------------- helpers


def hash_file(path: str | Path, block: int = 1 << 22) -> tuple[str, int]:
    """SHA-256 (hex) and size [bytes] of a file."""
    h = hashlib.sha256()
    size = 0
    with open(path, "rb", buffering=0) as fh:
        buf = bytearray(block)
        view = memoryview(buf)
        while True:
            n = fh.readinto(buf)
            if not n:
                break
            h.update(view[:n])
            size += n
    return h.hexdigest(), size


class _Duplicate(Exception):  # noqa: N818 - control flow, not an error
    """The file is in the catalog already (and ``force`` is off): stop and skip it."""


class _Identity:
    """The file's SHA-256, computed in a background thread while the file is read (hashlib
    releases the GIL), and the duplicate decision, taken as soon as the hash is known.

    :meth:`poll` (after every chunk) decides when the hash is ready; :meth:`decide` waits for
    it. Both raise :class:`_Duplicate` for a file already ingested (without ``force``), so a
    duplicate stops the read early. ``decide`` runs before any store file is moved to its
    content address and before the catalog transaction, so nothing of a duplicate is kept.
    """

    def __init__(self, catalog: Any, path: Path, force: bool, pool: ThreadPoolExecutor) -> None:
        self._catalog = catalog
        self._force = force
        self._future = pool.submit(hash_file, path)
        self.resolved = False
        self.sha = ""
        self.size = 0
        self.prior: Any = None  # (id, version, format) of the newest record with this hash

    def resolve(self) -> None:
        """Wait for the hash and look the file up in the catalog (once)."""
        if self.resolved:
            return
        from sqlalchemy import select

        from ftdb.models import Record

        self.sha, self.size = self._future.result()
        with self._catalog.session() as s:
            self.prior = s.execute(
                select(Record.id, Record.version, Record.format)
                .where(Record.sha256 == self.sha)
                .order_by(Record.version.desc())
            ).first()
        self.resolved = True

    @property
    def duplicate(self) -> bool:
        """Known to be in the catalog already, and not to be ingested again."""
        return self.resolved and self.prior is not None and not self._force

    def poll(self) -> None:
        """Decide if the hash is ready (no waiting); raise _Duplicate for a duplicate."""
        if not self.resolved and self._future.done():
            self.decide()

    def decide(self) -> None:
        """Wait for the hash and decide; raise _Duplicate for a duplicate."""
        self.resolve()
        if self.duplicate:
            raise _Duplicate()


_END = object()


def _prefetch(chunks: Iterator[Any], pool: ThreadPoolExecutor) -> Iterator[Any]:
    """The items of ``chunks``, the next one read in ``pool`` while the caller works on the
    current one (one item ahead: memory for one more chunk). Reader errors come out here,
    in order."""
    future = pool.submit(next, chunks, _END)
    try:
        while True:
            item = future.result()
            if item is _END:
                return
            future = pool.submit(next, chunks, _END)
            yield item
    finally:
        with contextlib.suppress(Exception):  # already raised above, or a read not needed
            future.result()
        close = getattr(chunks, "close", None)
        if close is not None:
            close()


def iter_files(paths: Iterable[str | Path]) -> list[Path]:
    """Files named, and files under folders named (recursive, sorted; hidden files, sidecars
    and text/config files (``SKIP_SUFFIXES``: profiles, notes) skipped in folders)."""
    out: list[Path] = []
    for p in paths:
        p = Path(p)
        if p.is_dir():
            for root, dirs, files in os.walk(p):
                dirs[:] = sorted(d for d in dirs if not d.startswith("."))
                for f in sorted(files):
                    if f.startswith(".") or Path(f).suffix.lower() in SKIP_SUFFIXES:
                        continue
                    out.append(Path(root) / f)
        else:
            out.append(p)
    return out


def _json_safe(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _json_safe(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_json_safe(v) for v in obj]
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


# ------------------------------------------------------------------------- derived plans


@dataclass
class _Derivation:
    kind: str  # "air_data" | "flow_angles"
    host: str  # group name
    inputs: dict[str, tuple[str, str]]  # canonical -> ("local"|"aux"|"derived", name)
    outputs: list[str]


def _plan_derived(plan: MappingPlan, profile: Profile | None) -> list[_Derivation]:
    have = {c.target: c.group for c in plan.mapped}
    out: list[_Derivation] = []
    air: _Derivation | None = None
    if "ps" in have and ("qc" in have or "pt" in have):
        host = have["ps"]
        names = ["ps", "qc" if "qc" in have else "pt"] + (["tt"] if "tt" in have else [])
        inputs = {n: ("local" if have[n] == host else "aux", n) for n in names}
        outs = [] if "qc" in have else ["qc"]
        outs += ["h", "mach", "vcas", "vtas", "veas", "qbar"] + (["sat"] if "tt" in have else [])
        outs = [o for o in outs if o not in have]
        if outs:
            air = _Derivation("air_data", host, inputs, outs)
            out.append(air)
    vanes = [v for v in ("alpha_vane", "beta_vane") if v in have]
    if vanes and {"p", "q", "r"} <= set(have):
        host = have[vanes[0]]
        outs = [{"alpha_vane": "alpha", "beta_vane": "beta"}[v] for v in vanes]
        outs = [o for o in outs if o not in have]
        names = [*vanes, "p", "q", "r"]
        inputs = {n: ("local" if have[n] == host else "aux", n) for n in names}
        if "vtas" in have:
            inputs["vtas"] = ("local" if have["vtas"] == host else "aux", "vtas")
        elif air is not None and "vtas" in air.outputs:
            inputs["vtas"] = ("derived" if air.host == host else "aux", "vtas")
        else:
            outs = []
        if outs:
            out.append(_Derivation("flow_angles", host, inputs, outs))
    return out


# ----------------------------------------------------------------------- group streaming


@dataclass
class _GroupOut:
    name: str
    stored: Any
    rate_hz: float | None
    channels: dict[str, tuple[ChannelPlan | None, ChannelChecks]]
    time_checks: TimeChecks


class _Aux:
    """Channels captured from one group to be interpolated onto another group's times."""

    def __init__(self) -> None:
        self.t: dict[str, list[np.ndarray]] = {}
        self.v: dict[str, list[np.ndarray]] = {}
        self.ready: dict[str, tuple[np.ndarray, np.ndarray]] = {}

    def capture(self, name: str, t: np.ndarray, v: np.ndarray) -> None:
        ok = np.isfinite(v)
        self.t.setdefault(name, []).append(t[ok] if not ok.all() else t)
        self.v.setdefault(name, []).append(v[ok] if not ok.all() else v.copy())

    def finish(self, name: str) -> None:
        t = np.concatenate(self.t.pop(name, [np.empty(0, np.int64)]))
        v = np.concatenate(self.v.pop(name, [np.empty(0)]))
        self.ready[name] = (t.astype(np.float64), v)

    def at(self, name: str, t: np.ndarray) -> np.ndarray:
        ts, vs = self.ready[name]
        if ts.size == 0:
            return np.full(t.shape, np.nan)
        return np.interp(t.astype(np.float64), ts, vs)


HOLD_NS = 1_000_000_000  # derived inputs: hold the last valid sample at most 1 s


class _Hold:
    """Zero-order hold of derivation inputs over short NaN stretches, across chunks.

    A slower channel stored in a faster group (blank rows between its samples, e.g. a 10 Hz
    total temperature in a 100 Hz Parquet file) then still feeds every row of the air data;
    longer dropouts (> ``HOLD_NS``) stay NaN.
    """

    def __init__(self) -> None:
        self.last: dict[str, tuple[int, float]] = {}

    def fill(self, name: str, t: np.ndarray, x: np.ndarray) -> np.ndarray:
        valid = np.isfinite(x)
        if valid.all():
            if x.size:
                self.last[name] = (int(t[-1]), float(x[-1]))
            return x
        n = x.size
        idx = np.where(valid, np.arange(n), -1)
        np.maximum.accumulate(idx, out=idx)
        have = idx >= 0
        safe = np.where(have, idx, 0)
        vals = np.where(have, x[safe], np.nan)
        t_last = np.where(have, t[safe], np.iinfo(np.int64).min // 2)
        prev = self.last.get(name)
        if prev is not None:
            vals = np.where(have, vals, prev[1])
            t_last = np.where(have, t_last, prev[0])
        out = np.where((t - t_last) <= HOLD_NS, vals, np.nan)
        if valid.any():
            k = int(np.flatnonzero(valid)[-1])
            self.last[name] = (int(t[k]), float(x[k]))
        return out


def _affine(x: np.ndarray, cp: ChannelPlan) -> np.ndarray:
    if cp.identity:
        return x if x.dtype == np.float64 else x.astype(np.float64)
    y = np.multiply(x, cp.scale, dtype=np.float64)
    if cp.offset:
        y += cp.offset
    return y


def _derive(
    d: _Derivation,
    t: np.ndarray,
    cols: dict[str, np.ndarray],
    aux: _Aux,
    profile: Profile | None,
    hold: _Hold,
) -> dict[str, np.ndarray]:
    def get(canon: str) -> np.ndarray:
        where, name = d.inputs[canon]
        if where == "aux":
            return aux.at(name, t)
        if where == "local":
            return hold.fill(name, t, cols[name])
        return cols[name]

    if d.kind == "air_data":
        qc = get("qc") if "qc" in d.inputs else None
        pt = get("pt") if "pt" in d.inputs else None
        tt = get("tt") if "tt" in d.inputs else None
        res = air_data_channels(get("ps"), qc=qc, pt=pt, tt=tt)
    else:
        res = flow_angles_at_cg(
            vtas=get("vtas"),
            p=get("p"),
            q=get("q"),
            r=get("r"),
            alpha_vane=get("alpha_vane") if "alpha_vane" in d.inputs else None,
            beta_vane=get("beta_vane") if "beta_vane" in d.inputs else None,
            alpha_pos=_pos(profile, "alpha_vane"),
            beta_pos=_pos(profile, "beta_vane"),
        )
    return {k: res[k] for k in d.outputs}


def _stream_group(
    group: RateGroup,
    plans: list[ChannelPlan],
    derivations: list[_Derivation],
    capture: set[str],
    aux: _Aux,
    store: Any,
    profile: Profile | None,
    options: IngestOptions,
    thresholds: Thresholds,
    on_rows: Callable[[int], None],
    pool: ThreadPoolExecutor,
    read_pool: ThreadPoolExecutor,
    identity: _Identity,
) -> _GroupOut:
    """Stream one group: read (one chunk ahead in ``read_pool``), map, derive, check, and
    write (in ``pool``, overlapping the checks of the same chunk) its store file."""
    import pyarrow as pa

    from ftdb.store import ChannelMeta, arrow_array, make_schema

    derived_names = [n for d in derivations for n in d.outputs]
    metas: dict[str, ChannelMeta] = {}
    for cp in plans:
        metas[cp.target] = ChannelMeta(
            unit=cp.unit, source_name=cp.source, source_unit=cp.source_unit or "", derived=False
        )
    from ftdb.vocab import CHANNELS_BY_NAME

    for n in derived_names:
        metas[n] = ChannelMeta(unit=CHANNELS_BY_NAME[n].unit, derived=True)
    schema = make_schema(metas)
    tchk = TimeChecks(group.name, thresholds)
    checks: dict[str, tuple[ChannelPlan | None, ChannelChecks]] = {}
    for cp in plans:
        checks[cp.target] = (
            cp,
            ChannelChecks(
                cp.target,
                canonical=cp.canonical,
                unit=cp.unit,
                value_range=cp.range,
                group=group.name,
                thresholds=thresholds,
            ),
        )
    for n in derived_names:
        checks[n] = (
            None,
            ChannelChecks(
                n, canonical=n, unit=metas[n].unit, group=group.name, thresholds=thresholds
            ),
        )
    block = BlockChecks([acc for _cp, acc in checks.values()])
    writer = store.open_writer(schema)
    hold = _Hold()
    pending: Future | None = None
    chunks = _prefetch(iter(group.iter_chunks(options.chunk_rows)), read_pool)
    try:
        for chunk in chunks:
            t = np.asarray(chunk.time, dtype=np.int64)
            cols: dict[str, np.ndarray] = {}
            for cp in plans:
                cols[cp.target] = _affine(np.asarray(chunk.values[cp.source]), cp)
            if options.derive:
                for d in derivations:
                    cols.update(_derive(d, t, cols, aux, profile, hold))
            arrays = [arrow_array(t, np.int64)]
            arrays += [arrow_array(cols[n]) for n in schema.names[1:]]
            batch = pa.RecordBatch.from_arrays(arrays, schema=schema)
            if pending is not None:
                pending.result()
            pending = pool.submit(writer.write, batch)
            for n in capture:
                if n in cols:
                    aux.capture(n, t, cols[n])
            tchk.update(t)
            if options.checks:
                block.update([cols[n] for n in checks])
            on_rows(int(t.shape[0]))
            identity.poll()
        if pending is not None:
            pending.result()
            pending = None
        identity.decide()  # a duplicate stops here, before its file gets an address
        stored = writer.close()
    except BaseException:
        chunks.close()
        if pending is not None:
            with contextlib.suppress(Exception):  # the original error matters more
                pending.result()
        writer.abort()
        raise
    return _GroupOut(group.name, stored, tchk.rate_hz, checks, tchk)


# ------------------------------------------------------------------------------ ingest


def _resolve_profile(
    profile: Any, sidecar: Sidecar | None, aircraft: str | int | None
) -> Profile | None:
    """--profile, else the sidecar's, else the built-in profile named like the aircraft."""
    from ingest.profiles import builtin_profiles

    ref = profile if profile is not None else (sidecar.profile if sidecar else None)
    if ref is None:
        name = aircraft if aircraft is not None else (sidecar.aircraft if sidecar else None)
        if name is not None and str(name) in builtin_profiles():
            ref = str(name)
    if ref is None:
        return None
    return load_profile(ref)


def _source_groups(plan: MappingPlan, derivations: list[_Derivation]) -> dict[str, str]:
    src = {c.target: c.group for c in plan.mapped}
    for d in derivations:
        for o in d.outputs:
            src.setdefault(o, d.host)
    return src


def ingest_path(
    catalog: Any,
    path: str | Path,
    *,
    aircraft: str | int | None = None,
    flight: str | None = None,
    profile: str | Path | Profile | None = None,
    config: Mapping[str, Any] | None = None,
    force: bool = False,
    fmt: str | None = None,
    progress: ProgressCallback | None = None,
) -> IngestResult:
    """Ingest one file as one record, all or nothing (see the module docstring).

    Returns an :class:`IngestResult` (status ``ingested`` or ``skipped``); raises
    :class:`IngestError` (one line: file, channel, row or byte offset) on bad input, leaving
    catalog and store as they were.
    """
    t_start = time.perf_counter()
    p = Path(path)
    if not p.is_file():
        raise IngestError(p, "no such file" if not p.exists() else "not a regular file")
    try:
        options = IngestOptions.from_config(config)
    except ValueError as exc:
        raise IngestError(p, str(exc)) from None
    catalog.require_current()

    def report(frac: float, msg: str) -> None:
        if progress is not None:
            progress(str(p), frac, msg)

    report(0.0, "hashing")
    if p.stat().st_size == 0:
        raise IngestError(p, "empty file", offset=0)
    hash_pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="ftdb-hash")
    identity = _Identity(catalog, p, force, hash_pool)

    def skipped() -> IngestResult:
        prior = identity.prior
        report(1.0, "already ingested")
        return IngestResult(
            str(p),
            "skipped",
            record_id=prior.id,
            version=prior.version,
            sha256=identity.sha,
            format=prior.format,
            elapsed_s=time.perf_counter() - t_start,
            notes=(f"already ingested as record {prior.id} (use --force for a new version)",),
        )

    # the objects that exist now (modules, classes: ~90,000 after the imports) are left out of
    # the cyclic garbage collections during this ingest; a full collection otherwise walks
    # them all (about 0.1 s per hour of data in segmentation); put back at the end
    gc.freeze()
    try:
        return _ingest(
            catalog, p, identity, aircraft, flight, profile, options, fmt, report, t_start
        )
    except _Duplicate:
        return skipped()
    except IngestError:
        identity.resolve()  # a file already ingested is skipped, as before, not an error
        if identity.duplicate:
            return skipped()
        raise
    finally:
        gc.unfreeze()
        hash_pool.shutdown(wait=True)


def _ingest(
    catalog: Any,
    p: Path,
    identity: _Identity,
    aircraft: str | int | None,
    flight: str | None,
    profile: str | Path | Profile | None,
    options: IngestOptions,
    fmt: str | None,
    report: Callable[[float, str], None],
    t_start: float,
) -> IngestResult:
    """The body of :func:`ingest_path` once the hash is under way."""
    from sqlalchemy import func, insert, select

    from ftdb.catalog import CatalogError
    from ftdb.models import Channel, Configuration, Record, RecordFile
    from ftdb.models import CheckResult as CheckRow
    from ingest.readers import registry

    sc_path = find_sidecar(p)
    try:
        sidecar = read_sidecar(sc_path) if sc_path else None
    except SidecarError as exc:
        raise IngestError(p, str(exc)) from None
    try:
        prof = _resolve_profile(profile, sidecar, aircraft)
    except ProfileError as exc:
        raise IngestError(p, f"profile {exc}") from None
    try:
        thresholds = Thresholds.from_mapping(prof.quality if prof else None)
    except (KeyError, TypeError) as exc:
        raise IngestError(p, f"profile [quality]: {exc}") from None

    report(0.01, "reading")
    try:
        record = registry.read(p, format=fmt, profile=prof)
    except ReaderError as exc:
        raise IngestError(
            p, exc.message, channel=exc.channel, row=exc.row, offset=exc.offset
        ) from None
    except KeyError as exc:  # unknown --format name
        raise IngestError(p, str(exc.args[0]) if exc.args else "unknown format") from None
    try:
        plan = plan_mapping(prof, record, path=p)
    except ReaderError as exc:
        raise IngestError(p, exc.message, channel=exc.channel) from None
    if plan.missing:
        label = prof.label if prof else "profile"
        raise IngestError(
            p,
            f"profile {label} maps {len(plan.missing)} channel(s) absent from the file: "
            f"{', '.join(plan.missing)}",
            channel=plan.missing[0],
        )
    if not plan.channels:
        raise IngestError(p, "no channels besides time")

    derivations = _plan_derived(plan, prof) if options.derive else []
    derived_names = {n for d in derivations for n in d.outputs}
    produced_in = _source_groups(plan, derivations)
    # groups supplying another group's derivation inputs first, then the hosts (flow angles
    # last: they may take derived air data), then the rest in the reader's order (a reader
    # may parse once for all groups when its base group comes first)
    suppliers = {
        produced_in[name]
        for d in derivations
        for where, name in d.inputs.values()
        if where == "aux" and produced_in[name] != d.host
    }

    def rank(g: RateGroup) -> int:
        if any(d.host == g.name and d.kind == "flow_angles" for d in derivations):
            return 2
        if any(d.host == g.name for d in derivations):
            return 1
        return 0 if g.name in suppliers else 3

    order = sorted(record.groups, key=rank)
    position = {g.name: i for i, g in enumerate(order)}
    capture: dict[str, set[str]] = {g.name: set() for g in order}
    prepass: dict[str, set[str]] = {}
    for d in derivations:
        for where, name in d.inputs.values():
            if where != "aux":
                continue
            src = produced_in[name]
            if position[src] < position[d.host]:
                capture[src].add(name)
            elif name in derived_names:
                raise IngestError(p, f"cannot derive {d.outputs}: {name} is derived later")
            else:
                prepass.setdefault(src, set()).add(name)

    total_rows = sum(g.n_rows or g.metadata.get("rows_estimate", 0) for g in order) or 1
    done = [0]

    def on_rows(n: int) -> None:
        done[0] += n
        report(0.02 + 0.9 * min(done[0] / total_rows, 1.0), "ingesting")

    store = catalog.store
    aux = _Aux()
    outs: list[_GroupOut] = []
    written: list[str] = []
    plans_by_group = {g.name: plan.for_group(g.name) for g in order}
    pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="ftdb-write")
    read_pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="ftdb-read")
    try:
        # pre-pass for inputs that live in a group processed after the one needing them
        for gname, names in prepass.items():
            g = record.group(gname)
            cps = {c.target: c for c in plans_by_group[gname]}
            for chunk in g.iter_chunks(options.chunk_rows):
                for n in names:
                    aux.capture(n, chunk.time, _affine(chunk.values[cps[n].source], cps[n]))
            for n in names:
                aux.finish(n)
        for g in order:
            gd = [d for d in derivations if d.host == g.name]
            out = _stream_group(
                g,
                plans_by_group[g.name],
                gd,
                capture[g.name],
                aux,
                store,
                prof,
                options,
                thresholds,
                on_rows,
                pool,
                read_pool,
                identity,
            )
            for n in capture[g.name]:
                aux.finish(n)
            outs.append(out)
            written.append(out.stored.path)
    except ReaderError as exc:
        _discard(catalog, written)
        raise IngestError(
            p, exc.message, channel=exc.channel, row=exc.row, offset=exc.offset
        ) from None
    except BaseException:
        _discard(catalog, written)
        raise
    finally:
        pool.shutdown(wait=True)
        read_pool.shutdown(wait=True)
    identity.decide()  # (already decided before the first store file was closed)
    sha, size, prior = identity.sha, identity.size, identity.prior

    # ---- results
    results: list[CheckResult] = []
    if options.checks:
        for out in outs:
            results.extend(out.time_checks.results())
            dt = 1.0 / out.rate_hz if out.rate_hz else None
            for _n, (_cp, acc) in out.channels.items():
                results.extend(acc.results(dt))
    duration = max(((o.stored.t_last_ns - o.stored.t_first_ns) * 1e-9 for o in outs), default=0.0)
    notes = [c.note for c in plan.channels if c.note]
    if plan.missing_optional:
        notes.append(f"optional channels absent: {', '.join(plan.missing_optional)}")

    report(0.95, "committing")
    try:
        with catalog.session() as s:
            ac = None
            fl = None
            cfg_row = None
            ac_ref = aircraft if aircraft is not None else (sidecar.aircraft if sidecar else None)
            sortie = flight if flight is not None else (sidecar.sortie if sidecar else None)
            if ac_ref is not None:
                ac = catalog.aircraft(s, ac_ref)
                fl = catalog.get_or_create_flight(
                    s,
                    ac,
                    str(sortie) if sortie else p.stem,
                    date=sidecar.date if sidecar else None,
                    crew=sidecar.crew if sidecar else "",
                    notes=sidecar.notes if sidecar else "",
                    meta=_json_safe(sidecar.extra) if sidecar else {},
                )
                cfg_name = options.configuration or (
                    sidecar.configuration_name if sidecar else None
                )
                if cfg_name:
                    cfg_row = catalog.find_configuration(s, ac.id, cfg_name)
                    if cfg_row is None and sidecar and isinstance(sidecar.configuration, dict):
                        from ftdb.catalog import CONFIG_FIELDS

                        cfg = sidecar.configuration
                        cfg_row = Configuration(
                            aircraft_id=ac.id,
                            name=cfg_name,
                            **{k: cfg[k] for k in CONFIG_FIELDS if k in cfg},
                        )
                        s.add(cfg_row)
                        s.flush()
                        notes.append(f"configuration {cfg_name!r} created from the sidecar")
                    elif cfg_row is None:
                        notes.append(f"configuration {cfg_name!r} not defined for {ac.name}")
            elif sortie is not None:
                raise IngestError(p, "a flight (sortie) needs an aircraft (--aircraft)")
            version = 1
            if prior is not None:
                version = (
                    s.scalar(select(func.max(Record.version)).where(Record.sha256 == sha)) or 0
                ) + 1
            counts = {
                v: sum(1 for r in results if r.verdict == v) for v in ("pass", "warn", "fail")
            }
            verdict = worst(results) if results else None
            rec = Record(
                flight_id=fl.id if fl is not None else None,
                source_name=p.name,
                source_path=str(p.resolve()),
                format=record.format,
                size_bytes=size,
                sha256=sha,
                version=version,
                reader=record.reader,
                reader_version=record.reader_version,
                profile_name=prof.name if prof else None,
                profile_version=prof.version if prof else None,
                profile_hash=prof.content_hash if prof else None,
                start_time=record.start_time,
                duration=duration,
                status="ok",
                meta=_json_safe(
                    {
                        "reader_metadata": dict(record.metadata),
                        "quality": {"verdict": verdict, **counts},
                        "configuration_id": cfg_row.id if cfg_row is not None else None,
                        "sidecar": str(sc_path) if sc_path else None,
                        "notes": notes,
                    }
                ),
                ingested_by=catalog.user,
            )
            s.add(rec)
            s.flush()
            files: dict[str, Any] = {}
            for out in outs:
                rf = RecordFile(
                    record_id=rec.id,
                    group=out.name,
                    sample_rate=out.rate_hz,
                    n_samples=out.stored.n_rows,
                    t_first_ns=out.stored.t_first_ns,
                    t_last_ns=out.stored.t_last_ns,
                    path=out.stored.path,
                    sha256=out.stored.sha256,
                    size_bytes=out.stored.size_bytes,
                )
                s.add(rf)
                files[out.name] = rf
            s.flush()
            chan_rows = []
            chan_group: dict[str, str] = {}
            for out in outs:
                for name, (cp, acc) in out.channels.items():
                    st = acc.stats()
                    rate = out.rate_hz / acc.stride if out.rate_hz else None
                    chan_group[name] = out.name
                    chan_rows.append(
                        {
                            "record_id": rec.id,
                            "file_id": files[out.name].id,
                            "name": name,
                            "source_name": cp.source if cp else "",
                            "unit": cp.unit if cp else _unit_of(name),
                            "source_unit": (cp.source_unit or "") if cp else "",
                            "sample_rate": rate,
                            "derived": cp is None,
                            "n_samples": st["n_samples"] if options.checks else out.stored.n_rows,
                            "n_nan": st["n_nan"] if options.checks else 0,
                            "minimum": _finite(st["min"]) if options.checks else None,
                            "maximum": _finite(st["max"]) if options.checks else None,
                            "mean": _finite(st["mean"]) if options.checks else None,
                            "std": _finite(st["std"]) if options.checks else None,
                        }
                    )
            s.execute(insert(Channel), chan_rows)
            if results:
                s.execute(
                    insert(CheckRow),
                    [
                        {
                            "record_id": rec.id,
                            "maneuver_id": None,
                            "name": r.name,
                            "channel": r.channel,
                            "verdict": r.verdict,
                            "figures": _json_safe({**r.figures, "group": r.group}),
                            "message": r.message,
                        }
                        for r in results
                    ],
                )
            ctx = IngestContext(
                catalog=catalog,
                session=s,
                path=p,
                record=rec,
                flight=fl,
                aircraft=ac,
                configuration=cfg_row,
                profile=prof,
                sidecar=sidecar,
                options=options,
                files=files,
                channels=chan_group,
            )
            for name, step in list(POST_INGEST_STEPS):
                if options.runs_step(name):
                    step(ctx)
            notes.extend(ctx.notes)
            results.extend(ctx.extra_checks)
            if ctx.notes:
                rec.meta = {**rec.meta, "notes": list(notes)}
            catalog.audit(
                s,
                "record",
                rec.id,
                "ingest",
                {"source": p.name, "sha256": sha, "version": version, "files": len(files)},
            )
            record_id = rec.id
    except CatalogError as exc:
        _discard(catalog, written)
        raise IngestError(p, str(exc)) from None
    except BaseException:
        _discard(catalog, written)
        raise
    counts = {v: sum(1 for r in results if r.verdict == v) for v in ("pass", "warn", "fail")}
    report(1.0, "done")
    return IngestResult(
        str(p),
        "ingested",
        record_id=record_id,
        version=version,
        sha256=sha,
        format=record.format,
        channels=sum(len(o.channels) for o in outs),
        derived=len(derived_names),
        duration_s=duration,
        checks=counts,
        verdict=worst(results) if results else None,
        elapsed_s=time.perf_counter() - t_start,
        notes=tuple(notes),
        check_results=tuple(results),
    )


def _unit_of(name: str) -> str:
    from ftdb.vocab import CHANNELS_BY_NAME

    ch = CHANNELS_BY_NAME.get(name)
    return ch.unit if ch else ""


def _finite(x: Any) -> float | None:
    return float(x) if x is not None and math.isfinite(x) else None


def _discard(catalog: Any, keys: list[str]) -> None:
    """Delete store files this ingest wrote, unless a committed row references them."""
    if not keys:
        return
    try:
        from sqlalchemy import select

        from ftdb.models import RecordFile

        with catalog.session() as s:
            used = set(s.scalars(select(RecordFile.path).where(RecordFile.path.in_(keys))))
        for k in keys:
            if k not in used and catalog.store.exists(k):
                catalog.store.delete(k)
    except Exception:  # noqa: BLE001 - clean-up is best effort; gc removes what is left
        pass


def ingest_paths(
    catalog: Any,
    paths: Iterable[str | Path],
    *,
    aircraft: str | int | None = None,
    flight: str | None = None,
    profile: str | Path | Profile | None = None,
    config: Mapping[str, Any] | None = None,
    force: bool = False,
    fmt: str | None = None,
    progress: ProgressCallback | None = None,
) -> list[IngestResult]:
    """Ingest files and folders (recursive); a bad file gives a ``failed`` result, the rest go on.

    A folder named that does not exist is a failed result too.
    """
    results: list[IngestResult] = []
    for f in iter_files(paths):
        t0 = time.perf_counter()
        try:
            results.append(
                ingest_path(
                    catalog,
                    f,
                    aircraft=aircraft,
                    flight=flight,
                    profile=profile,
                    config=config,
                    force=force,
                    fmt=fmt,
                    progress=progress,
                )
            )
        except ReaderError as exc:
            results.append(
                IngestResult(str(f), "failed", error=str(exc), elapsed_s=time.perf_counter() - t0)
            )
        except Exception as exc:  # noqa: BLE001 - report and go on with the next file
            msg = " ".join(str(exc).split()) or type(exc).__name__
            results.append(
                IngestResult(
                    str(f),
                    "failed",
                    error=f"{f}: {type(exc).__name__}: {msg}",
                    elapsed_s=time.perf_counter() - t0,
                )
            )
    return results
