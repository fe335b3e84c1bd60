"""Render a report snapshot (``app.report.data``) as one self-contained HTML page.

Every text from the catalog is escaped (``html.escape``); figures are Plotly JSON in
``<script type="application/json">`` blocks (``<``, ``>``, ``&`` escaped as JSON unicode
escapes) drawn by the plotly.js bundle of the installed plotly package, embedded once:
the page loads nothing from the network. Numbers are SI as stored; units are in the headers.
When every figure is drawn the body gets ``data-ready="1"`` (``data-ready="error"`` and
``data-error`` when drawing failed): ``app.report.pdf`` waits for it.
"""

from __future__ import annotations

import html
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from app.report import figures

#: Section ids and headings, in page order (tests check every heading is in the PDF).
SECTIONS = (
    ("summary", "Flight summary"),
    ("maneuvers", "Maneuvers and conditions"),
    ("checks", "Quality and compatibility checks"),
    ("estimates", "Estimates against predicted"),
    ("polars", "Drag polars"),
    ("coverage", "Test point coverage"),
    ("handling", "Handling qualities"),
    ("reviews", "Reviews"),
)

#: Printed formats of an estimate's value and standard error.
VALUE_FMT = "{:.5g}"
SE_FMT = "{:.3g}"

CSS = """
body { font-family: "DejaVu Sans", Arial, sans-serif; font-size: 10pt; margin: 1.5em; }
h1 { font-size: 18pt; margin-bottom: 0.2em; } h2 { font-size: 13pt; margin-top: 1.4em;
  border-bottom: 1px solid #888; break-after: avoid; } h3 { font-size: 11pt; }
table { border-collapse: collapse; margin: 0.5em 0; font-size: 8.5pt; }
th, td { border: 1px solid #bbb; padding: 2px 5px; text-align: left; vertical-align: top; }
th { background: #eee; } td.n { text-align: right; font-variant-numeric: tabular-nums; }
tr { break-inside: avoid; } .fig { break-inside: avoid; margin: 0.5em 0; }
.meta { color: #555; } .empty { color: #777; font-style: italic; }
.v-pass { color: #1a7f37; } .v-warn { color: #b35900; } .v-fail { color: #c62828; }
@page { size: A4; margin: 12mm; }
"""

DRAW_JS = """
(async () => {
  const jobs = [];
  for (const d of document.querySelectorAll("div.fig")) {
    const s = JSON.parse(document.getElementById(d.dataset.spec).textContent);
    jobs.push(Plotly.newPlot(d, s.data, s.layout, {displayModeBar: false, staticPlot: true}));
  }
  await Promise.all(jobs);
  document.body.dataset.ready = "1";
})().catch((e) => {
  document.body.dataset.error = String(e);
  document.body.dataset.ready = "error";
});
"""


def esc(value: Any) -> str:
    """Text for HTML: escaped, None as an em dash."""
    return "—" if value is None else html.escape(str(value), quote=True)


def num(value: float | None, fmt: str = "{:.4g}") -> str:
    return "—" if value is None else fmt.format(value)


def interval(value: float | None, se: float | None) -> str:
    """``lo … hi``: value ± 2 SE (— without an SE)."""
    if value is None or se is None:
        return "—"
    return f"{value - 2 * se:.4g} … {value + 2 * se:.4g}"


def script_json(text: str) -> str:
    """JSON safe inside a ``<script>`` element (no ``</script>``, no HTML entities)."""
    return (
        text.replace("&", "\\u0026").replace("<", "\\u003c").replace(">", "\\u003e")
        .replace("\u2028", "\\u2028").replace("\u2029", "\\u2029")
    )  # fmt: skip


