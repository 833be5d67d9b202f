"""The Foxglove bridge against what a client may send: malformed JSON, other JSON, unknown ops,
known ops with wrong fields, parameter names and types that do not exist, binary frames, asset
requests with traversal. Each bad message gets a status (or an empty answer), the bridge keeps
serving (a request after each one is answered), none of its callbacks fails, and nothing it
sends holds a file it does not serve.

A real websocket client (``websockets``) talks to a real bridge whose parameters are those of
the project's SMC controller node, running in its own process.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import itertools
import json
import logging
import socket
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

from servo_sim.tools import param as param_tool
from servo_sim.tools.foxglove_bridge import FoxgloveBridge

NODE = "smc_controller"
SMC_NODE = [sys.executable, "-m", "controllers.ros.controller_node", "smc"]
SUBPROTOCOL = "foxglove.sdk.v1"
#: Messages the fuzz sends at least (each followed by a request that must be answered).
MESSAGES = 1000
ANSWER_TIMEOUT = 30.0
PASSWD_LINE = Path("/etc/passwd").read_text().splitlines()[0]
TOKEN = "c4n4ry-b7d0e6c2a1"


class RawClient:
    """A websocket client keeping every frame the bridge sends (text as JSON, binary as is)."""

    def __init__(self, url: str) -> None:
        self._stack = contextlib.ExitStack()
        self.ws = self._stack.enter_context(
            connect(url, subprotocols=[SUBPROTOCOL], open_timeout=30.0, max_size=None)
        )
        # The bridge sends a status and then its answer: the answer waits (Nagle) for the
        # status's ACK, which a client delays up to 40 ms unless it acknowledges at once.
        self.ws.socket.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self._quick_ack()
        self.texts: list[dict[str, Any]] = []
        self.binaries: list[bytes] = []
        self.raw: list[bytes] = []
        self._cond = threading.Condition()
        self._ids = itertools.count()
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _quick_ack(self) -> None:
        with contextlib.suppress(OSError):  # Linux only, and reset by the kernel: set each time
            self.ws.socket.setsockopt(socket.IPPROTO_TCP, socket.TCP_QUICKACK, 1)

    def _read(self) -> None:
        with contextlib.suppress(ConnectionClosed):
            for frame in self.ws:
                self._quick_ack()
                with self._cond:
                    if isinstance(frame, str):
                        self.raw.append(frame.encode())
                        self.texts.append(json.loads(frame))
                    else:
                        self.raw.append(frame)
                        self.binaries.append(frame)
                    self._cond.notify_all()

    def close(self) -> None:
        self._stack.close()
        self._thread.join(timeout=5.0)

    def send(self, message: str | bytes) -> None:
        self.ws.send(message)

    def wait(self, condition, what: str) -> Any:
        deadline = time.monotonic() + ANSWER_TIMEOUT
        with self._cond:
            while not (found := condition()):
                remaining = deadline - time.monotonic()
                assert remaining > 0, f"no {what} from the bridge within {ANSWER_TIMEOUT} s"
                self._cond.wait(min(remaining, 0.1))
            return found

    def statuses(self) -> list[dict[str, Any]]:
        with self._cond:
            return [m for m in self.texts if m.get("op") == "status"]

    def reply(self, rid: str) -> dict[str, Any]:
        return self.wait(
            lambda: next((m for m in self.texts if m.get("id") == rid), None), f"answer {rid}"
        )

    def quick_ping(self) -> None:
        """A get of a name the bridge does not offer: answered (empty) without the node."""
        rid = f"quick-{next(self._ids)}"
        self.send(json.dumps({"op": "getParameters", "parameterNames": ["/ping.x"], "id": rid}))
        assert self.reply(rid)["parameters"] == []

    def ping(self) -> list[dict[str, Any]]:
        """A get whose answer shows the bridge read everything sent before it (the value of
        c, once the bridge has found the node's services)."""
        rid = f"ping-{next(self._ids)}"
        self.send(json.dumps({"op": "getParameters", "parameterNames": [f"/{NODE}.c"], "id": rid}))
        return self.reply(rid)["parameters"]


def _param(action: str, domain_id: int, *rest: str) -> tuple[int, str]:
    names = {"get": ["name"], "set": ["name", "value"], "list": []}[action]
    args = argparse.Namespace(
        param_action=action,
        node=NODE,
        timeout=20.0,
        domain_id=domain_id,
        describe=False,
        **dict(zip(names, rest, strict=True)),
    )
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = param_tool.run(args)
    return code, (out.getvalue() + err.getvalue()).strip()


@pytest.fixture
def bridge(start_process, ros_domain_id, tmp_path) -> Iterator[tuple[FoxgloveBridge, RawClient]]:
    """The SMC controller node (c = 0.5), a bridge offering its parameters, a client on it."""
    proc = start_process([*SMC_NODE, "--ros-args", "-p", "c:=0.5"])
    code, line = _param("list", ros_domain_id)
    assert code == 0, f"{line} {proc.stderr.read() if proc.poll() is not None else ''}"
    (tmp_path / "secret.json").write_text(json.dumps({"secret": TOKEN}))
    with FoxgloveBridge(port=0, parameter_nodes=[NODE]) as running:
        client = RawClient(running.url)
        try:
            client.wait(lambda: any(m.get("op") == "serverInfo" for m in client.texts), "hello")
            deadline = time.monotonic() + ANSWER_TIMEOUT
            while not client.ping():  # the bridge's participant discovers the node
                assert time.monotonic() < deadline, "the bridge never reached the node"
                time.sleep(0.1)
            yield running, client
            assert [p["name"] for p in client.ping()] == [f"/{NODE}.c"]
        finally:
            client.close()
    assert proc.poll() is None, "the controller node died"
    assert _param("get", ros_domain_id, "c")[0] == 0


def _no_leak(client: RawClient) -> None:
    with client._cond:
        frames = list(client.raw)
    for frame in frames:
        for secret in (TOKEN, PASSWD_LINE):
            assert secret.encode() not in frame, frame[:300]


#: (message, the status it must bring, part of its text): the bad messages one by one.
BAD = [
    ("nope", "Invalid message"),
    ("[1, 2]", "Invalid message"),
    ("{}", "missing field `op`"),
    ('{"op": "zzz"}', "unknown variant `zzz`"),
    ('{"op": "getParameters"}', "missing field `parameterNames`"),
    ('{"op": "getParameters", "parameterNames": [1], "id": "a"}', "expected a string"),
    ('{"op": "subscribe", "subscriptions": [{"id": 1, "channelId": 999}]}', "Unknown channel ID"),
    (b"\x01\x02\x03garbage", "Unknown channel ID"),
    (
        '{"op": "getParameters", "parameterNames": ["/nonode.c", "x"], "id": "b"}',
        "no parameter '/nonode.c', 'x' on this bridge (it offers /smc_controller.<name>)",
    ),
    (
        '{"op": "getParameters", "parameterNames": ["/smc_controller.zzz"], "id": "c"}',
        "smc_controller has no parameter 'zzz'",
    ),
    (
        '{"op": "setParameters", "parameters": [{"name": "/nonode.c", "value": 1.0}], "id": "d"}',
        "no parameter '/nonode.c' on this bridge",
    ),
    (
        '{"op": "setParameters", "parameters": [{"name": "/smc_controller.zzz", "value": 1.0}]}',
        "smc_controller has no parameter 'zzz'",
    ),
    (
        '{"op": "setParameters", "parameters": [{"name": "/smc_controller.c", "value": "x"}]}',
        "smc_controller rejected c = x",
    ),
    (
        '{"op": "setParameters", "parameters": [{"name": "/smc_controller.c", "value": [1, 2]}]}',
        "smc_controller rejected c",
    ),
    (
        '{"op": "setParameters", "parameters": [{"name": "/smc_controller.c"}]}',
        "smc_controller c: a value is needed",
    ),
    (
        '{"op": "setParameters", "parameters": [{"name": "/smc_controller.c", "value": -1.0}]}',
        "smc_controller rejected c = -1.0: Parameter c out of range",
    ),
    (
        '{"op": "setParameters", "parameters": [{"name": "/smc_controller.c", '
        '"value": "eA==", "type": "byte_array"}]}',
        "smc_controller c: value b'x' cannot be a parameter value",
    ),
]


def test_each_bad_message_gets_a_status_and_the_bridge_keeps_serving(bridge, caplog) -> None:
    """Every message of BAD brings its status, and a get after it is answered."""
    _, client = bridge
    caplog.set_level(logging.WARNING)
    wrong = []
    for message, status in BAD:
        before = len(client.statuses())
        client.send(message)
        try:
            client.wait(lambda n=before: len(client.statuses()) > n, f"status for {message!r}")
        except AssertionError as err:
            wrong.append(str(err))
            continue
        assert client.ping(), f"the bridge stopped answering after {message!r}"
        texts = [m["message"] for m in client.statuses()[before:]]
        if not any(status in t for t in texts):
            wrong.append(f"{message!r}: {texts}")
    assert not wrong, "\n".join(wrong)
    _no_leak(client)
    assert not [r for r in caplog.records if "Callback failed" in r.getMessage()]


def test_the_old_value_stays_after_refusals(bridge, ros_domain_id) -> None:
    _, client = bridge
    for value in ("x", [1, 2], None, -1.0, True):
        params = [{"name": f"/{NODE}.c", **({} if value is None else {"value": value})}]
        client.send(json.dumps({"op": "setParameters", "parameters": params, "id": f"v{value}"}))
        assert client.reply(f"v{value}")["parameters"] == [
            {"name": f"/{NODE}.c", "value": 0.5, "type": "float64"}
        ]
    assert _param("get", ros_domain_id, "c") == (0, "0.5")


# -- the fuzz ------------------------------------------------------------------------------------
NAMES = st.sampled_from(
    [
        f"/{NODE}.c",
        f"/{NODE}.k",
        f"/{NODE}.u_max",
        f"/{NODE}.zzz",
        f"/{NODE}.",
        f"{NODE}.c",
        "/nonode.c",
        "/",
        "",
        ".",
        f"/{NODE}.c.d",
        f"//{NODE}.c",
    ]
) | st.text(max_size=20)
VALUES = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(-(2**70), 2**70)
    | st.floats()
    | st.sampled_from([1e308, -1e308, 0.5, 2.0, "inf", "9**9**9", "x.__class__"])
    | st.text(max_size=20),
    lambda inner: (
        st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=5), inner, max_size=2)
    ),
    max_leaves=4,
)
TYPES = st.sampled_from(["byte_array", "float64", "float64_array", "string", "bool"]) | st.text(
    max_size=8
)
ASSETS = st.sampled_from(
    [
        "layouts/servo_sim.json",
        "../../../../etc/passwd",
        "/etc/passwd",
        "file:///etc/passwd",
        "layouts/../../../../../etc/passwd",
        "layouts/servo_sim.json/../../secret.json",
        "",
    ]
) | st.text(max_size=30)


