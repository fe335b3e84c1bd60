"""Page plumbing: the error wrapper every page body runs in, navigation between pages, units.

``run_page(title, body)`` draws the title and runs ``body()``; any exception becomes one clear
message on the page (the traceback goes to the server log only). ``goto(name, **state)`` puts
values in the session state and switches to another page when the app runs under
st.navigation (main.py registers the pages in :data:`PAGES`). Permalinks: ``link(page, name)``
reads an id from the URL (``?run=12``) once, ``set_link(page, ...)`` writes what is in view back
into the URL, ``not_found`` says when a link names something the catalog does not hold.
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


def goto(page: str, params: dict[str, Any] | None = None, **state: Any) -> None:
    """Set session-state values and switch to the page ``page`` (a key of PAGES); ``params``
    become the target's URL query (its permalink)."""
    for key, value in state.items():
        st.session_state[key] = value
    target = PAGES.get(page)
    query = {k: str(v) for k, v in (params or {}).items() if v is not None}
    if target is not None:
        for name in query:  # the target applies these on its first run
            st.session_state.pop(_memo(page, name), None)
        st.switch_page(target, query_params=query or None)
    else:
        st.info(f"Open the {page} page to continue.")


def _memo(page: str, name: str) -> str:
    return f"_link_{page}_{name}"


def link(page: str, name: str, kind: type = int) -> Any:
    """The value of ``?name=`` in the URL as ``kind`` (int or float), returned on the first run
    of ``page`` that sees it and None after (so a widget the user changes stays changed); a
    value that is not a number is reported on the page."""
    raw = st.query_params.get(name)
    memo = _memo(page, name)
    if raw is None or st.session_state.get(memo) == raw:
        return None
    st.session_state[memo] = raw
    try:
        value = kind(raw)
    except ValueError:
        st.warning(f"The link's {name}={plain(raw)} is not a number; it is ignored.")
        return None
    if kind is float and not math.isfinite(value):
        st.warning(f"The link's {name}={plain(raw)} is not a finite number; it is ignored.")
        return None
    return value


def set_link(page: str, **values: Any) -> None:
    """Put what the page shows into the URL (``?run=12&t0=3.5``); None removes a key."""
    for name, value in values.items():
        memo = _memo(page, name)
        if value is None:
            if name in st.query_params:
                del st.query_params[name]
            st.session_state.pop(memo, None)
            continue
        text = f"{value:.6g}" if isinstance(value, float) else str(value)
        if st.query_params.get(name) != text:
            st.query_params[name] = text
        st.session_state[memo] = text


def not_found(what: str, value: Any, fallback: str = "") -> None:
    """The link names something the catalog does not hold: say so (and what is shown)."""
    st.warning(f"{what} {plain(value)} (from the link) is not in the catalog. {fallback}".strip())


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
