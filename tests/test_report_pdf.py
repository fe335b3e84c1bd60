"""Flight and campaign reports on the quick demo catalog: the PDF printed by headless Chromium,
read back with pypdf (every section, numbers equal to the catalog's), page 1 rendered by
poppler's pdftoppm, user text escaped, nothing loaded from the network."""

from __future__ import annotations

import re
import shutil
import struct
import subprocess
import unicodedata
from dataclasses import dataclass
from pathlib import Path

import pytest
from sqlalchemy import func, select, update

from app.report import data, html, pdf
from app.report.write import file_stem, write_report
from ftdb.catalog import Catalog, RequestError
from ftdb.models import Aircraft, AnalysisRun, CheckResult, Flight, Maneuver, Record, RunInput
from ftdb.reviews import add_review
from ftdb.runs import run_summary
from ftdb.settings import load_settings
from ftdb.testpoints import coverage, coverage_summary
from ftdb.users import add_user
from tests.cli_run import run_cli

EVIL = '<script>alert("x")</script><img src=x onerror=alert(1)>'
REVIEWER = "reviewer2"

needs_chromium = pytest.mark.skipif(
    pdf.missing_reason() is not None, reason=pdf.missing_reason() or ""
)


@dataclass
class Reported:
    url: str
    data: str
    sortie: str
    campaign: str
    accepted: int
    rejected: int
    out: Path


def _text(path: Path) -> str:
    from pypdf import PdfReader

    # NFKC: Chromium's PDF keeps ligatures ("ﬂown"), pypdf gives them as one character
    return unicodedata.normalize("NFKC", "\n".join(p.extract_text() for p in PdfReader(path).pages))


def prepare(src_db: Path, src_store: str, root: Path) -> Reported:
    """Copy a catalog to ``root``, have a second person accept a finished derivatives run and
    reject another run of the same flight (with a malicious comment), put a malicious note on
    the flight, and write the flight's report (PDF when Chromium is here)."""
    shutil.copy(src_db, root / "catalog.db")
    shutil.copytree(src_store, root / "store")
    url, store = f"sqlite:///{(root / 'catalog.db').as_posix()}", (root / "store").as_posix()
    cat = Catalog(load_settings(url=url, data=store))
    add_user(cat, REVIEWER, "reviewer")
    with cat.session() as s:
        runs = s.execute(
            select(AnalysisRun.id, AnalysisRun.kind, AnalysisRun.status, Maneuver.flight_id)
            .join(RunInput, RunInput.run_id == AnalysisRun.id)
            .join(Maneuver, Maneuver.id == RunInput.maneuver_id)
            .where(Maneuver.test_point_id.is_not(None))
            .order_by(AnalysisRun.id)
        ).all()
        done = [r for r in runs if r.kind == "derivatives" and r.status == "done"]
        assert done, runs
        accepted, flight_id = done[0].id, done[0].flight_id
        others = [r.id for r in runs if r.flight_id == flight_id and r.id != accepted]
        assert others, runs
        rejected = others[0]
        s.execute(update(Flight).where(Flight.id == flight_id).values(notes=EVIL))
        sortie = s.get(Flight, flight_id).sortie
    add_review(cat, accepted, "accepted", "fits well", user=REVIEWER)
    add_review(cat, rejected, "rejected", EVIL, user=REVIEWER)
    snap = data.flight_snapshot(cat, sortie)
    campaign = snap["coverage"][0]["campaign"]
    out = root / "out"
    write_report(snap, out, file_stem("flight", sortie), with_pdf=pdf.missing_reason() is None)
    cat.close()
    return Reported(url, store, sortie, campaign, accepted, rejected, out)


@pytest.fixture(scope="module")
def reported(demo_catalog, tmp_path_factory: pytest.TempPathFactory) -> Reported:
    """The demo catalog, reviewed and reported (:func:`prepare`)."""
    root = tmp_path_factory.mktemp("report")
    return prepare(demo_catalog.root / "catalog.db", demo_catalog.data, root)


def cat_predicted(cat: Catalog, run_id: int, parameter: str) -> float:
    """The predicted value of a derivative of the run's aircraft (its aircraft file)."""
    with cat.session() as s:
        ac_id = s.get(AnalysisRun, run_id).aircraft_id
        return float(s.get(Aircraft, ac_id).predicted[parameter])


@pytest.fixture
def cat(reported: Reported):
    c = Catalog(load_settings(url=reported.url, data=reported.data))
    yield c
    c.close()


