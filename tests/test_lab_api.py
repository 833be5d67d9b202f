"""The lab's JSON API over real HTTP: it serves only what its catalog names, answers every client
mistake with a 4xx and ``{"error": ...}``, limits bodies and concurrent runs, and says what an
exposed host gives away. (tests/test_lab_fuzz.py generates the requests; these are the cases
the issue reproduced, one by one.)"""

from __future__ import annotations

import json
import os
import shutil
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from lab_server import LabClient, serve, wait_for_end

from servo_sim.lab import catalog
from servo_sim.lab.inputs import MAX_BODY
from servo_sim.lab.server import LAB_EXPOSES
from servo_sim.paths import config_dir
from servo_sim.tools.foxglove_bridge import BRIDGE_EXPOSES, warn_if_exposed

MODELS = config_dir() / "models"
PASSWD_LINE = Path("/etc/passwd").read_text().splitlines()[0]
#: In the planted files only: any response holding it read a file the lab does not serve.
TOKEN = "c4n4ry-9f2e41d07b"


@pytest.fixture(scope="module")
def planted(tmp_path_factory) -> Path:
    """A model file outside the catalog: the DC motor with the token as its description (the
    old lab drew it and printed its equations, token included, for an absolute path)."""
    directory = tmp_path_factory.mktemp("planted")
    text = (MODELS / "dc_motor.yaml").read_text()
    assert "\ndescription:" in text
    lines = [
        f"description: {TOKEN}" if line.startswith("description:") else line
        for line in text.splitlines()
    ]
    path = directory / "secret_motor.yaml"
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.fixture(scope="module")
def lab(tmp_path_factory) -> Iterator[LabClient]:
    with serve(tmp_path_factory.mktemp("lab-api")) as (_, port):
        client = LabClient(port)
        yield client
        client.close()


def _leaks(body: bytes) -> list[str]:
    return [s for s in (TOKEN, PASSWD_LINE) if s.encode() in body]


def _traversals(target: Path) -> list[str]:
    """Names that lead from the model directory (or the static one) to ``target``."""
    up = os.path.relpath(target, MODELS)
    return [str(target), up, f"dc_motor.yaml/../{up}", f"./{up}", up.replace("/", "\\")]


def _encoded(name: str) -> list[str]:
    from urllib.parse import quote

    return [quote(name, safe="/"), quote(name, safe=""), quote(quote(name, safe=""), safe="")]


def test_model_names_outside_the_catalog_get_a_4xx_without_the_file(lab, planted) -> None:
    """/etc/passwd, /etc/hostname, the planted file by absolute path and by traversal, raw and
    URL-encoded (once and twice), in every route that takes a model or scenario name."""
    names = [
        n
        for target in (Path("/etc/passwd"), Path("/etc/hostname"), planted)
        for n in _traversals(target)
    ]
    targets = []
    for name in names:
        for encoded in _encoded(name):
            targets += [
                f"/api/equations?model={encoded}",
                f"/api/diagram.png?model={encoded}",
                f"/api/diagram.png?model={encoded}&view=block_diagram",
                f"/api/equations/{encoded}",
                f"/api/graph/{encoded}.png",
                f"/static/{encoded}",
            ]
    for target in ["/static/../../../../../../etc/passwd", "/static/..%2f..%2fserver.py"]:
        targets.append(target)
    assert len(targets) > 200
    for target in targets:
        answer = lab.get(target)
        assert 400 <= answer.status < 500, (target, answer.status, answer.body[:200])
        assert not _leaks(answer.body), (target, answer.body[:300])
        assert isinstance(answer.json()["error"], str), target


def test_the_issues_requests_are_refused_without_the_contents(lab) -> None:
    for target in ("/api/equations?model=/etc/passwd", "/api/diagram.png?model=/etc/hostname"):
        answer = lab.get(target)
        assert answer.status == 404, (target, answer.body)
        assert answer.json()["error"].startswith(f"no model file {target.split('=')[1]!r}")
        assert "root:" not in answer.body.decode()