class Page:
    """Collects the body and the figure specs of one report."""

    def __init__(self) -> None:
        self.parts: list[str] = []
        self.specs: list[str] = []

    def add(self, text: str) -> None:
        self.parts.append(text)

    def figure(self, spec: str | None) -> None:
        if spec is None:
            return
        i = len(self.specs)
        self.specs.append(spec)
        self.add(f'<div class="fig" id="fig-{i}" data-spec="spec-{i}"></div>')

    def table(
        self, headers: Sequence[str], rows: Sequence[Sequence[Any]], numeric: Sequence[int] = ()
    ) -> None:
        """A table; cells are escaped here (give plain text), columns ``numeric`` right."""
        head = "".join(f"<th>{esc(h)}</th>" for h in headers)
        body = []
        for row in rows:
            cells = []
            for i, cell in enumerate(row):
                cls = ' class="n"' if i in numeric else ""
                if isinstance(cell, Verdict):
                    cells.append(f'<td class="v-{esc(cell.text)}">{esc(cell.text)}</td>')
                else:
                    cells.append(f"<td{cls}>{esc(cell)}</td>")
            body.append("<tr>" + "".join(cells) + "</tr>")
        self.add(f"<table><thead><tr>{head}</tr></thead><tbody>{''.join(body)}</tbody></table>")

    def empty(self, text: str) -> None:
        self.add(f'<p class="empty">{esc(text)}</p>')

    def para(self, text: str) -> None:
        self.add(f"<p>{esc(text)}</p>")


class Verdict:
    """A cell shown coloured by verdict (pass / warn / fail)."""

    def __init__(self, text: str) -> None:
        self.text = text


def render(snap: Mapping[str, Any]) -> str:
    """The whole page for a snapshot."""
    import plotly.offline

    page = Page()
    page.add(f"<h1>{esc(snap['title'])}</h1>")
    page.add(
        f'<p class="meta">ftdb {esc(snap["ftdb_version"])} report generated '
        f"{esc(snap['generated_at'])} by {esc(snap['user'])}. Units SI unless stated.</p>"
    )
    for key, heading in SECTIONS:
        page.add(f'<h2 id="{key}">{esc(heading)}</h2>')
        SECTION_RENDERERS[key](page, snap)
    scripts = "".join(
        f'<script type="application/json" id="spec-{i}">{script_json(s)}</script>'
        for i, s in enumerate(page.specs)
    )
    return (
        '<!DOCTYPE html><html lang="en"><head><meta charset="utf-8">'
        f"<title>{esc(snap['title'])}</title><style>{CSS}</style></head><body>"
        + "".join(page.parts)
        + scripts
        + f'<script id="plotly-js">{plotly.offline.get_plotlyjs()}</script>'
        + f"<script>{DRAW_JS}</script></body></html>"
    )


# -- sections ----------------------------------------------------------------------------------
def _summary(page: Page, snap: Mapping[str, Any]) -> None:
    for ac in snap["aircraft"]:
        page.para(
            f"Aircraft {ac['name']}: {ac['type'] or 'type not given'}, registration "
            f"{ac['registration'] or '—'}, handling-qualities class {ac['hq_class']}."
        )
    if not snap["flights"]:
        page.empty("No flight flew this campaign's test points yet.")
        return
    rows = [
        [f["sortie"], f["aircraft"], f["date"], f["crew"], ", ".join(f["configurations"]),
         num(f["duration_s"], "{:.1f}"),
         num(None if f["duration_s"] is None else f["duration_s"] / 60, "{:.1f}"),
         f["records"], f["notes"]]
        for f in snap["flights"]
    ]  # fmt: skip
    page.table(
        ["sortie", "aircraft", "date", "crew", "configurations", "duration [s]",
         "duration [min]", "records", "notes"],
        rows,
        numeric=(5, 6, 7),
    )  # fmt: skip


