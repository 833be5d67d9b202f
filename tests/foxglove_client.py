"""A minimal Foxglove WebSocket protocol client for tests: what a viewer does, on the wire.

It speaks the ``foxglove.sdk.v1`` subprotocol with the ``websockets`` library: reads the
server's ``serverInfo`` and ``advertise``, subscribes to channels, collects binary message data
(opcode 1: subscription id, log time, payload) in a thread, and gets and sets parameters. The
payloads are decoded with ``mcap-ros2-support`` from the schema the server advertised, as
Foxglove decodes them.
"""

from __future__ import annotations

import json
import struct
import threading
import time
from typing import Any

from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

SUBPROTOCOL = "foxglove.sdk.v1"
MESSAGE_DATA = 0x01
TIME = 0x02


class FoxgloveClient:
    """Connect to ``url``; ``with`` closes the connection and stops the reader thread."""

    def __init__(self, url: str, timeout: float = 10.0) -> None:
        self.timeout = timeout
        self.ws = connect(url, subprotocols=[SUBPROTOCOL], open_timeout=timeout)
        self.channels: dict[str, dict[str, Any]] = {}
        self.messages: dict[str, list[tuple[int, bytes]]] = {}
        self.statuses: list[dict[str, Any]] = []
        self.replies: dict[str, dict[str, Any]] = {}
        self.times: list[int] = []
        #: whether the server closed the connection (or it was closed here)
        self.closed = False
        self._subs: dict[int, str] = {}
        self._cond = threading.Condition()
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def __enter__(self) -> FoxgloveClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.ws.close()
        self._thread.join(timeout=5.0)

    def _read(self) -> None:
        try:
            for frame in self.ws:
                with self._cond:
                    self._handle(frame)
                    self._cond.notify_all()
        except ConnectionClosed:
            pass
        with self._cond:
            self.closed = True
            self._cond.notify_all()

    def _handle(self, frame: str | bytes) -> None:
        if isinstance(frame, bytes):
            if frame[0] == MESSAGE_DATA:
                sub, log_time = struct.unpack_from("<IQ", frame, 1)
                self.messages.setdefault(self._subs[sub], []).append((log_time, frame[13:]))
            elif frame[0] == TIME:
                self.times.append(struct.unpack_from("<Q", frame, 1)[0])
            return
        msg = json.loads(frame)
        if msg["op"] == "advertise":
            for ch in msg["channels"]:
                self.channels[ch["topic"]] = ch
        elif msg["op"] == "status":
            self.statuses.append(msg)
        elif "id" in msg:
            self.replies[msg["id"]] = msg

    def wait(self, condition, what: str, timeout: float | None = None) -> None:
        """Block until ``condition()`` holds; AssertionError naming ``what`` after the timeout."""
        deadline = time.monotonic() + (timeout or self.timeout)
        with self._cond:
            while not condition():
                remaining = deadline - time.monotonic()
                assert remaining > 0, (
                    f"Foxglove client: no {what} within {timeout or self.timeout} s"
                )
                self._cond.wait(min(remaining, 0.1))

    def subscribe(self, topic: str) -> None:
        self.wait(lambda: topic in self.channels, f"advertisement of {topic}")
        sub = len(self._subs) + 1
        with self._cond:
            self._subs[sub] = topic
        ch = self.channels[topic]
        self.ws.send(
            json.dumps({"op": "subscribe", "subscriptions": [{"id": sub, "channelId": ch["id"]}]})
        )

    def _request(self, payload: dict[str, Any]) -> dict[str, Any]:
        rid = f"r{len(self.replies)}-{time.monotonic_ns()}"
        self.ws.send(json.dumps({**payload, "id": rid}))
        self.wait(lambda: rid in self.replies, f"answer to {payload['op']}")
        return self.replies[rid]

    def get_parameters(self, names: list[str]) -> dict[str, Any]:
        reply = self._request({"op": "getParameters", "parameterNames": names})
        return {p["name"]: p.get("value") for p in reply["parameters"]}

    def set_parameters(self, values: dict[str, Any]) -> dict[str, Any]:
        params = [{"name": k, "value": v, "type": "float64"} for k, v in values.items()]
        reply = self._request({"op": "setParameters", "parameters": params})
        return {p["name"]: p.get("value") for p in reply["parameters"]}

    def decoded(self, topic: str) -> list[tuple[int, Any]]:
        """(log time, message) of every sample received on ``topic``, decoded by its schema."""
        from mcap.records import Schema
        from mcap_ros2.decoder import DecoderFactory

        ch = self.channels[topic]
        schema = Schema(
            id=1, name=ch["schemaName"], encoding=ch["schemaEncoding"], data=ch["schema"].encode()
        )
        decode = DecoderFactory().decoder_for(ch["encoding"], schema)
        with self._cond:
            samples = list(self.messages.get(topic, []))
        return [(t, decode(data)) for t, data in samples]