def test_models_are_served_by_name(lab) -> None:
    """``dc_motor`` and ``dc_motor.yaml`` name the shipped model; the page's scenarios name
    theirs by file name."""
    for name in ("dc_motor", "dc_motor.yaml"):
        answer = lab.get(f"/api/equations?model={name}")
        assert answer.status == 200, answer.body
        assert answer.body.startswith(b"Bond graph model 'dc_motor'")
        png = lab.get(f"/api/diagram.png?model={name}&view=block_diagram")
        assert png.status == 200 and png.body.startswith(b"\x89PNG")
    scenarios = lab.get("/api/catalog").json()["scenarios"]
    assert {s["model_file"] for s in scenarios} <= set(catalog.model_files())
    bond_graph = next(s for s in scenarios if s["name"] == "pid_speed_bond_graph.yaml")
    assert bond_graph["controllers"][0]["gains"]["model_file"] == "pid_opamp.yaml"
    assert all("/" not in json.dumps(s["model_file"]) for s in scenarios)


def test_a_bond_graph_controller_cannot_name_or_read_a_file(lab, planted) -> None:
    """Its ``model_file`` is a catalog name, and its ``inputs`` (parsed by the controller) can
    reach no Python object: the expression that read /etc/hostname through
    ``Integer.__new__.__globals__`` is refused before anything is evaluated."""
    for name in [*_traversals(planted), "/etc/passwd"]:
        answer = lab.post("/api/gain", {"kind": "bond_graph", "name": "model_file", "value": name})
        assert answer.status == 200 and answer.json()["ok"] is False, answer.body
        assert answer.json()["message"].startswith("no model file")
        run = lab.post(
            "/api/runs",
            {
                "scenario": "pid_speed_bond_graph.yaml",
                "gains": {"model_file": name},
                "duration": 0.01,
            },
        )
        assert run.status == 404 and not _leaks(run.body), run.body
    builtins = "Integer.__new__.__globals__['__builtins__']"
    exploit = f"error = Symbol({builtins}['open']('{planted}').read())"
    for kind_gains in ({}, {"model_file": "pid_opamp"}):
        answer = lab.post(
            "/api/gain",
            {"kind": "bond_graph", "name": "inputs", "value": exploit, "gains": kind_gains},
        )
        assert answer.status == 200 and answer.json()["ok"] is False, answer.body
        assert not _leaks(answer.body)
    # The controller's own parser refuses it too (a Foxglove client or `param set` reach it).
    from motor_sim.bondgraph.expressions import ExpressionError, parse_expression

    with pytest.raises(ExpressionError, match="not allowed in an expression"):
        parse_expression("Symbol(Integer.__new__.__globals__['__builtins__'])", {})


