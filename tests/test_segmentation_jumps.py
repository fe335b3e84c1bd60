"""Records whose time base jumps (maneuvers recorded apart, concatenated in one file): the
``gaps`` check reports the segments, the record keeps them (``ftdb.store.record_segments``)
and segmentation never makes a maneuver across a jump.

Truth: a jet sortie flown by ``ftdb.sim.fly_sortie`` (demo sensor errors, seeded) with a
3211 and an aileron doublet; the file keeps the first maneuver's trim and input and is cut
0.5 s before that maneuver's simulated end (its free response runs into the cut), then jumps
to the trim before the second maneuver. Times are exact (the CSV keeps 3 decimals of
seconds), so segment times are compared within one sample (0.02 s).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from sqlalchemy import select

from ftdb.models import CheckResult, Maneuver, Record
from ftdb.runs import maneuver_data
from ftdb.sim import Leg, SortiePlan, demo_sensors, fly_sortie
from ftdb.sim.definition import aircraft_toml
from ftdb.sim.demo import write_csv
from ftdb.sim.fleet import get_aircraft
from ftdb.store import record_segments, segments_of, segments_within
from ingest.pipeline import ingest_path
from ingest.quality import Thresholds, TimeChecks, check_time
from ingest.segmentation.segment import segment
from ingest.segmentation.step import detect_record

DT = 0.02  # s, the sortie's fast rate (50 Hz)


@pytest.fixture(scope="module")
def sortie():
    plan = SortiePlan("SEG-JUMP", (Leg(6000.0, 190.0, "clean", ("short_period_3211",
                                                                "aileron_doublet")),))  # fmt: skip
    return fly_sortie("ftdb-jet", plan, seed=41, sensors=demo_sensors("ftdb-jet"))


def _pieces(res) -> list[tuple[float, float]]:
    """The two kept stretches [s]: the first maneuver cut during its free response, then the
    second from 10 s of trim before it to the record end."""
    m1, m2 = res.maneuvers
    return [(max(0.0, m1.t_start - 10.0), m1.t_end - 0.5), (m2.t_start - 10.0, float(res.t[-1]))]


def _keep(t: np.ndarray, pieces) -> np.ndarray:
    return np.any([(t >= a - 1e-9) & (t <= b + 1e-9) for a, b in pieces], axis=0)


def test_time_checks_report_segments_and_chunks_agree() -> None:
    """Two jumps (30 s and 12.5 s) and a 0.1 s dropout: three segments, warn, their times; the
    same in any chunking; a dropout losing over 1 % of the segments' time still fails."""
    t = np.concatenate([np.arange(0, 1000), np.arange(4000, 6000), np.arange(7250, 8000)])
    t = np.delete(t, np.arange(1500, 1510))  # 0.1 s dropout inside the second segment
    t_ns = (t * 10_000_000).astype(np.int64)  # 100 Hz
    gaps = {r.name: r for r in check_time(t_ns)}["gaps"]
    assert gaps.verdict == "warn", gaps.message
    f = gaps.figures
    assert f["n_segments"] == 3 and f["n_gaps"] == 3
    assert f["segments_s"] == [[0.0, 9.99], [40.0, 59.99], [72.5, 79.99]]
    assert f["time_between_segments_s"] == pytest.approx(30.01 + 12.51, abs=1e-9)
    assert f["time_lost_s"] == pytest.approx(0.10, abs=1e-9)  # the dropout only
    assert "3 segments" in gaps.message and "40-59.99 s" in gaps.message
    for chunk in (1, 7, 1000, 1490):
        acc = TimeChecks()
        for i in range(0, len(t_ns), chunk):
            acc.update(t_ns[i : i + chunk])
        assert acc.segments_ns() == [(0, 9_990_000_000), (40 * 10**9, 59_990_000_000),
                                     (72_500_000_000, 79_990_000_000)], chunk  # fmt: skip
        assert {r.name: r for r in acc.results()}["gaps"].figures == f
    lossy = np.delete(t_ns, np.arange(1200, 1300))  # 1 s of 32.5 s: a jump over 1 s, then 3 %
    assert {r.name: r for r in check_time(lossy)}["gaps"].figures["n_segments"] == 4
    short = np.delete(t_ns, np.arange(1200, 1280))  # 0.8 s: a gap, not a jump: 2.4 % lost
    res = {r.name: r for r in check_time(short, thresholds=Thresholds())}["gaps"]
    assert res.verdict == "fail" and res.figures["n_segments"] == 3


