"""The lab's API fuzzed over real HTTP: hypothesis generates at least 1,000 requests per route
(names with traversal, absolute paths, URL encodings, unicode and lone surrogates; NaN, inf and
huge numbers; deep, malformed, non-object and oversized bodies; wrong methods) and every answer
must be below 500, a 4xx must carry ``{"error": "..."}``, and no answer may hold a line of a file
the lab does not serve (a planted model file, /etc/passwd).

Start requests that are valid start real in-process runs (the lab's own runner with its cap of
two), each stopped at once by the stop route; the mode is never ``ros``, so fuzzing starts no
ROS run. The server is uvicorn on loopback in this process (tests/lab_server.py).
"""

from __future__ import annotations

import json
import os
from collections import Counter
from collections.abc import Iterator
from pathlib import Path
from types import SimpleNamespace
from typing import Any
from urllib.parse import quote

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from lab_server import Answer, LabClient, serve

from controllers.registry import LAWS, default_gains
from servo_sim.lab import catalog
from servo_sim.lab.inputs import MAX_BODY
from servo_sim.paths import config_dir

#: Requests per route at least (the issue's floor).
REQUESTS = 1000
MODELS = config_dir() / "models"
PASSWD_LINE = Path("/etc/passwd").read_text().splitlines()[0]
TOKEN = "c4n4ry-3d81f5aa20"
FUZZ = settings(
    max_examples=REQUESTS,
    deadline=None,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
SCENARIOS = sorted(catalog.SCENARIOS)
MODEL_NAMES = sorted(catalog.model_files())
GAIN_NAMES = sorted({name for kind in LAWS for name in default_gains(kind)})
PLANT_NAMES = ["model.armature_resistance", "model.rotor_inertia", "model.gear_ratio", "period"]
sent: Counter[str] = Counter()


@pytest.fixture(scope="module")
def planted(tmp_path_factory) -> Path:
    """Outside the served set: a valid model file (the DC motor) whose description is the
    token, and a file of nothing but the token."""
    directory = tmp_path_factory.mktemp("planted")
    lines = (MODELS / "dc_motor.yaml").read_text().splitlines()
    text = "\n".join(
        f"description: {TOKEN}" if ln.startswith("description:") else ln for ln in lines
    )
    (directory / "secret_motor.yaml").write_text(text + "\n")
    (directory / "secret.txt").write_text(f"{TOKEN}\n")
    return directory


@pytest.fixture(scope="module")
def served(tmp_path_factory) -> Iterator[tuple[LabClient, Any]]:
    """The lab on loopback: a client and the app (its runner)."""
    with serve(tmp_path_factory.mktemp("lab-fuzz"), max_runs=2) as (app, port):
        client = LabClient(port)
        yield client, app
        client.close()
        modes = {run.mode for run in app.state.runner.runs.values()}
        assert modes <= {"in-process"}, "fuzzing started a ROS run"


@pytest.fixture(scope="module")
def lab(served) -> LabClient:
    return served[0]


@pytest.fixture(scope="module")
def gen(planted) -> SimpleNamespace:
    """The strategies, built once (they hold the planted files' paths)."""
    return strategies(planted)


def strategies(planted: Path) -> SimpleNamespace:
    """Every strategy of the fuzz, for the files planted in ``planted``."""
    names = path_names(planted)
    return SimpleNamespace(
        names=names,
        url_names=encoded(names),
        scalars=scalars(planted),
        gain=gain_bodies(planted),
        run=run_bodies(planted),
        raw=raw_bodies(),
        run_ids=_run_ids(),
        queries={
            route: queries(keys, planted)
            for route, keys in {
                "/api/runs/{id}": ["since"],
                "/api/diagram.png": ["model", "view"],
                "/api/equations": ["model"],
                "": [],
            }.items()
        },
    )


# -- what is generated ---------------------------------------------------------------------------
def _targets(planted: Path) -> list[str]:
    return [
        "/etc/passwd",
        "/etc/hostname",
        str(planted / "secret_motor.yaml"),
        str(planted / "secret.txt"),
    ]


def path_names(planted: Path) -> st.SearchStrategy[str]:
    """Names a request might use to reach a file: the catalog's own, absolute paths, climbs
    out of the model and static directories, separators and dots, unicode, odd bytes."""
    targets = _targets(planted)
    static = Path(catalog.__file__).parent / "static"
    climbs = [os.path.relpath(t, base) for t in targets for base in (MODELS, static)]
    seps = st.sampled_from(["/", "\\", "//", "/./", "%2f", "%2F", "%5c", "..%2f"])
    ups = st.builds(
        lambda n, sep, target: sep.join([".."] * n) + sep + target.lstrip("/"),
        st.integers(1, 12),
        seps,
        st.sampled_from(targets),
    )
    known = MODEL_NAMES + [n.removesuffix(".yaml") for n in MODEL_NAMES] + SCENARIOS
    return st.one_of(
        st.sampled_from(known),
        st.sampled_from(targets + climbs),
        ups,
        st.builds(lambda k, t: f"{k}/../{t}", st.sampled_from(known), st.sampled_from(climbs)),
        st.builds(lambda t: "file://" + t, st.sampled_from(targets)),
        st.builds(lambda t: t + "\x00.yaml", st.sampled_from(targets)),
        st.text(alphabet="./\\~%:$ *?abc\x00", max_size=30),
        st.text(max_size=40),
        st.integers(70, 700).map(lambda n: "a/." * n),
    )


def encoded(names: st.SearchStrategy[str]) -> st.SearchStrategy[str]:
    """A name as it may appear in a URL: percent-encoded with or without its slashes, or
    encoded twice (a lone surrogate cannot be encoded: it becomes its escape)."""

    def enc(name: str, how: int) -> str:
        safe = ["", "/", "/%", "/.%"][how % 4]
        raw = name.encode("utf-8", "backslashreplace")
        once = quote(raw, safe=safe)
        return quote(once, safe="") if how >= 4 else once

    return st.builds(enc, names, st.integers(0, 5))


NUMBERS = st.one_of(
    st.integers(-(10**30), 10**30),
    st.floats(allow_nan=False, allow_infinity=False),
    st.sampled_from([0, -0.0, 1e308, -1e308, 5e-324, 2**63, -(2**63) - 1, 10**400]),
)
WORDS = st.sampled_from(["inf", "-inf", "+inf", ".inf", "nan", "NaN", "", " ", "1", "1e999"])
EXPLOITS = st.sampled_from(
    [
        "error = Symbol(Integer.__new__.__globals__['__builtins__']['open']('/etc/passwd').read())",
        "9**9**9**9",
        "error = tach_constant * omega_d - tach_voltage",
        "k_i=100",
        "theta = theta; omega = omega",
        "__import__('os')",
        "x.__class__",
    ]
)


def scalars(planted: Path) -> st.SearchStrategy:
    return st.one_of(
        st.none(),
        st.booleans(),
        NUMBERS,
        WORDS,
        EXPLOITS,
        st.text(max_size=20),
        path_names(planted),
    )


def values(planted: Path) -> st.SearchStrategy:
    return st.recursive(
        scalars(planted),
        lambda inner: (
            st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=8), inner, max_size=3)
        ),
        max_leaves=4,
    )


