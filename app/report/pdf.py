"""Print a report's HTML file to PDF with headless Chromium (Playwright's ``page.pdf``).

Chromium is taken from ``FTDB_CHROMIUM`` (default ``/usr/bin/chromium``); nothing is
downloaded, and the page may load nothing but itself: any other request is aborted and
refuses the PDF.
"""

from __future__ import annotations

import os
from pathlib import Path

from ftdb.catalog import CatalogError, RequestError

ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking",
        "--disable-component-update", "--disable-sync", "--no-first-run"]  # fmt: skip

STATE_JS = "() => [document.body.dataset.ready, document.body.dataset.error]"
MARGIN = {"top": "12mm", "bottom": "12mm", "left": "10mm", "right": "10mm"}

#: How long the page may take to draw its figures [ms].
TIMEOUT_MS = 60_000


def chromium() -> Path:
    """The Chromium executable reports print with."""
    return Path(os.environ.get("FTDB_CHROMIUM", "/usr/bin/chromium"))


def missing_reason() -> str | None:
    """Why no PDF can be printed here (one line saying how to fix it), or None."""
    exe = chromium()
    if not exe.exists():
        return (
            f"no PDF: Chromium not found at {exe}; install it (apt-get install chromium) "
            "or set FTDB_CHROMIUM to its path, or pass --no-pdf"
        )
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        return "no PDF: the playwright package is missing (pip install playwright)"
    return None


def print_pdf(html_path: Path, pdf_path: Path) -> list[str]:
    """Print ``html_path`` to ``pdf_path`` (A4, backgrounds) once its figures are drawn;
    returns the URLs the page tried to load beyond itself (refused: RequestError). The PDF
    is written to a temporary name and renamed, so a failure leaves no half file."""
    reason = missing_reason()
    if reason:
        raise RequestError(reason)
    from playwright.sync_api import sync_playwright

    url = html_path.resolve().as_uri()
    foreign: list[str] = []

    def guard(route: object) -> None:
        req = route.request  # type: ignore[attr-defined]
        if req.url == url or req.url.startswith("data:"):
            route.continue_()  # type: ignore[attr-defined]
        else:
            foreign.append(req.url)
            route.abort()  # type: ignore[attr-defined]

    tmp = pdf_path.with_name(pdf_path.name + ".part")
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=str(chromium()), headless=True, args=ARGS)
        try:
            page = browser.new_page()
            page.route("**/*", guard)
            page.goto(url, wait_until="load", timeout=TIMEOUT_MS)
            page.wait_for_function("() => document.body.dataset.ready", timeout=TIMEOUT_MS)
            state = page.evaluate(STATE_JS)
            if state[0] != "1":
                raise CatalogError(f"{html_path}: the figures did not draw: {state[1]}")
            if foreign:
                raise RequestError(f"{html_path}: the page asked for {foreign[0]}; not printed")
            page.pdf(path=str(tmp), format="A4", print_background=True, margin=MARGIN)
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise
        finally:
            browser.close()
    tmp.replace(pdf_path)
    return foreign