@needs_chromium
def test_pdf_sections_and_numbers_equal_the_catalog(reported: Reported, cat: Catalog) -> None:
    text = _text(reported.out / f"flight-{reported.sortie}.pdf")
    for _, heading in html.SECTIONS:
        assert f"\n{heading}\n" in text, heading
    with cat.session() as s:
        flight_id = s.scalar(select(Flight.id).where(Flight.sortie == reported.sortie))
        n_man = s.scalar(select(func.count()).where(Maneuver.flight_id == flight_id))
    assert f"\n{n_man} maneuvers.\n" in text
    with cat.session() as s:  # verdict counts per check, as in the catalog
        counts = s.execute(
            select(CheckResult.name, CheckResult.verdict, func.count())
            .join(Record, Record.id == CheckResult.record_id)
            .where(Record.flight_id == flight_id)
            .group_by(CheckResult.name, CheckResult.verdict)
        ).all()
    by_check: dict[str, dict[str, int]] = {}
    for name, verdict, n in counts:
        by_check.setdefault(name, {})[verdict] = n
    assert "compatibility" in by_check
    for name, n in by_check.items():
        assert f"\n{name} {n.get('pass', 0)} {n.get('warn', 0)} {n.get('fail', 0)}\n" in text
    run = run_summary(cat, reported.accepted)
    est = next(e for e in run["estimates"] if e["parameter"] == "Cma")
    man = run["inputs"][0]["maneuver_id"]
    pred = cat_predicted(cat, reported.accepted, "Cma")
    row = (f"{reported.accepted} {man} Cma {html.VALUE_FMT.format(est['value'])} "
           f"{html.SE_FMT.format(est['std_error'])} 1/rad "
           f"{html.interval(est['value'], est['std_error'])} {html.VALUE_FMT.format(pred)} "
           f"{html.num((est['value'] - pred) / est['std_error'], '{:.1f}')} accepted")  # fmt: skip
    flat = " ".join(text.split())  # a cell that wraps breaks its row over lines
    assert f" {unicodedata.normalize('NFKC', row)} " in flat, row
    rows = coverage(cat, reported.campaign)
    s = coverage_summary(rows)
    assert s["accepted"] >= 1  # the accepted run's maneuver flew a test point
    assert (f"{len(rows)} test points: {s['planned']} planned, {s['flown']} flown, "
            f"{s['accepted']} accepted, {s['repeat']} repeat.") in text  # fmt: skip
    # who reviewed what: both reviews with the reviewer's name, the malicious text as text
    assert re.search(rf"\n{reported.accepted} run accepted {REVIEWER} fits well", text)
    assert re.search(rf"\n{reported.rejected} run rejected {REVIEWER} <script>alert", text)
    levels = [m for m in run["result"].get("modes", {}).get("levels", {})]
    assert levels and all(name in text for name in levels)


@needs_chromium
def test_page_one_renders_to_png(reported: Reported, tmp_path: Path) -> None:
    if shutil.which("pdftoppm") is None:
        pytest.skip("pdftoppm (poppler-utils) is not installed")
    src = reported.out / f"flight-{reported.sortie}.pdf"
    subprocess.run(["pdftoppm", "-png", "-r", "40", "-f", "1", "-l", "1", "-singlefile",
                    str(src), str(tmp_path / "p1")], check=True, timeout=60)  # fmt: skip
    png = (tmp_path / "p1.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    width, height = struct.unpack(">II", png[16:24])
    assert (width, height) == pytest.approx((331, 468), abs=2)  # A4 at 40 dpi
    image = pytest.importorskip("PIL.Image", reason="Pillow reads the PNG's pixels")
    with image.open(tmp_path / "p1.png") as im:
        dark = sum(im.convert("L").histogram()[:128])
    assert dark > 500  # text was drawn, not a blank page


def test_html_escapes_user_text_and_loads_nothing_external(reported: Reported) -> None:
    page = (reported.out / f"flight-{reported.sortie}.html").read_text(encoding="utf-8")
    assert EVIL not in page and "<img" not in page
    assert html.esc(EVIL) in page
    own = re.sub(r'<script id="plotly-js">.*?</script>', "", page, flags=re.S)
    assert len(own) < len(page) - 1_000_000  # the plotly.js bundle was in the page
    assert not re.search(r"https?://", own)
    assert not re.search(r"<[^>]*\b(src|href)\s*=", own, flags=re.I)  # in a tag
    assert "<link" not in own and "@import" not in own


@needs_chromium
def test_pdf_refused_when_the_page_asks_for_the_network(tmp_path: Path) -> None:
    page = tmp_path / "leak.html"
    page.write_text(
        '<html><body><img src="http://example.invalid/x.png">'
        '<script>document.body.dataset.ready = "1"</script></body></html>'
    )
    with pytest.raises(RequestError, match="asked for http://example.invalid/x.png"):
        pdf.print_pdf(page, tmp_path / "leak.pdf")
    assert not list(tmp_path.glob("leak.pdf*"))


def test_campaign_report_cli_and_missing_chromium(
    reported: Reported, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys
) -> None:
    monkeypatch.setenv("FTDB_URL", reported.url)
    monkeypatch.setenv("FTDB_DATA", reported.data)
    monkeypatch.setenv("FTDB_CHROMIUM", str(tmp_path / "no-chromium"))
    code, out, err = run_cli(capsys, "report", "campaign", reported.campaign, "--out",
                             str(tmp_path))  # fmt: skip
    assert code == 2
    assert err.count("\n") == 1 and "Chromium not found" in err and "--no-pdf" in err
    page = tmp_path / f"{file_stem('campaign', reported.campaign)}.html"
    assert page.is_file() and not list(tmp_path.glob("*.pdf"))
    text = page.read_text(encoding="utf-8")
    cat = Catalog(load_settings(url=reported.url, data=reported.data))
    n_tp = len(coverage(cat, reported.campaign))
    cat.close()
    assert f"{n_tp} test points:" in text and f"Campaign {reported.campaign}" in text
    code, out, err = run_cli(capsys, "report", "flight", "NO-SUCH", "--no-pdf")
    assert code == 2 and reported.sortie in err and "known sorties" in err
