"""Write a report: snapshot -> HTML file (always) -> PDF (when asked and Chromium is here)."""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from app.report import html, pdf


@dataclass
class Written:
    """What a report run wrote: the HTML, the PDF (None when not printed) and why not."""

    html: Path
    pdf: Path | None
    pdf_refused: str | None = None


def file_stem(kind: str, name: str) -> str:
    """``flight-FTJ-001``: the kind and the name with anything but letters, digits, ``.``,
    ``_`` and ``-`` replaced by ``_``."""
    return f"{kind}-{re.sub(r'[^A-Za-z0-9._-]', '_', name)}"


def write_report(snap: dict[str, Any], out: Path, stem: str, *, with_pdf: bool = True) -> Written:
    """Write ``out/stem.html`` (atomically) and, with ``with_pdf``, ``out/stem.pdf``. Without
    Chromium the HTML is written and ``pdf_refused`` says how to get the PDF."""
    out.mkdir(parents=True, exist_ok=True)
    page = out / f"{stem}.html"
    tmp = page.with_name(page.name + ".part")
    tmp.write_text(html.render(snap), encoding="utf-8")
    tmp.replace(page)
    if not with_pdf:
        return Written(page, None)
    reason = pdf.missing_reason()
    if reason:
        return Written(page, None, reason)
    target = out / f"{stem}.pdf"
    pdf.print_pdf(page, target)
    return Written(page, target)
