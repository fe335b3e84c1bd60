"""Group streaming: each rate group read in chunks, mapped to canonical names and SI,
derived channels computed (air data, CG flow angles), quality-checked and written to its
store file (the write of one chunk overlaps the checks of the next)."""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ingest.derived import Derivation, compute, plan_for_groups
from ingest.profiles import MappingPlan, Profile
from ingest.profiles.mapping import ChannelPlan
from ingest.quality import BlockChecks, ChannelChecks, Thresholds, TimeChecks
from ingest.record import RateGroup

if TYPE_CHECKING:
    from ingest.identity import Identity
    from ingest.options import IngestOptions


_END = object()


def prefetch(chunks: Iterator[Any], pool: ThreadPoolExecutor) -> Iterator[Any]:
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


def _pos(profile: Profile | None, sensor: str) -> tuple[float, float, float] | None:
    return profile.position(sensor) if profile is not None else None


# ------------------------------------------------------------------------- derived plans


def plan_derived(
    plan: MappingPlan, profile: Profile | None, *, calm_air: bool = False
) -> list[Derivation]:
    """The derivations of ``ingest.derived`` for the mapped channels of ``plan``."""
    return plan_for_groups({c.target: c.group for c in plan.mapped}, calm_air=calm_air)


# ----------------------------------------------------------------------- group streaming


@dataclass
class GroupOut:
    name: str
    stored: Any
    rate_hz: float | None
    channels: dict[str, tuple[ChannelPlan | None, ChannelChecks]]
    time_checks: TimeChecks


class Aux:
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


class Hold:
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


def affine(x: np.ndarray, cp: ChannelPlan) -> np.ndarray:
    if cp.identity:
        return x if x.dtype == np.float64 else x.astype(np.float64)
    y = np.multiply(x, cp.scale, dtype=np.float64)
    if cp.offset:
        y += cp.offset
    return y


def _derive(
    d: Derivation,
    t: np.ndarray,
    cols: dict[str, np.ndarray],
    aux: Aux,
    profile: Profile | None,
    hold: Hold,
) -> dict[str, np.ndarray]:
    def get(canon: str) -> np.ndarray:
        where, name = d.inputs[canon]
        if where == "aux":
            return aux.at(name, t)
        if where == "local":
            return hold.fill(name, t, cols[name])
        return cols[name]

    return compute(d, get, lambda sensor: _pos(profile, sensor))


def stream_group(
    group: RateGroup,
    plans: list[ChannelPlan],
    derivations: list[Derivation],
    capture: set[str],
    aux: Aux,
    store: Any,
    profile: Profile | None,
    options: IngestOptions,
    thresholds: Thresholds,
    on_rows: Callable[[int], None],
    pool: ThreadPoolExecutor,
    read_pool: ThreadPoolExecutor,
    identity: Identity,
) -> GroupOut:
    """Stream one group: read (one chunk ahead in ``read_pool``), map, derive, check, and
    write (in ``pool``, overlapping the checks of the same chunk) its store file."""
    import pyarrow as pa

    from ftdb.store import ChannelMeta, arrow_array, make_schema

    derived_names = [n for d in derivations for n in d.outputs]
    labels = {n: d.label for d in derivations for n in d.outputs}
    metas: dict[str, ChannelMeta] = {}
    for cp in plans:
        metas[cp.target] = ChannelMeta(
            unit=cp.unit, source_name=cp.source, source_unit=cp.source_unit or "", derived=False
        )
    from ftdb.vocab import CHANNELS_BY_NAME

    for n in derived_names:
        metas[n] = ChannelMeta(unit=CHANNELS_BY_NAME[n].unit, source_name=labels[n], derived=True)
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
    hold = Hold()
    pending: Future | None = None
    chunks = prefetch(iter(group.iter_chunks(options.chunk_rows)), read_pool)
    try:
        for chunk in chunks:
            t = np.asarray(chunk.time, dtype=np.int64)
            cols: dict[str, np.ndarray] = {}
            for cp in plans:
                cols[cp.target] = affine(np.asarray(chunk.values[cp.source]), cp)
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
                block.update([cols[n] for n in checks], t)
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
    return GroupOut(group.name, stored, tchk.rate_hz, checks, tchk)


def source_groups(plan: MappingPlan, derivations: list[Derivation]) -> dict[str, str]:
    src = {c.target: c.group for c in plan.mapped}
    for d in derivations:
        for o in d.outputs:
            src.setdefault(o, d.host)
    return src
