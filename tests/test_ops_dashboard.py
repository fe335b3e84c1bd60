"""SIGTERM to `ftdb app` stops the Streamlit server it started."""

from __future__ import annotations

import importlib.util
import os
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest

from ftdb.catalog import Catalog
from ftdb.settings import load_settings

REPO = Path(__file__).resolve().parents[1]

pytestmark = pytest.mark.skipif(
    importlib.util.find_spec("streamlit") is None, reason="streamlit is not installed"
)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _children(pid: int) -> list[int]:
    try:
        text = Path(f"/proc/{pid}/task/{pid}/children").read_text()
    except OSError:
        return []
    return [int(p) for p in text.split()]


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    stat = Path(f"/proc/{pid}/stat")
    return not stat.exists() or stat.read_text().rsplit(")", 1)[1].split()[0] != "Z"


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="needs Linux /proc")
def test_sigterm_to_ftdb_app_stops_streamlit(tmp_path: Path) -> None:
    url = f"sqlite:///{(tmp_path / 'catalog.db').as_posix()}"
    cat = Catalog(load_settings(url=url, data=(tmp_path / "store").as_posix()))
    cat.init()
    cat.close()
    port = _free_port()
    env = {**os.environ, "FTDB_URL": url, "FTDB_DATA": (tmp_path / "store").as_posix(),
           "PYTHONPATH": str(REPO)}  # fmt: skip
    env.pop("FTDB_CONFIG", None)
    cmd = [sys.executable, "-c", "from app.cli import main; main()", "app", "--port", str(port)]
    proc = subprocess.Popen(cmd, env=env, cwd=tmp_path, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)  # fmt: skip
    children: list[int] = []
    try:
        deadline = time.monotonic() + 60
        served = False
        while time.monotonic() < deadline and proc.poll() is None and not served:
            children = children or _children(proc.pid)
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/_stcore/health", timeout=1):
                    served = True
            except OSError:
                time.sleep(0.2)
        assert served and children, f"dashboard did not start (rc {proc.poll()})"
        os.kill(proc.pid, signal.SIGTERM)
        assert proc.wait(timeout=20) == 128 + signal.SIGTERM
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        out = proc.stdout.read() if proc.stdout else ""
    assert not any(_alive(c) for c in children), f"streamlit still running: {children}\n{out}"
    with socket.socket() as s:  # the port is free again
        assert s.connect_ex(("127.0.0.1", port)) != 0
