"""`ftdb app`: start the review dashboard (Streamlit) on the configured catalog."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import typer

from app.cli.common import CliError, open_catalog
from ftdb.settings import redacted_url

ENTRY = Path(__file__).resolve().parents[1] / "dashboard" / "main.py"
REPO = Path(__file__).resolve().parents[2]


def streamlit_args(port: int, host: str) -> list[str]:
    """The `streamlit run` command line for the dashboard."""
    return [
        sys.executable, "-m", "streamlit", "run", str(ENTRY),
        "--server.port", str(port),
        "--server.address", host,
        "--server.headless", "true",
        "--browser.gatherUsageStats", "false",
        "--server.fileWatcherType", "none",
        "--client.toolbarMode", "minimal",
    ]  # fmt: skip


def command(
    port: int = typer.Option(8501, "--port", "-p", help="TCP port to serve on."),
    host: str = typer.Option("127.0.0.1", "--host", help="Address to bind (0.0.0.0 for all)."),
) -> None:
    """Start the review dashboard (multipage Streamlit app) on the configured catalog."""
    import importlib.util

    if importlib.util.find_spec("streamlit") is None:
        raise CliError("the dashboard needs streamlit and plotly: pip install 'ftdb[app]'")
    cat = open_catalog()  # fail here, with a clear message, when the catalog is not ready
    env = dict(os.environ)
    # Pin the settings the dashboard must use, whatever the working directory of streamlit.
    env["FTDB_URL"] = cat.settings.url
    env["FTDB_DATA"] = cat.settings.data
    env["FTDB_USER"] = cat.settings.user
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(REPO), env.get("PYTHONPATH")) if p)
    typer.echo(f"ftdb dashboard on http://{host}:{port} (catalog {redacted_url(cat.settings.url)})")
    raise typer.Exit(serve(streamlit_args(port, host), env))


STOP_TIMEOUT_S = 10.0  # after SIGTERM, the Streamlit server gets this long before SIGKILL
_FORWARDED = (signal.SIGTERM, signal.SIGHUP, signal.SIGINT)


def _die_with_parent() -> None:
    """In the child (Linux): receive SIGTERM when the parent `ftdb app` dies, even by kill -9."""
    try:
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG = 1
    except (OSError, AttributeError):
        pass


def serve(args: list[str], env: dict[str, str]) -> int:
    """Run the Streamlit server in its own process group until it ends; SIGTERM, SIGHUP or
    Ctrl-C to this process stop the whole group (SIGKILL after STOP_TIMEOUT_S). Returns the
    exit code: the server's, or 128 + the signal that stopped it."""
    proc = subprocess.Popen(
        args,
        env=env,
        start_new_session=True,
        preexec_fn=_die_with_parent if sys.platform.startswith("linux") else None,  # noqa: PLW1509
    )
    received: list[int] = []

    def forward(signum: int, _frame: object) -> None:
        received.append(signum)
        _signal_group(proc, signal.SIGTERM)

    previous = {sig: signal.signal(sig, forward) for sig in _FORWARDED}
    deadline: float | None = None
    try:
        while True:
            try:
                code = proc.wait(timeout=0.5)
                break
            except subprocess.TimeoutExpired:
                if received and deadline is None:
                    deadline = time.monotonic() + STOP_TIMEOUT_S
                if deadline is not None and time.monotonic() > deadline:
                    _signal_group(proc, signal.SIGKILL)
    finally:
        if proc.poll() is None:  # an exception of our own: never leave the server behind
            _signal_group(proc, signal.SIGKILL)
            proc.wait()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return 128 + received[0] if received else code


def _signal_group(proc: subprocess.Popen, sig: int) -> None:
    """Send ``sig`` to the child's process group (Streamlit and anything it started)."""
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, sig)
