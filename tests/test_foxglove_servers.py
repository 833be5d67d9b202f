"""The Foxglove bridge as the CLI starts it: ``servo-sim replay --foxglove`` seen by a protocol
client (what it decodes equals the bag), and both ``run --foxglove`` and ``replay --foxglove``
stopped by Ctrl-C, SIGTERM and SIGHUP: a clean exit, no process left of the tree, the port
free again.
"""

from __future__ import annotations

import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from foxglove_client import FoxgloveClient
from listening import tcp_listening
from process_guard import descendants
from test_foxglove_bridge import _bag_samples, _joint

from servo_sim.experiment import load_experiments
from servo_sim.paths import config_dir
from servo_sim.sim.in_process import run_in_process

CLI = [sys.executable, "-m", "servo_sim.cli"]
START_TIMEOUT = 90.0
STOP_TIMEOUT = 60.0
SPEED_STEP = config_dir() / "experiments" / "pid_speed_ki_sweep.yaml"


def _bridge_url(proc: subprocess.Popen[str]) -> str:
    """The URL the CLI announces on stderr ("Foxglove bridge on ws://... (layouts: ...)")."""
    deadline = time.monotonic() + START_TIMEOUT
    seen = []
    while True:
        assert proc.poll() is None, f"exited {proc.returncode}: {''.join(seen)}{proc.stderr.read()}"
        assert time.monotonic() < deadline, f"no bridge announced in time: {''.join(seen)}"
        line = proc.stderr.readline()
        seen.append(line)
        if line.startswith("Foxglove bridge on "):
            return line.split()[3]


def _port(url: str) -> int:
    return int(url.rsplit(":", 1)[1])


def _listening(port: int) -> bool:
    """Whether anything accepts connections on 127.0.0.1:``port``."""
    with socket.socket() as s:
        s.settimeout(2.0)
        return s.connect_ex(("127.0.0.1", port)) == 0


def _catches(pid: int, sig: int) -> bool:
    """Whether process ``pid`` has a handler for ``sig`` (its SigCgt mask in /proc)."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("SigCgt:"):
            return bool(int(line.split()[1], 16) & (1 << (sig - 1)))
    return False


def _stop(proc: subprocess.Popen[str], sig: int = signal.SIGINT) -> tuple[int, str]:
    """Ctrl-C as a terminal sends it (or ``sig``); the exit code and what the process said
    after it (the rest of stderr, then stdout, and whether it still caught it when sent)."""
    name = signal.Signals(sig).name
    assert proc.poll() is None, f"exited {proc.returncode} before {name}"
    caught = _catches(proc.pid, sig)
    proc.send_signal(sig)
    try:
        out, err = proc.communicate(timeout=STOP_TIMEOUT)
    except subprocess.TimeoutExpired:
        proc.kill()
        pytest.fail(f"still running {STOP_TIMEOUT:g} s after {name}")
    return proc.returncode, f"{err}\nstdout: {out}\n{name} caught when sent: {caught}"


def _long_run(tmp: Path) -> Path:
    """The PID speed step as one 600 s run (no sweep): still going when Ctrl-C comes."""
    text = SPEED_STEP.read_text().replace("../motor_sim.yaml", str(config_dir() / "motor_sim.yaml"))
    text = text.replace("duration: 0.3", "duration: 600.0").split("\nsweep:")[0] + "\n"
    path = tmp / "long_speed_step.yaml"
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def speed_bag(tmp_path_factory) -> Path:
    """A 1 s PID speed-step bag (1001 /joint_states samples), recorded in-process."""
    (exp,) = load_experiments(SPEED_STEP, {"duration": 1.0, "sweep": None})
    out = tmp_path_factory.mktemp("replay-bag") / "run"
    run_in_process(exp, out, progress=False)
    return out / "bag"


def test_a_replay_through_the_bridge_decodes_equal_to_the_bag(speed_bag, start_process) -> None:
    """A viewer subscribing to a looping ``replay --foxglove`` at any moment receives, from
    then on, the bag's /joint_states one after the other, wrapping round at the end (over
    more than a whole loop); Ctrl-C then ends it with 0 and frees the port."""
    bag = [sample for _, sample in _bag_samples(speed_bag, "/joint_states")]
    proc = start_process(
        [*CLI, "replay", str(speed_bag), "--topics", "joint_states", "--loop", "--foxglove", "0"]
    )
    url = _bridge_url(proc)
    assert tcp_listening(proc.pid) == {("127.0.0.1", _port(url))}  # loopback unless asked
    with FoxgloveClient(url, timeout=60.0) as client:
        assert client.ws.subprotocol == "foxglove.sdk.v1"
        client.subscribe("/joint_states")
        client.wait(
            lambda: len(client.messages.get("/joint_states", [])) > 1.5 * len(bag),
            "one and a half loops of /joint_states",
            timeout=120.0,
        )
        received = [_joint(m) for _, m in client.decoded("/joint_states")]
    exit_code, err = _stop(proc)
    assert exit_code == 0, err
    assert not _listening(_port(url)), "the bridge's port still accepts connections"
    first = bag.index(received[0])
    expected = [bag[(first + n) % len(bag)] for n in range(len(received))]
    assert received == expected


@pytest.mark.parametrize("command", ["run", "replay"])
@pytest.mark.parametrize(
    ("sig", "code"), [(signal.SIGINT, 130), (signal.SIGTERM, 143), (signal.SIGHUP, 129)]
)
def test_a_signal_stops_the_bridge_with_no_orphan(
    command, sig, code, speed_bag, start_process, tmp_path
) -> None:
    """With a viewer connected and the run (its node processes) or replay going, Ctrl-C,
    SIGTERM (timeout, systemd, docker) or SIGHUP (a closed terminal): the CLI exits as it
    documents (130, 143, 129), every process of its tree is gone, the viewer's connection is
    closed and the bridge's port accepts no connection any more."""
    if command == "run":
        args = ["run", str(_long_run(tmp_path)), "--out", str(tmp_path / "run"), "--no-progress"]
    else:
        args = ["replay", str(speed_bag), "--rate", "0.01"]
    proc = start_process([*CLI, *args, "--foxglove", "0"])
    url = _bridge_url(proc)
    with FoxgloveClient(url, timeout=60.0) as client:
        client.subscribe("/joint_states")
        client.wait(lambda: client.messages.get("/joint_states"), "a /joint_states sample", 120.0)
        tree = descendants(proc.pid)
        if command == "run":
            assert len(tree) >= 3, f"the run's node processes: {tree}"
        exit_code, err = _stop(proc, sig)
        client.wait(lambda: client.closed, "close of the viewer's connection", timeout=30.0)
    assert exit_code == code, err
    alive = {p for p in tree if Path(f"/proc/{p}").exists()}
    assert not alive, f"orphan processes after Ctrl-C: {alive}"
    assert not _listening(_port(url)), "the bridge's port still accepts connections"