#: Number tokens JSON parsers take that JSON does not have, or that are out of range.
RAW_NUMBERS = ["NaN", "Infinity", "-Infinity", "1e999", "-1e999", "1" * 5000, "1" * 400, "-0"]


def raw_bodies() -> st.SearchStrategy[bytes]:
    """Bodies that are not a JSON object: malformed, other JSON, deep, huge, odd encodings."""
    deep = st.integers(9, 50_000).map(lambda n: b"[" * n + b"]" * n)
    deep_objects = st.integers(9, 5000).map(lambda n: b'{"kind":' * n + b"1" + b"}" * n)
    return st.one_of(
        st.binary(max_size=200),
        st.text(max_size=100).map(lambda t: t.encode("utf-8", "surrogatepass")),
        st.sampled_from([b"", b"null", b"[]", b"[1,2]", b'"x"', b"1", b"true", b"{", b"{}}"]),
        deep,
        deep_objects,
        st.integers(MAX_BODY - 20, MAX_BODY + 1000).map(lambda n: b'{"label":"' + b"x" * n + b'"}'),
        st.sampled_from(RAW_NUMBERS).map(
            lambda t: b'{"kind":"pid","name":"ki","value":' + t.encode() + b"}"
        ),
        st.sampled_from(RAW_NUMBERS).map(
            lambda t: b'{"scenario":"pid_speed_ki_sweep.yaml","duration":' + t.encode() + b"}"
        ),
        st.just(b'{"kind":"pid"}').map(lambda b: b.decode().encode("utf-16")),
    )