def test_segment_never_spans_a_jump(sortie) -> None:
    t, ch = sortie.measured["fast"]
    keep = _keep(t, _pieces(sortie))
    tk = t[keep]
    chk = {c: np.asarray(v)[keep] for c, v in ch.items()}
    (a1, b1), (a2, _b2) = _pieces(sortie)
    m1, m2 = sortie.maneuvers
    for segs in (None, [(a1, b1), (a2, float(tk[-1]))]):  # found from t, or given
        seg = segment(tk, chk, segments=segs)
        assert [d.type for d in seg.maneuvers] == [m1.maneuver_type, m2.maneuver_type]
        assert not any(d.t_start < a2 and d.t_end > b1 for d in seg.maneuvers)
        d1, d2 = seg.maneuvers
        assert abs(d1.t_start - m1.t_start) <= 1.0 and d1.t_end <= b1 + 1e-9
        assert abs(d2.t_start - m2.t_start) <= 1.0 and abs(d2.t_end - m2.t_end) <= 1.0
        assert any("2 segments" in n for n in seg.notes)


def test_ingested_file_keeps_segments_apart(catalog, sortie, tmp_path: Path) -> None:
    folder = tmp_path / "jump"
    folder.mkdir()
    (folder / "ftdb-jet.toml").write_text(aircraft_toml(get_aircraft("ftdb-jet")))
    whole = folder / "whole.csv"
    write_csv(whole, sortie, "ftdb-jet")
    lines = whole.read_text().splitlines(keepends=True)
    pieces = _pieces(sortie)
    times = np.array([float(x.split(",", 1)[0]) for x in lines[2:]])
    body = [x for x, k in zip(lines[2:], _keep(times, pieces), strict=True) if k]
    csv = folder / "SEG-JUMP.csv"
    csv.write_text("".join(lines[:2] + body))
    whole.unlink()
    side = {"aircraft": "ftdb-jet", "sortie": "SEG-JUMP", "configuration": "clean"}
    (folder / "SEG-JUMP.flight.json").write_text(json.dumps(side))
    catalog.add_aircraft_file(folder / "ftdb-jet.toml")
    res = ingest_path(catalog, csv)
    assert res.status == "ingested"
    segs = record_segments(catalog, res.record_id)
    assert len(segs) == 2
    for (a, b), (ta, tb) in zip(segs, pieces, strict=True):
        assert abs(a - ta) <= DT and abs(b - tb) <= DT, (segs, pieces)
    with catalog.session() as s:
        gaps = s.scalars(
            select(CheckResult).where(
                CheckResult.record_id == res.record_id, CheckResult.name == "gaps"
            )
        ).all()
        fast = next(g for g in gaps if g.figures.get("group") == "main")  # the 50 Hz group
        rows = s.scalars(
            select(Maneuver).where(Maneuver.record_id == res.record_id).order_by(Maneuver.t_start)
        ).all()
        spans = [(m.t_start, m.t_end, m.type) for m in rows]
        rec = s.get(Record, res.record_id)
        assert segments_of(rec.meta, rec.duration) == segs
    assert fast.verdict == "warn" and fast.figures["n_segments"] == 2, fast.message
    assert "2 segments" in fast.message
    m1, m2 = sortie.maneuvers
    assert [x[2] for x in spans] == [m1.maneuver_type, m2.maneuver_type], spans
    for t0, t1, _ in spans:  # each inside one segment
        assert len(segments_within(segs, t0, t1)) == 1, (t0, t1, segs)
    assert segments_within(segs, segs[0][0], segs[1][1]) == segs
    # a job sees the segments inside its maneuver's window (here: one each)
    for m in rows:
        info = maneuver_data(catalog, m.id, ["q"], pad=60.0).info
        assert info["segments"] == segments_within(segs, m.t_start - 60.0, m.t_end + 60.0)
        assert info["segments"] == record_segments(catalog, res.record_id, m.t_start - 60.0,
                                                   m.t_end + 60.0)  # fmt: skip
    assert len(info["segments"]) == 2  # the second maneuver's padded window reaches back
    # re-detection reads the stored segments alike
    again = detect_record(catalog, res.record_id, replace=True)
    assert [(m["t_start"], m["t_end"]) for m in again.maneuvers] == [x[:2] for x in spans]


def test_records_without_stored_segments_are_one_segment() -> None:
    assert segments_of({"notes": []}, 12.5) == [(0.0, 12.5)]
    assert segments_of(None, None) == [(0.0, 0.0)]
    assert segments_of({"segments": [[0.0, 1.0], [5.0, 6.0]]}, 6.0) == [(0.0, 1.0), (5.0, 6.0)]