def _messages(secret: str) -> st.SearchStrategy[str | bytes]:
    param = st.fixed_dictionaries({}, optional={"name": NAMES, "value": VALUES, "type": TYPES})
    to_node = st.fixed_dictionaries(  # names of the node with values of any JSON kind
        {"name": st.sampled_from([f"/{NODE}.c", f"/{NODE}.k", f"/{NODE}.zzz"]), "value": VALUES}
    )
    ops = st.sampled_from(
        [
            "subscribe",
            "unsubscribe",
            "advertise",
            "unadvertise",
            "getParameters",
            "setParameters",
            "subscribeParameterUpdates",
            "unsubscribeParameterUpdates",
            "subscribeConnectionGraph",
            "unsubscribeConnectionGraph",
            "fetchAsset",
        ]
    ) | st.text(max_size=12)
    fields = st.fixed_dictionaries(
        {"op": ops},
        optional={
            "parameterNames": st.lists(NAMES, max_size=3) | VALUES,
            "parameters": st.lists(param, max_size=3) | VALUES,
            "id": st.text(max_size=8) | VALUES,
            "subscriptions": st.lists(
                st.fixed_dictionaries(
                    {"id": st.integers(-1, 2**33), "channelId": st.integers(-1, 2**33)}
                ),
                max_size=2,
            )
            | VALUES,
            "subscriptionIds": st.lists(st.integers(-1, 2**33), max_size=2) | VALUES,
            "channels": VALUES,
            "channelIds": VALUES,
            "uri": ASSETS | st.just(secret),
            "requestId": st.integers(-1, 2**33) | VALUES,
        },
    )
    ids = st.text(max_size=8)
    well_formed = st.one_of(
        st.fixed_dictionaries(
            {"op": st.just("getParameters"), "parameterNames": st.lists(NAMES, max_size=3)},
            optional={"id": ids},
        ),
        st.fixed_dictionaries(
            {"op": st.just("setParameters"), "parameters": st.lists(param, max_size=3)},
            optional={"id": ids},
        ),
        st.fixed_dictionaries(
            {
                "op": st.just("setParameters"),
                "parameters": st.lists(to_node, min_size=1, max_size=2),
            },
            optional={"id": ids},
        ),
        st.fixed_dictionaries(
            {
                "op": st.sampled_from(["subscribeParameterUpdates", "unsubscribeParameterUpdates"]),
                "parameterNames": st.lists(NAMES, max_size=3),
            }
        ),
        st.fixed_dictionaries(
            {
                "op": st.just("fetchAsset"),
                "uri": ASSETS | st.just(secret),
                "requestId": st.integers(0, 2**32 - 1),
            }
        ),
        st.fixed_dictionaries(
            {
                "op": st.sampled_from(["subscribe", "unsubscribe"]),
                "subscriptions": st.lists(
                    st.fixed_dictionaries(
                        {"id": st.integers(0, 2**32), "channelId": st.integers(0, 2**32)}
                    ),
                    max_size=2,
                ),
                "subscriptionIds": st.lists(st.integers(0, 2**32), max_size=2),
            }
        ),
    )
    return st.one_of(
        well_formed.map(json.dumps),
        well_formed.map(json.dumps),
        fields.map(json.dumps),
        st.text(max_size=60),
        VALUES.map(json.dumps),
        st.binary(max_size=40),
        st.builds(lambda op, rest: bytes([op]) + rest, st.integers(0, 255), st.binary(max_size=30)),
        st.integers(1, 3000).map(lambda n: "[" * n + "]" * n),
    )


def test_generated_client_messages_never_stop_the_bridge(bridge, caplog, tmp_path) -> None:
    """1,000 generated messages, each followed by a get that must be answered; no callback of
    the bridge fails, and no frame it sent holds /etc/passwd or the planted file."""
    _, client = bridge
    caplog.set_level(logging.WARNING)
    sent = 0

    @settings(
        max_examples=MESSAGES,
        deadline=None,
        database=None,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
    )
    @given(message=_messages(str(tmp_path / "secret.json")))
    def fuzz(message) -> None:
        nonlocal sent
        client.send(message)
        sent += 1
        client.quick_ping()

    fuzz()
    assert sent >= MESSAGES
    _no_leak(client)
    texts = [m["message"] for m in client.statuses()]
    # The generated messages reached every layer: the SDK's parsing, the bridge's own names
    # and the node's validation.
    for part in ("Invalid message", "on this bridge", f"{NODE} has no parameter", "rejected"):
        assert any(part in t for t in texts), (part, texts[-20:])
    failed = [r.getMessage() for r in caplog.records if "Callback failed" in r.getMessage()]
    assert not failed, failed[:5]
