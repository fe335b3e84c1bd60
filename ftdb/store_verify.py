"""`ftdb store verify`: every store file the catalog points to, checked, with what it affects.

Each file is read whole and its SHA-256 compared with its content address (and with
``record_files.sha256``/``size_bytes`` for a record's files), or, ``quick``, only its size and
Parquet footer. A problem is reported once per file with every catalog row that points to it:
the record (and its group), the analysis runs that read that record, a run's fit file, a
polar's points, a check's signals.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

from sqlalchemy import select

from ftdb.catalog import RequestError
from ftdb.models import AnalysisRun, CheckResult, DragPolar, Record, RecordFile, RunInput
from ftdb.store_integrity import StoreIntegrityError


@dataclass(frozen=True)
class FileProblem:
    """One damaged, unreadable or missing file and the catalog rows it affects."""

    key: str
    problem: str
    detail: str
    affects: tuple[str, ...]

    def line(self) -> str:
        """One line: what, which file, why, what it affects."""
        return f"{self.problem} {self.key}: {self.detail}; affects {', '.join(self.affects)}"


@dataclass
class VerifyReport:
    """What ``verify_store`` checked and found."""

    mode: str
    checked: int = 0
    bytes: int = 0
    seconds: float = 0.0
    problems: list[FileProblem] = field(default_factory=list)
    unreferenced: int = 0

    @property
    def ok(self) -> bool:
        return not self.problems

    def as_dict(self) -> dict[str, Any]:
        return {
            "mode": self.mode,
            "checked": self.checked,
            "bytes": self.bytes,
            "seconds": round(self.seconds, 3),
            "unreferenced": self.unreferenced,
            "problems": [p.__dict__ | {"affects": list(p.affects)} for p in self.problems],
        }


@dataclass
class _Ref:
    affects: list[str] = field(default_factory=list)
    size: int | None = None
    sha256: str | None = None


def store_references(catalog: Any, records: Iterable[int] | None = None) -> dict[str, _Ref]:
    """Store key -> the catalog rows pointing to it (with the size and hash a record file has
    in the catalog); ``records``: only those records' files, checks and the runs that read
    them, else everything."""
    recs = None if records is None else sorted(set(records))
    refs: dict[str, _Ref] = {}

    def add(key: str | None, what: str) -> _Ref | None:
        if not key:
            return None
        ref = refs.setdefault(key, _Ref())
        ref.affects.append(what)
        return ref

    with catalog.session() as s:
        used_by: dict[int, list[int]] = {}
        q = select(RunInput.record_id, RunInput.run_id).where(RunInput.record_id.is_not(None))
        if recs is not None:
            q = q.where(RunInput.record_id.in_(recs))
        for rid, run_id in s.execute(q.distinct()).tuples():
            used_by.setdefault(rid, []).append(run_id)
        q = select(RecordFile.record_id, RecordFile.group, RecordFile.path, RecordFile.size_bytes,
                   RecordFile.sha256)  # fmt: skip
        if recs is not None:
            q = q.where(RecordFile.record_id.in_(recs))
        for rid, group, path, size, sha in s.execute(q.order_by(RecordFile.id)).tuples():
            runs = sorted(used_by.get(rid, []))
            used = f"; read by run(s) {', '.join(map(str, runs))}" if runs else ""
            ref = add(path, f"record {rid} (group {group}{used})")
            if ref is not None:
                ref.size, ref.sha256 = size, sha
        path = CheckResult.figures["store_path"].as_string()
        q = select(CheckResult.id, CheckResult.record_id, path).where(path.is_not(None))
        if recs is not None:
            q = q.where(CheckResult.record_id.in_(recs))
        for cid, rid, key in s.execute(q).tuples():
            add(key, f"check {cid} (record {rid})")
        run_ids = None if recs is None else {r for rs in used_by.values() for r in rs}
        q = select(AnalysisRun.id, AnalysisRun.store_path).where(
            AnalysisRun.store_path.is_not(None)
        )
        if run_ids is not None:
            q = q.where(AnalysisRun.id.in_(run_ids))
        for run_id, key in s.execute(q).tuples():
            add(key, f"run {run_id} (fit time histories)")
        q = select(DragPolar.id, DragPolar.run_id, DragPolar.points_path).where(
            DragPolar.points_path.is_not(None)
        )
        if run_ids is not None:
            q = q.where(DragPolar.run_id.in_(run_ids))
        for pid, run_id, key in s.execute(q).tuples():
            add(key, f"polar {pid} of run {run_id} (points)")
    return refs


def verify_store(
    catalog: Any,
    *,
    records: Iterable[int] | None = None,
    quick: bool = False,
    progress: Callable[[int, int], None] | None = None,
) -> VerifyReport:
    """Check every file the catalog points to (``records``: only what concerns those)."""
    t0 = time.perf_counter()
    if records is not None:
        records = sorted(set(records))
        with catalog.session() as s:
            known = set(s.scalars(select(Record.id).where(Record.id.in_(records))))
        unknown = [str(r) for r in records if r not in known]
        if unknown:
            raise RequestError(f"no record {', '.join(unknown)} (ftdb records list)")
    store = catalog.store
    refs = store_references(catalog, records)
    report = VerifyReport("quick" if quick else "full")
    for i, (key, ref) in enumerate(sorted(refs.items())):
        if progress is not None:
            progress(i, len(refs))
        try:
            report.bytes += store.verify_file(key, quick=quick, size=ref.size)
            if ref.sha256 and not key.endswith(f"{ref.sha256}.parquet"):
                raise StoreIntegrityError(
                    key, "damaged", f"the catalog's sha256 {ref.sha256[:16]}... is not its address"
                )
        except StoreIntegrityError as exc:
            report.problems.append(FileProblem(key, exc.problem, exc.detail, tuple(ref.affects)))
        report.checked += 1
    if records is None:
        report.unreferenced = sum(1 for k in store.keys() if k not in refs)  # noqa: SIM118
    report.seconds = time.perf_counter() - t0
    return report
