"""The lab's app on a real uvicorn server on loopback, in a thread of the test process, and a
plain HTTP client for it (``http.client``: it sends a request target exactly as given).

The API tests and the fuzz test talk HTTP to this as a browser would; the page tests start
``servo-sim lab`` itself (tests/test_lab.py).
"""

from __future__ import annotations

import contextlib
import http.client
import json
import threading
import time
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

START_TIMEOUT = 60.0


@dataclass
class Answer:
    """One response: status, headers and body."""

    status: int
    headers: dict[str, str]
    body: bytes

    def json(self) -> Any:
        return json.loads(self.body)


class LabClient:
    """A keep-alive HTTP connection to the lab (reopened after the server closes it)."""

    def __init__(self, port: int, timeout: float = 60.0) -> None:
        self.port = port
        self.timeout = timeout
        self._conn: http.client.HTTPConnection | None = None

    def request(
        self,
        method: str,
        target: str,
        body: bytes | Iterable[bytes] | None = None,
        headers: dict[str, str] | None = None,
    ) -> Answer:
        """Send ``method target`` with ``body`` (an iterable is sent chunked)."""
        for attempt in (1, 2):
            if self._conn is None:
                self._conn = http.client.HTTPConnection(
                    "127.0.0.1", self.port, timeout=self.timeout
                )
            try:
                chunked = body is not None and not isinstance(body, bytes)
                self._conn.request(
                    method,
                    target,
                    body=body,
                    headers=headers or {},
                    encode_chunked=chunked,
                )
                response = self._conn.getresponse()
                data = response.read()
            except (http.client.RemoteDisconnected, ConnectionError, http.client.BadStatusLine):
                self.close()
                if attempt == 2 or (body is not None and not isinstance(body, bytes)):
                    raise
                continue
            answer = Answer(response.status, dict(response.getheaders()), data)
            if response.will_close:
                self.close()
            return answer
        raise AssertionError("unreachable")

    def get(self, target: str) -> Answer:
        return self.request("GET", target)

    def post(self, target: str, payload: Any = None, raw: bytes | None = None) -> Answer:
        body = raw if raw is not None else json.dumps(payload).encode()
        return self.request("POST", target, body, {"Content-Type": "application/json"})

    def close(self) -> None:
        if self._conn is not None:
            self._conn.close()
            self._conn = None


@contextlib.contextmanager
def serve(out: Path, max_runs: int = 2) -> Iterator[tuple[Any, int]]:
    """``create_app(out, max_runs)`` served on 127.0.0.1 (a free port): the app and its port.
    On the way out the server stops as on Ctrl-C (its lifespan stops the runs)."""
    import uvicorn

    from servo_sim.lab.server import create_app

    app = create_app(out, max_runs)
    config = uvicorn.Config(app, host="127.0.0.1", port=0, log_level="error", lifespan="on")
    server = uvicorn.Server(config)
    thread = threading.Thread(target=server.run, name="lab-server", daemon=True)
    thread.start()
    deadline = time.monotonic() + START_TIMEOUT
    while not server.started:
        assert thread.is_alive(), "the lab's server thread ended before it listened"
        assert time.monotonic() < deadline, "the lab's server did not start in time"
        time.sleep(0.02)
    port = server.servers[0].sockets[0].getsockname()[1]
    try:
        yield app, port
    finally:
        server.should_exit = True
        thread.join(timeout=120.0)
        assert not thread.is_alive(), "the lab's server did not stop"


def wait_for_end(client: LabClient, run_id: int, timeout: float = 120.0) -> dict[str, Any]:
    """The run's snapshot once it is no longer running."""
    deadline = time.monotonic() + timeout
    while True:
        snap = client.get(f"/api/runs/{run_id}?since=0").json()
        if snap["status"] != "running":
            return snap
        assert time.monotonic() < deadline, f"run {run_id} still running after {timeout} s"
        time.sleep(0.05)
