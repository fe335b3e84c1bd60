"""The dashboard in a real browser (Playwright driving Debian's headless Chromium): start
``ftdb app`` on a catalog, wait until a page has finished its script run, time page loads and
take the screenshots of docs/dashboard.md.

    python -m app.dashboard.browse shots OUT_DIR   # on the catalog of the current settings

``benchmarks/app.py`` times page loads with :func:`load_time`. Chromium is taken from
``FTDB_CHROMIUM`` (default ``/usr/bin/chromium``); nothing is downloaded.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

CHROMIUM = Path(os.environ.get("FTDB_CHROMIUM", "/usr/bin/chromium"))
ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking",
        "--disable-component-update", "--disable-sync", "--no-first-run"]  # fmt: skip
SIZE = {"width": 1280, "height": 800}

#: Script state of the app root once a run has finished; no skeleton means tables are drawn.
IDLE_JS = (
    "() => document.querySelector('[data-testid=\"stApp\"]')"
    "?.getAttribute('data-test-script-state') === 'notRunning'"
    " && !document.querySelector('[data-testid=\"stSkeleton\"]')"
)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@contextlib.contextmanager
def serve(url: str, data: str, *, user: str | None = None, log: Path | None = None,
          cwd: Path | None = None, timeout: float = 90.0) -> Iterator[str]:  # fmt: skip
    """``ftdb app`` on the catalog ``url`` / store ``data`` on a free port, in its own process
    group (stopped on exit), as FTDB_USER ``user`` (None: the OS login); yields the base URL
    once the server answers its health check."""
    env = dict(os.environ, FTDB_URL=url, FTDB_DATA=data)
    env.pop("FTDB_CONFIG", None)
    env.pop("FTDB_USER", None)
    if user:
        env["FTDB_USER"] = user
    port = free_port()
    cmd = [sys.executable, "-c", "from app.cli import main; main()", "app", "--port", str(port)]
    out = log.open("w") if log else subprocess.DEVNULL
    repo = Path(__file__).resolve().parents[2]
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(repo), env.get("PYTHONPATH")]))
    proc = subprocess.Popen(cmd, cwd=cwd or repo, env=env, stdout=out, stderr=subprocess.STDOUT,
                            start_new_session=True)  # fmt: skip
    base = f"http://127.0.0.1:{port}"
    try:
        end = time.monotonic() + timeout
        while True:
            if proc.poll() is not None:
                raise RuntimeError(f"ftdb app exited with {proc.returncode}")
            try:
                with urllib.request.urlopen(f"{base}/_stcore/health", timeout=2) as r:
                    if r.status == 200:
                        break
            except OSError:
                if time.monotonic() > end:
                    raise TimeoutError("ftdb app did not come up") from None
                time.sleep(0.3)
        yield base
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGTERM)
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
        if log:
            out.close()  # type: ignore[union-attr]


@contextlib.contextmanager
def browser() -> Iterator[Any]:
    """A headless Chromium page of :data:`SIZE` (Playwright's sync API)."""
    from playwright.sync_api import sync_playwright

    if not CHROMIUM.exists():
        raise FileNotFoundError(f"{CHROMIUM} not found: install chromium or set FTDB_CHROMIUM")
    with sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=str(CHROMIUM), headless=True, args=ARGS)
        try:
            page = b.new_page(viewport=SIZE)
            page.set_default_timeout(60_000)
            yield page
        finally:
            b.close()


def settle(page: Any, timeout_ms: int = 60_000) -> None:
    """Wait until the app has finished its script run and drawn its tables."""
    page.wait_for_timeout(150)
    page.wait_for_function(IDLE_JS, timeout=timeout_ms)
    page.wait_for_timeout(150)
    page.wait_for_function(IDLE_JS, timeout=timeout_ms)


def load_time(page: Any, base: str, path: str) -> float:
    """Seconds from navigating to ``base/path`` (a fresh session) until the page is idle; a
    page that shows a Streamlit exception or an error message is an error."""
    t0 = time.perf_counter()
    page.goto(f"{base}/{path}")
    page.locator("h1").first.wait_for()
    settle(page)
    dt = time.perf_counter() - t0 - 0.3  # less the two fixed waits of settle()
    bad = page.locator('[data-testid="stException"], [data-testid="stAlertContentError"]')
    if bad.count():
        raise RuntimeError(f"{path}: {bad.first.inner_text()[:200]}")
    return dt