def _maneuvers(page: Page, snap: Mapping[str, Any]) -> None:
    mans = snap["maneuvers"]
    page.para(f"{len(mans)} maneuvers.")
    if not mans:
        page.empty("No maneuvers: segmentation found none (ftdb maneuvers detect).")
        return
    rows = [
        [m["id"], m["flight"], m["type"], num(m["t_start"], "{:.1f}"), num(m["t_end"], "{:.1f}"),
         num(m["mach"], "{:.3f}"), num(m["altitude"], "{:.0f}"), num(m["vcas"], "{:.1f}"),
         num(m["quality"], "{:.2f}"), m["configuration"], m["test_point"],
         ", ".join(m["quality_flags"])]
        for m in mans
    ]  # fmt: skip
    page.table(
        ["id", "flight", "type", "t0 [s]", "t1 [s]", "Mach", "altitude [m]", "CAS [m/s]",
         "quality", "configuration", "test point", "quality flags"],
        rows,
        numeric=(0, 3, 4, 5, 6, 7, 8),
    )  # fmt: skip


def _figures_text(fig: Mapping[str, Any]) -> str:
    return "; ".join(
        f"{k}={num(v, '{:.4g}') if isinstance(v, float) else v}" for k, v in fig.items()
    )


def _checks(page: Page, snap: Mapping[str, Any]) -> None:
    checks = snap["checks"]
    if not checks["counts"]:
        page.empty("No check results stored for these records.")
        return
    names = sorted({c["name"] for c in checks["counts"]})
    count = {(c["name"], c["verdict"]): c["n"] for c in checks["counts"]}
    page.add("<h3>Verdicts per check</h3>")
    page.table(
        ["check", "pass", "warn", "fail"],
        [[n, *(count.get((n, v), 0) for v in ("pass", "warn", "fail"))] for n in names],
        numeric=(1, 2, 3),
    )
    page.add("<h3>Compatibility checks and every check that did not pass</h3>")
    rows = [
        [c["record"], c["maneuver_id"], c["name"], c["channel"], Verdict(c["verdict"]),
         c["message"], _figures_text(c["figures"])]
        for c in checks["items"]
    ]  # fmt: skip
    if rows:
        page.table(["record", "maneuver", "check", "channel", "verdict", "message", "figures"],
                   rows, numeric=(1,))  # fmt: skip
    else:
        page.empty("Every check passed; no compatibility check was run.")


def _estimates(page: Page, snap: Mapping[str, Any]) -> None:
    ests = [e for e in snap["estimates"] if e["kind"] != "polar"]
    runs = snap["runs"]
    if runs:
        page.add("<h3>Analysis runs</h3>")
        page.table(
            ["run", "kind", "model", "method", "status", "maneuvers", "review", "by", "error"],
            [[r["id"], r["kind"], r["model"], r["method"], Verdict(r["status"]),
              ", ".join(map(str, r["maneuvers"])), r["review"] or "not reviewed",
              r["created_by"], r["error"]] for r in runs],
            numeric=(0,),
        )  # fmt: skip
    if not ests:
        page.empty("No derivative estimates (ftdb analyze derivatives).")
        return
    for axis in ("longitudinal", "lateral-directional"):
        sub = [e for e in ests if e["axis"] == axis]
        if not sub:
            continue
        page.add(f"<h3>{esc(axis.capitalize())}</h3>")
        page.table(
            ["run", "maneuver", "parameter", "estimate", "SE", "unit", "±2σ interval",
             "predicted", "(est − pred)/SE", "review"],
            [[e["run_id"], e["maneuver_id"], e["parameter"], num(e["value"], VALUE_FMT),
              num(e["std_error"], SE_FMT), e["unit"], interval(e["value"], e["std_error"]),
              num(e["predicted"], VALUE_FMT), num(e["z"], "{:.1f}"), e["review"] or "—"]
             for e in sub],
            numeric=(0, 1, 3, 4, 7, 8),
        )  # fmt: skip
        page.figure(figures.estimates_figure(axis, sub))