#: (method, target, body, status): each a client mistake the issue saw answered with a 500.
CLIENT_ERRORS = [
    ("POST", "/api/gain", b"nope", 400),
    ("POST", "/api/gain", b"[1, 2]", 400),
    ("POST", "/api/gain", b'{"name": "ki", "value": 1}', 400),
    ("POST", "/api/gain", b'{"kind": "zzz", "name": "ki", "value": 1}', 400),
    ("POST", "/api/gain", b'{"kind": "pid", "name": "ki"}', 400),
    ("POST", "/api/gain", b'{"kind": "pid", "name": "nope", "value": 1}', 400),
    ("POST", "/api/gain", b'{"kind": "pid", "name": "ki", "value": 1, "run_id": 999}', 404),
    ("POST", "/api/gain", b'{"kind": "pid", "name": "ki", "value": 1, "run_id": "x"}', 400),
    ("POST", "/api/gain", b'{"kind": "pid", "name": "ki", "value": 1, "gains": [1]}', 400),
    ("POST", "/api/gain", b'{"kind": "pid", "name": "ki", "value": NaN}', 400),
    ("POST", "/api/gain", b'{"kind": "pid", "name": "ki", "value": Infinity}', 400),
    ("POST", "/api/gain", b'{"kind": "pid", "name": "ki", "value": 1e999}', 400),
    ("POST", "/api/gain", b'{"kind": "pid", "name": "ki", "value": 1, "extra": 1}', 400),
    ("POST", "/api/gain", b"[" * 5000 + b"]" * 5000, 400),
    ("POST", "/api/gain", b'{"kind": {"a": {"b": {"c": {"d": {"e": {"f": {"g": {}}}}}}}}}', 400),
    ("POST", "/api/gain", b'{"kind": "\\ud800", "name": "ki", "value": 1}', 400),
    ("POST", "/api/gain", b"\xff\xfe\x00", 400),
    ("POST", "/api/runs", b"nope", 400),
    ("POST", "/api/runs", b"[1]", 400),
    ("POST", "/api/runs", b"{}", 400),
    ("POST", "/api/runs", b'{"scenario": [1]}', 400),
    ("POST", "/api/runs", '{"scenario": "ärsmc_mötor.yaml"}'.encode(), 400),
    ("POST", "/api/runs", b'{"scenario": "pid_speed_ki_sweep.yaml", "kind": "nope"}', 400),
    ("POST", "/api/runs", b'{"scenario": "pid_speed_ki_sweep.yaml", "duration": "abc"}', 400),
    ("POST", "/api/runs", b'{"scenario": "pid_speed_ki_sweep.yaml", "duration": -1}', 400),
    ("POST", "/api/runs", b'{"scenario": "pid_speed_ki_sweep.yaml", "duration": 1e300}', 400),
    ("POST", "/api/runs", b'{"scenario": "pid_speed_ki_sweep.yaml", "duration": 1e7}', 400),
    ("POST", "/api/runs", b'{"scenario": "pid_speed_ki_sweep.yaml", "plant": {"period": 1}}', 400),
    ("POST", "/api/runs", b'{"scenario": "pid_speed_ki_sweep.yaml", "mode": "x"}', 400),
    ("POST", "/api/runs", b'{"scenario": "pid_speed_ki_sweep.yaml", "label": "\\udfff"}', 400),
    ("POST", "/api/runs", b'{"scenario": "open_loop_step.yaml", "kind": "pid"}', 400),
    ("POST", "/api/runs", b'{"scenario": "pid_speed_ki_sweep.yaml", "gains": {"ki": -1}}', 400),
    ("POST", "/api/runs", b'{"scenario": "pid_speed_ki_sweep.yaml", "gains": {"kp": 1e999}}', 400),
    ("POST", "/api/runs/999/stop", b"", 404),
    ("GET", "/api/runs/999", None, 404),
    ("GET", "/api/runs/abc", None, 400),
    ("GET", "/api/runs/-1", None, 400),
    ("GET", "/api/runs/" + "9" * 40, None, 400),
    ("GET", "/api/runs/999/bag.zip", None, 404),
    ("GET", "/api/runs/999/run.csv", None, 404),
    ("GET", "/api/graph/nope.png", None, 404),
    ("GET", "/api/equations/nope", None, 404),
    ("GET", "/api/equations/%C3%A4rsmc", None, 404),
    ("GET", "/api/equations", None, 400),
    ("GET", "/api/diagram.png?model=dc_motor&view=nope", None, 400),
    ("GET", "/api/diagram.png?model=dc_motor&model=inertia", None, 400),
    ("GET", "/api/catalog?x=1", None, 400),
    ("GET", "/static/nope.js", None, 404),
    ("GET", "/nope", None, 404),
    ("PUT", "/api/runs", b"{}", 405),
    ("GET", "/api/gain", None, 405),
]


@pytest.mark.parametrize(("method", "target", "body", "status"), CLIENT_ERRORS)
def test_a_client_mistake_is_a_4xx_with_an_error(lab, method, target, body, status) -> None:
    answer = lab.request(method, target, body, {"Content-Type": "application/json"})
    assert answer.status == status, (answer.status, answer.body)
    error = answer.json()["error"]
    assert isinstance(error, str) and error and "\n" not in error


def test_list_gains_are_taken(lab) -> None:
    """An LTI law's coefficients are lists on the page: taken as such, checked by the law."""
    gains = {"numerator": [1.0], "denominator": [1.0, 0.5]}
    answer = lab.post(
        "/api/gain", {"kind": "lti", "name": "numerator", "value": [2.0], "gains": gains}
    )
    assert answer.status == 200 and answer.json() == {"ok": True, "message": "numerator = [2.0]"}
    refused = lab.post(
        "/api/gain", {"kind": "lti", "name": "numerator", "value": [1, 2, 3], "gains": gains}
    )
    assert refused.json()["ok"] is False and "must be proper" in refused.json()["message"]
    too_long = lab.post("/api/gain", {"kind": "lti", "name": "numerator", "value": [1.0] * 65})
    assert too_long.json()["ok"] is False and "at most 64 numbers" in too_long.json()["message"]


