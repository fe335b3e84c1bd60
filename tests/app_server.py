"""`ftdb app` in a subprocess on a free port, for the browser tests."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from tests.test_dashboard_browser import _free_port, _wait_healthy


@contextmanager
def running_app(root: Path, env: dict[str, str]) -> Iterator[str]:
    """Start `ftdb app` in ``root`` with ``env``; yields its base URL; stops its process
    group at the end (SIGTERM, then SIGKILL after 10 s). Its output goes to server.log."""
    port = _free_port()
    cmd = [sys.executable, "-c", "from app.cli import main; main()", "app", "--port", str(port)]
    with (root / "server.log").open("w") as log:
        proc = subprocess.Popen(
            cmd, cwd=root, env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True
        )
        base = f"http://127.0.0.1:{port}"
        try:
            _wait_healthy(base, proc)
            yield base
        finally:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGTERM)
                try:
                    proc.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    os.killpg(proc.pid, signal.SIGKILL)
