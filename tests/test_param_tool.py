"""``servo-sim param``: a real SMC controller node in a subprocess, the tool in this process."""

from __future__ import annotations

import math
import re
import sys

import pytest

from servo_sim import cli_options
from servo_sim.tools import param as param_tool

NODE = "smc_controller"
SMC_NODE = [sys.executable, "-m", "controllers.ros.controller_node", "smc"]
START_TIMEOUT = "20"  # s: the first call also waits for the node process to come up


def invoke(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    """Run ``servo-sim param ARGV`` through a parser built with ``add_subparser`` (the CLI's
    parser class: a bad option is one line and exit 2)."""
    parser = cli_options.ArgumentParser(prog="servo-sim")
    param_tool.add_subparser(parser.add_subparsers(dest="command", required=True))
    try:
        args = parser.parse_args(["param", *argv])
        code = args.func(args)
    except SystemExit as exit_:
        code = exit_.code
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture
def smc_node(start_process, capsys):
    """The project's SMC controller node with c = 0.5, answering parameter requests."""
    proc = start_process([*SMC_NODE, "--ros-args", "-p", "c:=0.5"])
    code, _, err = invoke(capsys, "list", NODE, "--timeout", START_TIMEOUT)
    if code != 0 and proc.poll() is not None:
        err += f"the node exited with {proc.returncode}: {proc.stderr.read()[-2000:]}"
    assert code == 0, err
    yield proc
    assert proc.poll() is None, "the controller node died during the test"


def test_list_and_get(smc_node, capsys):
    code, out, _ = invoke(capsys, "list", NODE)
    assert code == 0
    names = out.split()
    assert {"c", "k", "inertia", "u_min", "u_max", "boundary_layer"} <= set(names)
    assert names == sorted(names)

    code, out, _ = invoke(capsys, "list", NODE, "--describe")
    assert code == 0
    line = next(x for x in out.splitlines() if x.startswith("c "))
    assert line.startswith("c (double): Sliding-surface slope")
    assert "[0.0 .. 1000000000.0]" in line

    assert invoke(capsys, "get", NODE, "c") == (0, "0.5\n", "")
    assert invoke(capsys, "get", NODE, "boundary_layer")[0] == 0


def test_set_accepted_then_rejected_keeps_old_value(smc_node, capsys):
    # "2" is a YAML int; c is a double parameter, so it is sent as 2.0.
    assert invoke(capsys, "set", NODE, "c", "2") == (0, f"set {NODE} c = 2.0\n", "")
    assert invoke(capsys, "get", NODE, "c") == (0, "2.0\n", "")

    # Outside the declared range: rclpy's own check rejects it.
    code, out, err = invoke(capsys, "set", NODE, "c", "-1.0")
    assert (code, out) == (1, "")
    assert err.startswith(f"{NODE} rejected c = -1.0: Parameter c out of range")
    assert err.count("\n") == 1
    # Inside the range but invalid for the law: the node's callback gives the reason.
    code, _, err = invoke(capsys, "set", NODE, "c", "0.0")
    assert (code, err) == (1, f"{NODE} rejected c = 0.0: SmcGains.c = 0.0: must be > 0\n")
    assert invoke(capsys, "get", NODE, "c") == (0, "2.0\n", "")

    assert invoke(capsys, "set", NODE, "u_max", ".inf") == (0, f"set {NODE} u_max = .inf\n", "")
    assert invoke(capsys, "get", NODE, "u_max") == (0, ".inf\n", "")


def test_unknown_parameter_is_a_user_error(smc_node, capsys):
    for argv in (["get", NODE, "nope"], ["set", NODE, "nope", "1.0"]):
        code, out, err = invoke(capsys, *argv)
        assert (code, out) == (2, "")
        assert err.startswith(f"servo-sim param: node '{NODE}' has no parameter 'nope'")
        assert err.count("\n") == 1


def test_wrong_node_is_a_user_error(capsys, ros_domain_id):
    code, out, err = invoke(capsys, "get", "no_such_node", "c", "--timeout", "0.5")
    assert (code, out) == (2, "")
    # What discovery saw may still hold a node an earlier test stopped; never the asked one.
    assert re.fullmatch(
        f"servo-sim param: no node 'no_such_node' answered on domain {ros_domain_id} within "
        r"0\.5 s \((no node seen|nodes seen: [^\n]+)\)\n",
        err,
    ), err
    assert "no_such_node" not in err.split("(", 1)[1]


def test_bad_value_and_options_are_user_errors(capsys):
    # Checked before any ROS traffic: no node needed.
    for argv, fragment in (
        (["set", NODE, "c", "{a: 1}"], "is a mapping"),
        (["set", NODE, "c", "[1"], "is not valid YAML"),
        (["set", NODE, "c", "[1, x]"], "one type"),
        (
            ["get", NODE, "c", "--domain-id", "300"],
            "--domain-id: expected a ROS domain id in 0..232",
        ),
        (["get", NODE, "c", "--timeout", "0"], "--timeout: expected a number > 0, got '0'"),
        (["set", NODE, "c", "1.0", "--timeout", "-5"], "--timeout: expected a number > 0"),
    ):
        code, out, err = invoke(capsys, *argv)
        assert (code, out) == (2, ""), argv
        assert fragment in err and err.count("\n") == 1, err


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("1.0", 1.0),
        ("5", 5),
        ("true", True),
        ("[a, b]", ["a", "b"]),
        ("[1, 2.5]", [1.0, 2.5]),
        ("'5'", "5"),
        ("sat", "sat"),
        ("-.inf", -math.inf),
    ],
)
def test_parse_value_is_yaml(text, expected):
    value = param_tool.parse_value(text)
    assert value == expected and type(value) is type(expected)


@pytest.mark.parametrize(
    ("value", "text"),
    [(0.5, "0.5"), (math.inf, ".inf"), (True, "true"), ("sat", "sat"), ([1.0, 2.0], "[1.0, 2.0]")],
)
def test_format_value_round_trips(value, text):
    assert param_tool.format_value(value) == text
    assert param_tool.parse_value(text) == value
