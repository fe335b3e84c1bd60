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

Parts: ``ingest.options`` (options, results, errors), ``ingest.identity`` (hash, duplicates),
``ingest.streaming`` (group streaming and derivation), ``ingest.post_steps`` (the step
registry and :class:`IngestContext`); their public names are importable from here.
"""

from __future__ import annotations

import gc
import math
import os
import time
from collections.abc import Callable, Iterable, Mapping
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

from ftdb.permissions import check as check_permission
from ingest import post_steps
from ingest.conventions import aircraft_sign_convention, apply_sign_conventions
from ingest.derived import assumption_checks
from ingest.identity import Duplicate, Identity, hash_file
from ingest.options import (
    CHUNK_ROWS,
    IngestError,
    IngestOptions,
    IngestResult,
    ProgressCallback,
)
from ingest.post_steps import (
    POST_INGEST_STEPS,
    IngestContext,
    PostIngestStep,
    json_safe,
    register_post_ingest_step,
)
from ingest.profiles import Profile, ProfileError, load_profile, plan_mapping
from ingest.quality import CheckResult, Thresholds, worst
from ingest.record import RateGroup, ReaderError
from ingest.sidecar import Sidecar, SidecarError, find_sidecar, read_sidecar
from ingest.streaming import (
    Aux,
    GroupOut,
    affine,
    plan_derived,
    source_groups,
    stream_group,
)

__all__ = [
    "CHUNK_ROWS",
    "POST_INGEST_STEPS",
    "IngestContext",
    "IngestError",
    "IngestOptions",
    "IngestResult",
    "PostIngestStep",
    "ProgressCallback",
    "hash_file",
    "ingest_path",
    "ingest_paths",
    "iter_files",
    "register_post_ingest_step",
]

SIDECAR_SUFFIX = ".flight.json"
# Not data: skipped when walking folders (a file named explicitly is always tried).
SKIP_SUFFIXES = frozenset({".toml", ".json", ".md", ".txt", ".log", ".yaml", ".yml", ".ini"})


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
    identity = Identity(catalog, p, force, hash_pool)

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
        # announced to `ftdb store gc` before the first file is written, until the commit
        with catalog.store_lease(f"ingest {p.name}"):
            return _ingest(
                catalog, p, identity, aircraft, flight, profile, options, fmt, report, t_start
            )
    except Duplicate:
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
    identity: Identity,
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
    ac_ref = aircraft if aircraft is not None else (sidecar.aircraft if sidecar else None)
    try:
        plan, signs = apply_sign_conventions(plan, prof, aircraft_sign_convention(catalog, ac_ref))
    except ValueError as exc:
        raise IngestError(p, str(exc)) from None

    calm_air = sidecar is not None and sidecar.calm_air
    derivations = plan_derived(plan, prof, calm_air=calm_air) if options.derive else []
    labels = {n: d.label for d in derivations for n in d.outputs}
    derived_names = {n for d in derivations for n in d.outputs}
    produced_in = source_groups(plan, derivations)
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
    aux = Aux()
    outs: list[GroupOut] = []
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
                    aux.capture(n, chunk.time, affine(chunk.values[cps[n].source], cps[n]))
            for n in names:
                aux.finish(n)
        for g in order:
            gd = [d for d in derivations if d.host == g.name]
            out = stream_group(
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
        results.extend(assumption_checks(derivations))
        for out in outs:
            results.extend(out.time_checks.results())
            dt = 1.0 / out.rate_hz if out.rate_hz else None
            for _n, (_cp, acc) in out.channels.items():
                results.extend(acc.results(dt))
    duration = max(((o.stored.t_last_ns - o.stored.t_first_ns) * 1e-9 for o in outs), default=0.0)
    segments = _segments(outs)
    notes = [c.note for c in plan.channels if c.note]
    if plan.missing_optional:
        notes.append(f"optional channels absent: {', '.join(plan.missing_optional)}")

    report(0.95, "committing")
    try:
        with catalog.session() as s:
            ac = None
            fl = None
            cfg_row = None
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
                    meta=json_safe(sidecar.extra) if sidecar else {},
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
                elif len(ac.configurations) == 1:  # the aircraft's only configuration
                    cfg_row = ac.configurations[0]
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
                meta=json_safe(
                    {
                        "reader_metadata": dict(record.metadata),
                        "quality": {"verdict": verdict, **counts},
                        "configuration_id": cfg_row.id if cfg_row is not None else None,
                        "sidecar": str(sc_path) if sc_path else None,
                        "notes": notes,
                        "segments": segments,
                        "sign_convention": signs,
                        "values": sidecar.values if sidecar else {},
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
                            "source_name": cp.source if cp else labels.get(name, ""),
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
                            "figures": json_safe({**r.figures, "group": r.group}),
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
            for name, step in list(post_steps.POST_INGEST_STEPS):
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


def _segments(outs: list[GroupOut]) -> list[list[float]]:
    """The record's segments [[t_first, t_last] s], between the time jumps of its fastest
    group (``ftdb.store.record_segments`` reads them back)."""
    if not outs:
        return []
    host = max(outs, key=lambda o: (o.rate_hz or 0.0, o.stored.n_rows))
    return [[a / 1e9, b / 1e9] for a, b in host.time_checks.segments_ns()]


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
    check_permission(catalog, "ingest")  # a viewer is refused before any file is read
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