def optimise_png(png: bytes) -> bytes:
    """A screenshot as a 256-colour palette PNG (about a third of the size, same look)."""
    from PIL import Image

    img = Image.open(io.BytesIO(png)).convert("RGB")
    out = io.BytesIO()
    img.quantize(colors=256, method=Image.Quantize.MEDIANCUT).save(out, "PNG", optimize=True)
    return out.getvalue()


def screenshot(page: Any, base: str, path: str, out: Path, *, focus: str | None = None,
               tab: str | None = None) -> Path:  # fmt: skip
    """Open ``path``, optionally click ``tab`` (a tab or an option), scroll ``focus`` (a CSS
    selector) to the top of the view, and save a :data:`SIZE` PNG at ``out``."""
    page.goto(f"{base}/{path}")
    page.locator("h1").first.wait_for()
    settle(page)
    if tab:  # a tab or an option of a segmented control
        page.get_by_text(tab, exact=True).first.click()
        settle(page)
    if focus:
        target = page.locator(f"{focus} >> visible=true").first
        target.wait_for()
        target.evaluate("e => e.scrollIntoView({block: 'start'})")
        page.wait_for_timeout(600)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_bytes(optimise_png(page.screenshot()))
    return out


def doc_shots(cat: Any) -> list[tuple[str, str, str | None, str | None]]:
    """(file stem, URL path, focus selector, tab) of the documentation screenshots, with ids
    taken from the catalog (the newest derivative run, a polar run of each method, ...)."""
    from sqlalchemy import func, select

    from ftdb.models import AnalysisRun, DragPolar, Maneuver, RunInput, TestPoint

    plot = ".js-plotly-plot"
    with cat.session() as s:
        mid = s.scalar(select(func.min(RunInput.maneuver_id)))
        m = s.get(Maneuver, mid) if mid else s.scalars(select(Maneuver).limit(1)).first()
        run = s.scalar(
            select(func.max(AnalysisRun.id)).where(
                AnalysisRun.kind == "derivatives", AnalysisRun.store_path.is_not(None)
            )
        )
        polar = dict(
            s.execute(
                select(AnalysisRun.method, func.max(AnalysisRun.id))
                .where(AnalysisRun.id.in_(select(DragPolar.run_id)))
                .group_by(AnalysisRun.method)
            )
            .tuples()
            .all()
        )
        tp = s.scalar(select(func.min(TestPoint.id)))
    shots = [("overview", "", None, None)]
    if m is not None:
        t0, t1 = max(m.t_start - 60.0, 0.0), m.t_end + 60.0
        shots += [
            ("flights", f"flights?record={m.record_id}&t0={t0:.0f}&t1={t1:.0f}", plot, None),
            ("maneuvers", f"maneuvers?maneuver={m.id}", None, None),
        ]
    shots += [("checks", "checks", None, None)]
    if run:
        fit = 'h3:has-text("Measured and model outputs")'
        shots += [("estimates", f"estimates?run={run}", None, None),
                  ("estimates-fit", f"estimates?run={run}", fit, None),
                  ("estimates-residuals", f"estimates?run={run}", fit,
                   "Residual diagnostics")]  # fmt: skip
    shots += [(f"polars-{k}", f"polars?run={v}", plot, None) for k, v in sorted(polar.items())]
    shots += [("aero", "aero", None, None), ("design", "design", None, None),
              ("testpoints", f"testpoints?test_point={tp}" if tp else "testpoints", None, None),
              ("ingest", "ingest", None, None)]  # fmt: skip
    return shots


def main(argv: Sequence[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    p = sub.add_parser("shots", help="screenshots of every page (1280x800 PNG) into OUT_DIR")
    p.add_argument("out", type=Path)
    p.add_argument("--only", nargs="*", default=None, help="file stems to make (default: all)")
    args = ap.parse_args(argv)
    from ftdb.catalog import Catalog
    from ftdb.settings import load_settings

    settings = load_settings()
    cat = Catalog.open(url=settings.url, data=settings.data)
    shots = [x for x in doc_shots(cat) if not args.only or x[0] in args.only]
    cat.close()
    with serve(settings.url, settings.data) as base, browser() as page:
        for stem, path, focus, tab in shots:
            out = screenshot(page, base, path, args.out / f"{stem}.png", focus=focus, tab=tab)
            print(f"{out} ({out.stat().st_size // 1024} KiB): /{path}")


if __name__ == "__main__":
    main()
