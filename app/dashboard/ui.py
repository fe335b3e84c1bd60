"""Page plumbing: the error wrapper every page body runs in, navigation between pages, units.

``run_page(title, body)`` draws the title and runs ``body()``; any exception becomes one clear
message on the page (the traceback goes to the server log only). ``goto(name, **state)`` puts
values in the session state and switches to another page when the app runs under
st.navigation (main.py registers the pages in :data:`PAGES`).
"""

from __future__ import annotations

import logging
import math
import re
from collections.abc import Callable
from typing import Any

import streamlit as st

from ftdb.catalog import CatalogError

log = logging.getLogger("ftdb.dashboard")

#: Page objects by page key, filled by main.py on every run.
PAGES: dict[str, Any] = {}

DEG = 180.0 / math.pi


def run_page(title: str, body: Callable[[], None], *, caption: str | None = None) -> None:
    """Title, then the page body; exceptions are shown as a message, never as a traceback."""
    st.title(title)
    if caption:
        st.caption(caption)
    try:
        body()
    except CatalogError as exc:
        st.error(f"Catalog: {plain(exc)}")
    except ImportError as exc:
        st.error(f"A part of ftdb this page needs is not available: {plain(exc)}")
    except Exception as exc:  # noqa: BLE001 - the page's last line of defence
        log.exception("page %s failed", title)
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
        st.error(f"This page could not be drawn: {type(exc).__name__}: {plain(first)}")


def goto(page: str, **state: Any) -> None:
    """Set session-state values and switch to the page ``page`` (a key of PAGES)."""
    for key, value in state.items():
        st.session_state[key] = value
    target = PAGES.get(page)
    if target is not None:
        st.switch_page(target)
    else:
        st.info(f"Open the {page} page to continue.")


def pop_state(key: str, default: Any = None) -> Any:
    """Take a value another page left in the session state (once)."""
    return st.session_state.pop(key, default)


def empty(what: str, hint: str = "") -> None:
    """A short note that there is nothing to show yet."""
    st.info(f"No {what} in the catalog yet. {hint}".strip())


# Characters that start Markdown, HTML, LaTeX or Streamlit syntax anywhere in a line; a leading
# list, heading or quote marker; the "://" and "www." that make a bare URL a link.
_MD_ANYWHERE = re.compile(r"([\\`*{}\[\]<>!|~$]|(?<!\w)_|_(?!\w))")  # a_b stays as is
_MD_LEADING = re.compile(r"^(\s*\d*)([#+\-.)])")
_MD_AUTOLINK = re.compile(r"(?<=[A-Za-z])(:)(?=//)|(?i:(?<=www)(\.))")


def plain(value: Any) -> str:
    """Untrusted text (notes, comments, labels, file names) made safe for st.markdown, st.success
    and the like: Markdown-active characters are backslash-escaped, so a link, an image, a bare
    URL, an HTML tag, LaTeX or a Streamlit colour directive shows literally; line breaks become
    spaces."""
    text = " ".join(str(value).split()) if value is not None else ""
    text = _MD_ANYWHERE.sub(r"\\\1", text)
    text = _MD_AUTOLINK.sub(lambda m: "\\" + (m.group(1) or m.group(2)), text)
    return _MD_LEADING.sub(lambda m: m.group(1) + "\\" + m.group(2), text)


def fmt_num(value: Any, digits: int = 4) -> str:
    """A number for a table cell: ``digits`` significant digits, blank for None/NaN."""
    if value is None:
        return ""
    try:
        f = float(value)
    except (TypeError, ValueError):
        return str(value)
    if not math.isfinite(f):
        return ""
    return f"{f:.{digits}g}"