def _polars(page: Page, snap: Mapping[str, Any]) -> None:
    bands = snap["polars"]
    if not bands:
        page.empty("No drag polars (ftdb analyze polar).")
        return
    page.table(
        ["run", "Mach band", "CD0", "SE CD0", "k", "SE k", "Oswald e", "(L/D)max", "points"],
        [[b["run_id"], f"{num(b['mach_low'], '{:.2f}')}–{num(b['mach_high'], '{:.2f}')}",
          num(b["cd0"], VALUE_FMT), num(b["cd0_se"], SE_FMT), num(b["k"], VALUE_FMT),
          num(b["k_se"], SE_FMT), num(b["oswald_e"], "{:.3f}"), num(b["ld_max"], "{:.2f}"),
          b["n_points"]] for b in bands],
        numeric=(0, 2, 3, 4, 5, 6, 7, 8),
    )  # fmt: skip
    page.figure(figures.polar_figure(bands))


def _coverage(page: Page, snap: Mapping[str, Any]) -> None:
    if not snap["coverage"]:
        page.empty("No test point of any campaign matched (ftdb testpoints import / match).")
        return
    for cov in snap["coverage"]:
        s = cov["summary"]
        page.add(f"<h3>Campaign {esc(cov['campaign'])}</h3>")
        page.para(
            f"{len(cov['rows'])} test points: {s['planned']} planned, {s['flown']} flown, "
            f"{s['accepted']} accepted, {s['repeat']} repeat."
        )
        page.table(
            ["test point", "type", "altitude [m]", "Mach", "CAS [m/s]", "status", "maneuvers",
             "runs", "best quality"],
            [[r["name"], r["maneuver_type"], num(r["altitude"], "{:.0f}"),
              num(r["mach"], "{:.2f}"), num(r["vcas"], "{:.1f}"), r["status"],
              ", ".join(map(str, r["maneuvers"])), ", ".join(map(str, r["runs"])),
              num(r["best_quality"], "{:.2f}")] for r in cov["rows"]],
            numeric=(2, 3, 4, 8),
        )  # fmt: skip
        page.figure(figures.coverage_figure(cov["campaign"], cov["rows"]))


def _handling(page: Page, snap: Mapping[str, Any]) -> None:
    rows = snap["handling"]
    if not rows:
        page.empty("No run stored modes (derivative runs of a model with modes store them).")
        return
    page.para("MIL-F-8785C levels (1 best) of the modes identified from each run's estimates.")
    page.table(
        ["run", "model", "mode", "ωn [rad/s]", "ζ", "time constant [s]", "class", "category",
         "levels"],
        [[h["run_id"], h["model"], h["mode"], num(h["omega_n"], "{:.3f}"),
          num(h["zeta"], "{:.3f}"), num(h["time_constant"], "{:.3g}"), h["hq_class"],
          h["category"], ", ".join(f"{k} {v}" for k, v in sorted(h["levels"].items()))]
         for h in rows],
        numeric=(0, 3, 4, 5),
    )  # fmt: skip


def _reviews(page: Page, snap: Mapping[str, Any]) -> None:
    reviewed = {r["run_id"] for r in snap["reviews"]}
    open_runs = [r["id"] for r in snap["runs"] if r["id"] not in reviewed]
    if snap["reviews"]:
        page.table(
            ["run", "applies to", "verdict", "reviewer", "comment", "when (UTC)"],
            [[r["run_id"], r["applies_to"], r["verdict"], r["reviewer"], r["comment"],
              r["created_at"]] for r in snap["reviews"]],
            numeric=(0,),
        )  # fmt: skip
    else:
        page.empty("No run has been reviewed.")
    if open_runs:
        page.para(f"Not reviewed: runs {', '.join(map(str, open_runs))}.")


SECTION_RENDERERS: dict[str, Callable[[Page, Mapping[str, Any]], None]] = {
    "summary": _summary,
    "maneuvers": _maneuvers,
    "checks": _checks,
    "estimates": _estimates,
    "polars": _polars,
    "coverage": _coverage,
    "handling": _handling,
    "reviews": _reviews,
}
