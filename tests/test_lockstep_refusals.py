"""Parameters that would stall a lockstep run are refused while it runs, through ROS.

A `servo-sim run` of a closed loop with two controllers (a PID driving, the op-amp PID bond
graph alongside) runs as a subprocess in a domain of its own. While it steps, this test sets
through the plant's and the controllers' parameter services every parameter that could stall
lockstep (a command source that is not one of the run's, the period, the timing mode, the
substeps, the timeouts, the duration) and checks that each is refused with its reason, that the
value read back is the old one, and that the run then finishes by itself with every step
answered: no command timeout, all steps recorded. The issue's exact command goes through the
`servo-sim param` tool. Accepting `command_source = nope` made each later step wait out the
command timeout: the run never finished within the test's deadline.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import pytest
import rclpy
import yaml
from parameter_client import ParameterClient
from rclpy.context import Context

from servo_sim.orchestration.domains import reserve_domain
from servo_sim.paths import config_dir

SERVO_SIM = str(Path(sys.executable).parent / "servo-sim")
#: s of simulated time at 1 kHz: long enough that every request lands while the plant steps.
DURATION = 20.0
STEPS = 20_000
#: s of wall time the run may take after the requests (a normal run of DURATION takes
#: 10-40 s here; one step waiting out the 5 s command timeout per step would take 28 hours).
FINISH_WITHIN = 240.0
RUN_SOURCES = "pid_controller, bond_graph_controller"

# node, parameter, value, the reason the node gives
REFUSED = (
    (
        "motor_sim",
        "command_source",
        "nope",
        f"command_source: 'nope' is not a command source of this run ({RUN_SOURCES}; "
        "empty takes any of them)",
    ),
    (  # a node of the run, but not one that sends commands
        "motor_sim",
        "command_source",
        "reference_generator",
        "command_source: 'reference_generator' is not a command source of this run",
    ),
    ("motor_sim", "period", 0.002, "period: cannot change during a run"),
    ("motor_sim", "timing_mode", "realtime", "timing_mode: cannot change during a run"),
    ("motor_sim", "substeps", 100000, "substeps: cannot change during a run"),
    ("motor_sim", "command_timeout", 3600.0, "command_timeout: cannot change during a run"),
    ("motor_sim", "command_timeout", 0.0, "command_timeout"),
    ("motor_sim", "startup_timeout", 0.001, "startup_timeout: cannot change during a run"),
    ("motor_sim", "duration", 1e6, "duration: cannot change during a run"),
    ("motor_sim", "command_sources", "nope", "command_sources: cannot change during a run"),
    ("bond_graph_controller", "substeps", 1e6, "substeps: cannot change during a run"),
    (
        "bond_graph_controller",
        "model_file",
        str(config_dir() / "models" / "arsmc_controller.yaml"),
        "model_file: cannot change during a run",
    ),
    ("pid_controller", "wait_for_subscribers", 5, "read-only"),
)


def experiment(directory: Path) -> Path:
    """A PID speed loop on the tachogenerator (driving) with the op-amp PID bond graph of the
    same gains alongside, 20 s at 1 kHz, lockstep."""
    data = {
        "name": "lockstep_refusals",
        "parameters": str(config_dir() / "motor_sim.yaml"),
        "duration": DURATION,
        # A client joining the graph mid-run has stalled a controller for ~2 s on a loaded
        # machine (test_hot_swap): the watchdog gets room, so a timeout means a real stall.
        "plant": {"period": 0.001, "command_timeout": 5.0},
        "reference": {"quantity": "omega", "profile": {"type": "step", "final": 1.0}},
        "controllers": [
            {
                "type": "pid",
                "gains": {"kp": 1.0, "ki": 100.0, "kd": 0.01, "feedback": "tach_voltage"},
            },
            {
                "type": "bond_graph",
                "gains": {
                    "model_file": str(config_dir() / "models" / "pid_opamp.yaml"),
                    "inputs": "error = tach_constant * omega_d - tach_voltage",
                    "command": "u",
                    "parameters": "k_i=100",
                    "feedback": "tach_voltage",
                },
            },
        ],
        "active": "pid_controller",
    }
    path = directory / "lockstep_refusals.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


@pytest.fixture
def held_domain():
    """A domain in 1..100 held for the whole test and handed to the run (never released)."""
    with reserve_domain() as reservation:
        yield reservation


def progress_time(stdout_log: Path) -> float:
    """The latest simulated time the plant reported on stdout (-1 before the first line)."""
    latest = -1.0
    if stdout_log.is_file():
        for line in stdout_log.read_text().splitlines():
            try:
                event = json.loads(line)
            except json.JSONDecodeError:
                continue  # a partly written last line
            if event.get("event") == "progress":
                latest = max(latest, float(event["t"]))
    return latest


def param_cli(domain: int, *argv: str) -> subprocess.CompletedProcess[str]:
    """``servo-sim param ARGV`` in ``domain``, as a user types it."""
    return subprocess.run(
        [SERVO_SIM, "param", *argv, "--domain-id", str(domain), "--timeout", "30"],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )


@pytest.mark.deadline(600)
def test_parameters_that_would_stall_lockstep_are_refused_and_the_run_finishes(
    tmp_path: Path, start_process, wait_until, ros_env, held_domain
) -> None:
    out = tmp_path / "run"
    domain = held_domain.domain_id
    env, pass_fds = held_domain.handed_to_child(ros_env)
    run = [SERVO_SIM, "run", str(experiment(tmp_path)), "--out", str(out), "--no-progress"]
    proc = start_process(
        [*run, "--domain-id", str(domain), "--timeout", "900"],
        env=env,
        pass_fds=pass_fds,
    )
    stdout_log = out / "logs" / "motor_sim.stdout"
    wait_until(
        lambda: progress_time(stdout_log) >= 0.2 or proc.poll() is not None,
        timeout=120,
        what="the plant to step past t = 0.2 s",
    )
    assert proc.poll() is None, proc.communicate()[1][-3000:]
    stepping = (time.monotonic(), progress_time(stdout_log))

    # The command, through the project's tool: refused with the reason, exit 1.
    done = param_cli(domain, "set", "motor_sim", "command_source", "nope")
    assert done.returncode == 1, (done.returncode, done.stdout, done.stderr)
    assert done.stderr == f"motor_sim rejected command_source = nope: {REFUSED[0][3]}\n"
    done = param_cli(domain, "get", "motor_sim", "command_source")
    assert (done.returncode, done.stdout) == (0, "pid_controller\n"), done.stderr

    context = Context()
    rclpy.init(context=context, domain_id=domain)
    clients: dict[str, ParameterClient] = {}
    try:
        for node, name, value, reason in REFUSED:
            client = clients.get(node) or clients.setdefault(node, ParameterClient(context, node))
            before = client.get(name)
            ok, why = client.set(name, value)
            assert not ok, f"{node}.{name} = {value!r} was accepted"
            assert why.startswith(reason) if ":" in reason else reason in why, (name, why)
            assert client.get(name) == before, f"{node}.{name} changed though refused"
        # A command source of the run, and the empty one, are accepted (and every step is
        # still answered: both controllers answer each one).
        plant = clients["motor_sim"]
        for source in ("bond_graph_controller", "", "pid_controller"):
            assert plant.set("command_source", source) == (True, ""), source
            assert plant.get("command_source") == source
        requests_done = (time.monotonic(), progress_time(stdout_log))
        assert proc.poll() is None, "the run ended before the requests were made"
    finally:
        for client in clients.values():
            client.close()
        rclpy.try_shutdown(context=context)

    try:
        _, stderr = proc.communicate(timeout=FINISH_WITHIN)
    except subprocess.TimeoutExpired:
        pytest.fail(
            f"the run did not finish within {FINISH_WITHIN} s of the requests "
            f"(plant at t = {progress_time(stdout_log)} s of {DURATION})"
        )
    finished = time.monotonic()
    assert proc.returncode == 0, stderr[-3000:]
    info = json.loads((out / "run.json").read_text())
    assert info["interrupted"] is False
    assert info["steps"] == STEPS
    assert info["command_timeouts"] == 0, "a step waited out the command timeout"
    assert info["recording_complete"] is True
    # Simulated s per wall s while the requests were made, and after them to the end (which
    # also holds the recorder's closing): the same pace within the load's spread, no stall.
    before = (requests_done[1] - stepping[1]) / (requests_done[0] - stepping[0])
    after = (DURATION - requests_done[1]) / (finished - requests_done[0])
    assert after > before / 4, f"{before:.2f} sim s/s during the requests, {after:.2f} after"