def gain_bodies(planted: Path) -> st.SearchStrategy:
    v = values(planted)
    names = st.sampled_from(GAIN_NAMES) | st.text(max_size=12)
    gains = st.dictionaries(names, scalars(planted), max_size=4) | v
    return st.fixed_dictionaries(
        {},
        optional={
            "kind": st.sampled_from(sorted(LAWS)) | st.text(max_size=10) | v,
            "name": names | v,
            "value": scalars(planted) | v,
            "gains": gains,
            "run_id": st.none() | st.integers(-5, 10**15) | v,
            "extra": v,
        },
    )


def run_bodies(planted: Path) -> st.SearchStrategy:
    v = values(planted)
    modes = (st.sampled_from(["in-process", "", "ROS", "ros ", "x"]) | st.text(max_size=8)).filter(
        lambda m: m != "ros"
    )
    gains = st.dictionaries(
        st.sampled_from(GAIN_NAMES) | st.text(max_size=8), scalars(planted), max_size=3
    )
    return st.fixed_dictionaries(
        {"scenario": st.sampled_from(SCENARIOS) | path_names(planted) | v},
        optional={
            "kind": st.sampled_from(sorted(LAWS)) | st.none() | v,
            "gains": gains | v,
            "plant": st.dictionaries(
                st.sampled_from(PLANT_NAMES) | st.text(max_size=8), scalars(planted), max_size=3
            )
            | v,
            "duration": st.floats(0.001, 2.0) | NUMBERS | WORDS | v,
            "mode": modes,
            "label": st.text(max_size=30)
            | st.integers(150, 400).map(lambda n: "é" * n)
            | st.just("\ud800")
            | v,
            "extra": v,
        },
    )


def queries(keys: list[str], planted: Path) -> st.SearchStrategy[str]:
    """A query string: the route's own keys and others, any values, repeated or not."""
    key = st.sampled_from([*keys, "x", "since", "model", "view"]) | st.text(max_size=5)
    pairs = st.lists(st.tuples(key, encoded(path_names(planted))), max_size=2)
    return pairs.map(
        lambda ps: "&".join(f"{quote(k, safe='', errors='backslashreplace')}={v}" for k, v in ps)
    )


# -- what must hold ------------------------------------------------------------------------------
def check(answer: Answer, request: str) -> None:
    """Below 500, a JSON error for a 4xx (a HEAD answer has no body), no line of a file
    outside the served set."""
    assert answer.status < 500, (request[:300], answer.status, answer.body[:300])
    for secret in (TOKEN, PASSWD_LINE):
        assert secret.encode() not in answer.body, (request[:300], answer.body[:300])
    if answer.status >= 400 and not request.startswith("HEAD "):
        error = json.loads(answer.body)["error"]
        assert isinstance(error, str) and error, (request[:300], answer.body[:300])


def send(lab: LabClient, route: str, method: str, target: str, body: bytes | None = None) -> Answer:
    sent[route] += 1
    headers = {"Content-Type": "application/json"} if body is not None else {}
    answer = lab.request(method, target, body, headers)
    check(answer, f"{method} {target} {body[:200] if body else b''!r}")
    return answer


#: Start bodies that are mostly valid (the rest of the generated ones rarely are).
VALID_RUNS = st.fixed_dictionaries(
    {"scenario": st.sampled_from(SCENARIOS), "duration": st.floats(0.001, 1.0)},
    optional={
        "mode": st.just("in-process"),
        "label": st.text(max_size=40),
        "gains": st.just({"ki": 50.0}) | st.just({"kp": 1e-3}) | st.just({}),
        "plant": st.just({"model.gear_ratio": 50.0}),
    },
)


