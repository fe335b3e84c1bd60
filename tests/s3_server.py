"""A real local S3 server for the tests: moto in server mode on 127.0.0.1 at a free port.

``FTDB_TEST_S3`` (an endpoint URL such as ``http://127.0.0.1:5000``) points the tests at a
server already running (CI may start one); otherwise :func:`s3_server` starts moto's threaded
server for the session. The store reaches it through the AWS SDK's settings: dummy
credentials and ``AWS_ENDPOINT_URL_S3`` (:func:`s3_environment`).
"""

from __future__ import annotations

import contextlib
import logging
import os
import socket
import uuid
from collections.abc import Iterator

DUMMY_CREDENTIALS = {
    "AWS_ACCESS_KEY_ID": "testing",
    "AWS_SECRET_ACCESS_KEY": "testing",
    "AWS_SESSION_TOKEN": "testing",
    "AWS_DEFAULT_REGION": "us-east-1",
}


def free_port() -> int:
    """A TCP port free on 127.0.0.1 now."""
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


@contextlib.contextmanager
def s3_server() -> Iterator[str]:
    """The endpoint URL of a running S3 server (``FTDB_TEST_S3``, or moto started here and
    stopped at the end)."""
    given = os.environ.get("FTDB_TEST_S3")
    if given:
        yield given.rstrip("/")
        return
    from moto.server import ThreadedMotoServer

    logging.getLogger("werkzeug").setLevel(logging.ERROR)  # one log line per request else
    port = free_port()
    server = ThreadedMotoServer(ip_address="127.0.0.1", port=port, verbose=False)
    server.start()
    try:
        yield f"http://127.0.0.1:{port}"
    finally:
        server.stop()


def s3_environment(endpoint: str) -> dict[str, str]:
    """The environment variables that point the AWS SDK (and so s3fs) at ``endpoint``."""
    return {**DUMMY_CREDENTIALS, "AWS_ENDPOINT_URL_S3": endpoint}


def new_store_url() -> str:
    """A store URL in a bucket of its own (the store creates the bucket)."""
    return f"s3://ftdb-test-{uuid.uuid4().hex[:12]}/store"