def test_since_is_checked_on_a_run(lab) -> None:
    """``since=abc`` and ``since=-1`` on a run that exists: 400; a ``since`` past the rows: none."""
    run_id = lab.post("/api/runs", {"scenario": "pid_speed_ki_sweep.yaml"}).json()["id"]
    snap = wait_for_end(lab, run_id)
    assert snap["status"] == "done", snap["message"]
    for since in ("abc", "-1", "1.5", "1e3", ""):
        answer = lab.get(f"/api/runs/{run_id}?since={since}")
        assert answer.status == 400, (since, answer.body)
        assert answer.json()["error"].startswith("since must be an integer >= 0")
    assert lab.get(f"/api/runs/{run_id}?since=999999").json()["rows"] == []
    assert lab.get(f"/api/runs/{run_id}/run.csv").body.startswith(b"t,")


def test_a_body_over_the_limit_is_413(lab) -> None:
    """Declared longer than 64 KiB, or sent chunked past it: a JSON 413 either way."""
    big = b'{"label": "' + b"x" * MAX_BODY + b'"}'
    declared = lab.post("/api/runs", raw=big)
    assert declared.status == 413, declared.body
    assert "body over 65536 bytes" in declared.json()["error"]
    chunks = (big[i : i + 4096] for i in range(0, len(big), 4096))
    chunked = lab.request("POST", "/api/gain", chunks, {"Content-Type": "application/json"})
    assert chunked.status == 413, chunked.body
    assert chunked.json()["error"]
    ok = lab.post("/api/gain", {"kind": "pid", "name": "ki", "value": 10.0})
    assert ok.status == 200 and ok.json()["ok"] is True


def test_runs_beyond_the_limit_get_429_and_a_stopped_run_frees_its_place(tmp_path) -> None:
    """A lab with ``max_runs=2``: two long in-process runs go, a third is refused with the
    reason; stopping one ends it as ``stopped`` (no bag), and a new run is then accepted."""
    long_run = {"scenario": "pid_speed_ki_sweep.yaml", "duration": 900.0}
    with serve(tmp_path / "lab", max_runs=2) as (_, port):
        lab = LabClient(port)
        ids = [lab.post("/api/runs", long_run).json()["id"] for _ in range(2)]
        refused = lab.post("/api/runs", long_run)
        assert refused.status == 429, refused.body
        assert refused.json()["error"] == (
            f"2 runs are going (run {ids[0]}, {ids[1]}), the most this lab runs at once: "
            "wait for one to end or stop it"
        )
        assert lab.post(f"/api/runs/{ids[0]}/stop", raw=b"").status == 200
        stopped = wait_for_end(lab, ids[0])
        assert stopped["status"] == "stopped" and stopped["message"].startswith("stopped at t =")
        assert lab.get(f"/api/runs/{ids[0]}/bag.zip").status == 409
        deadline = time.monotonic() + 30.0
        while (third := lab.post("/api/runs", long_run)).status == 429:
            assert time.monotonic() < deadline, third.body  # the stopped run's thread ends
            time.sleep(0.05)
        assert third.status == 200, third.body
        lab.close()
    # Leaving the server stopped the runs still going (its lifespan), at their next step.


def test_the_catalog_offers_no_symbolic_link(tmp_path, planted) -> None:
    """A link in the model directory (to a file outside it) is not offered by name."""
    models = tmp_path / "models"
    models.mkdir()
    shutil.copy(MODELS / "dc_motor.yaml", models / "dc_motor.yaml")
    (models / "evil.yaml").symlink_to(planted)
    (models / "dir.yaml").mkdir()
    offered = catalog.model_files(tmp_path)
    assert list(offered) == ["dc_motor.yaml"]
    with pytest.raises(ValueError, match="no model file 'evil'"):
        catalog.model_path("evil", offered)


@pytest.mark.parametrize("host", ["0.0.0.0", "192.168.1.20", "::", "myhost.local"])
def test_an_exposed_host_warns_what_it_exposes(capsys, host) -> None:
    warn_if_exposed(host, "the lab", LAB_EXPOSES)
    warn_if_exposed(host, "the Foxglove bridge", BRIDGE_EXPOSES)
    lab_line, bridge_line = capsys.readouterr().err.splitlines()
    assert lab_line.startswith(f"warning: the lab listens on {host}: anyone who can reach")
    assert "start runs" in lab_line and "download their bags" in lab_line
    assert "set the parameters of its nodes" in bridge_line


@pytest.mark.parametrize("host", ["127.0.0.1", "127.0.1.1", "localhost", "::1"])
def test_loopback_does_not_warn(capsys, host) -> None:
    warn_if_exposed(host, "the lab", LAB_EXPOSES)
    assert capsys.readouterr().err == ""