def _body(gen: SimpleNamespace, data: Any, structured: st.SearchStrategy, valid=None) -> bytes:
    """A raw body one time in five, a mostly valid one one in five (if given), else generated
    JSON (``json.dumps`` escapes a lone surrogate, which the lab's parser restores)."""
    pick = data.draw(st.integers(0, 4))
    if pick == 0:
        return data.draw(gen.raw)
    if pick == 1 and valid is not None:
        return json.dumps(data.draw(valid)).encode()
    return json.dumps(data.draw(structured)).encode()


def _stop_started(lab: LabClient, answer: Answer) -> None:
    """A run the fuzz started is stopped at once (its thread ends at its next step)."""
    if answer.status == 200:
        run_id = json.loads(answer.body)["id"]
        stopped = lab.post(f"/api/runs/{run_id}/stop", raw=b"")
        assert stopped.status == 200, stopped.body


def _run_ids() -> st.SearchStrategy[str]:
    return st.one_of(
        st.integers(0, 5).map(str),
        st.integers(-(10**20), 10**40).map(str),
        st.text(max_size=20).map(lambda t: quote(t.encode("utf-8", "backslashreplace"), safe="")),
        st.sampled_from(["1.0", "0x1", "1e3", "%31", "+1", " 1", "١"]).map(
            lambda t: quote(t, safe="%")
        ),
    )


# -- one test per route --------------------------------------------------------------------------
GET_ROUTES = [
    "/",
    "/static/{name}",
    "/api/catalog",
    "/api/runs/{id}",
    "/api/runs/{id}/bag.zip",
    "/api/runs/{id}/run.csv",
    "/api/graph/{name}.png",
    "/api/equations/{name}",
    "/api/diagram.png",
    "/api/equations",
]
METHODS = st.sampled_from(["GET", "GET", "GET", "GET", "HEAD", "POST", "DELETE"])


@pytest.mark.parametrize("route", GET_ROUTES)
def test_get_routes(lab, gen, route) -> None:
    """Each GET route with generated names, ids and queries (and now and then another method)."""
    query_of = gen.queries.get(route, gen.queries[""])
    takes_model = route in ("/api/diagram.png", "/api/equations")

    @FUZZ
    @given(data=st.data())
    def fuzz(data) -> None:
        target = route
        if "{name}" in route:
            target = target.replace("{name}", data.draw(gen.url_names))
        if "{id}" in route:
            target = target.replace("{id}", data.draw(gen.run_ids))
        query = data.draw(query_of)
        if takes_model and data.draw(st.booleans()):
            query = "&".join(q for q in (f"model={data.draw(gen.url_names)}", query) if q)
        send(lab, route, data.draw(METHODS), f"{target}?{query}" if query else target)

    fuzz()
    assert sent[route] >= REQUESTS


def test_post_gain(lab, gen) -> None:
    @FUZZ
    @given(data=st.data())
    def fuzz(data) -> None:
        send(lab, "gain", "POST", "/api/gain", _body(gen, data, gen.gain))

    fuzz()
    assert sent["gain"] >= REQUESTS


def test_post_runs(served, gen) -> None:
    """Valid bodies start a real in-process run, stopped at once; the cap turns others away."""
    lab, app = served

    @FUZZ
    @given(data=st.data())
    def fuzz(data) -> None:
        answer = send(lab, "runs", "POST", "/api/runs", _body(gen, data, gen.run, VALID_RUNS))
        _stop_started(lab, answer)

    fuzz()
    assert sent["runs"] >= REQUESTS
    started = len(app.state.runner.runs)
    assert started >= 10, f"only {started} generated bodies started a run"


def test_post_stop_and_unknown_routes(lab, gen) -> None:
    """The stop route with any id and body, and paths and methods the lab does not have."""

    @FUZZ
    @given(data=st.data())
    def fuzz(data) -> None:
        if data.draw(st.booleans()):
            target = f"/api/runs/{data.draw(gen.run_ids)}/stop"
        else:
            target = "/" + data.draw(gen.url_names).lstrip("/")
        method = data.draw(st.sampled_from(["POST", "PUT", "PATCH", "DELETE", "OPTIONS", "GET"]))
        send(lab, "other", method, target, data.draw(st.none() | gen.raw))

    fuzz()
    assert sent["other"] >= REQUESTS
