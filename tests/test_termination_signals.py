"""SIGTERM and SIGHUP stop ``servo-sim run``, ``replay`` and ``sweep`` as Ctrl-C does.

Each test starts the real command, sends the real signal (to the process, or to its whole
process group as ``timeout`` and a closing terminal do) and checks the exit code (128 + the
signal), that no process of the command's tree is left, and what it leaves: a readable bag and a
``run.json`` naming the signal, or the chunks a ``--resume`` continues from. The last tests send
SIGINT at chosen moments of a replay's start-up and teardown: the exit code is always the one
the command documents, never -2 (killed by SIGINT's default action).
"""

from __future__ import annotations

import contextlib
import json
import os
import pty
import select
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from process_guard import descendants
from rosbags.highlevel import AnyReader
from test_replay import make_bag
from test_study import INTERRUPTED_CHUNK, INTERRUPTED_SETS, SWEEP, _pool_workers

from servo_sim.recording.bag_reader import jazzy_typestore, read_bag
from servo_sim.study import store

ROOT = Path(__file__).resolve().parents[1]
CLI = [sys.executable, "-m", "servo_sim.cli"]
START_TIMEOUT = 120.0  # s: a loaded machine starting the command and its nodes
STOP_TIMEOUT = 90.0  # s: the nodes' stop sequence, each step bounded


def _experiment(tmp_path: Path) -> Path:
    """A 1 kHz lockstep run of 60 s: still going when the signal comes."""
    path = tmp_path / "long.yaml"
    path.write_text(f"""
name: long
model: {ROOT / "config" / "models" / "inertia.yaml"}
duration: 60.0
plant: {{period: 0.001, saturation_enabled: false, initial_position: 0.3}}
reference: {{quantity: theta, profile: {{type: sine, amplitude: 1.0, angular_frequency: 1.0}}}}
controllers:
  - type: smc
    gains: {{c: 0.5, k: 0.5, inertia: 1.0}}
""")
    return path


def _sim_time(out: Path) -> float:
    try:
        lines = (out / "logs" / "motor_sim.stdout").read_text().splitlines()
    except OSError:
        return 0.0
    times = [json.loads(ln)["t"] for ln in lines if '"progress"' in ln]
    return times[-1] if times else 0.0


def _alive(pids: set[int]) -> set[int]:
    """The processes of ``pids`` still running (not gone, not a zombie waiting to be reaped)."""
    alive = set()
    for pid in pids:
        try:
            stat = Path(f"/proc/{pid}/stat").read_text()
        except OSError:
            continue
        if stat[stat.rindex(")") + 2] != "Z":
            alive.add(pid)
    return alive


def _left(pids: set[int], grace: float = 10.0) -> set[int]:
    """The processes of ``pids`` still running ``grace`` s from now (a process exits a moment
    after the command, as multiprocessing's resource tracker on reading its pipe's end)."""
    deadline = time.monotonic() + grace
    while (alive := _alive(pids)) and time.monotonic() < deadline:
        time.sleep(0.05)
    return alive


def _send(proc: subprocess.Popen[str], sig: int, to: str) -> None:
    """``sig`` to the process, or to its process group as ``timeout`` and a terminal send it."""
    if to == "group":
        os.killpg(proc.pid, sig)
    else:
        proc.send_signal(sig)


def _finish(
    proc: subprocess.Popen[str], timeout: float = STOP_TIMEOUT, again: int | None = None
) -> tuple[str, str]:
    """Wait for the exit; with ``again``, send that signal every 20 ms meanwhile (a user
    pressing Ctrl-C repeatedly, a supervisor insisting)."""
    if again is not None:
        deadline = time.monotonic() + timeout
        while proc.poll() is None and time.monotonic() < deadline:
            _send(proc, again, "process")
            time.sleep(0.02)
    try:
        return proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        _, err = proc.communicate()
        pytest.fail(f"still running {timeout:g} s after the signal: {err[-2000:]}")


def _wait(condition, timeout: float, what: str, proc: subprocess.Popen[str]) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        assert proc.poll() is None, f"exited {proc.returncode} before {what}: {proc.stderr.read()}"
        assert time.monotonic() < deadline, f"no {what} within {timeout:g} s"
        time.sleep(0.05)


@pytest.mark.deadline(300)
@pytest.mark.parametrize(
    ("sig", "to", "repeated"),
    [
        (signal.SIGTERM, "group", False),
        (signal.SIGTERM, "process", True),
        (signal.SIGHUP, "group", False),
    ],
    ids=["SIGTERM-as-timeout-sends-it", "SIGTERM-kill-repeated", "SIGHUP-terminal-closed"],
)
def test_a_signal_stops_a_run_like_ctrl_c(tmp_path, start_process, sig, to, repeated) -> None:
    """No node left, the bag closed and readable, run.json naming the signal, exit 128 + sig,
    also when the signal keeps coming during the stop (before: the parent died silently, the
    recorder ran on as an orphan, no run.json)."""
    out = tmp_path / "run"
    proc = start_process(
        [*CLI, "run", str(_experiment(tmp_path)), "--out", str(out), "--no-progress"],
        start_new_session=True,
    )
    _wait(lambda: _sim_time(out) > 0.5, START_TIMEOUT, "0.5 s of simulated time", proc)
    tree = descendants(proc.pid)
    assert len(tree) >= 4, f"the run's node processes: {tree}"
    _send(proc, sig, to)
    _, err = _finish(proc, again=sig if repeated else None)
    name = signal.Signals(sig).name
    assert proc.returncode == 128 + sig, err
    assert f"interrupted by {name}: nodes stopped, bag closed" in err, err
    assert "Traceback" not in err, err
    assert not (left := _left(tree)), f"processes left after {name}: {left}"
    info = json.loads((out / "run.json").read_text())
    assert info["interrupted"] is True and info["interrupted_by"] == name
    assert info["recording_complete"] is True and info["failure"] is None
    assert set(info["exit_codes"].values()) == {0}, info["exit_codes"]
    with AnyReader([out / "bag"], default_typestore=jazzy_typestore()) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        assert sum(1 for _ in reader.messages()) == sum(counts.values())
    assert counts["/joint_states"] == info["steps"] + 1 > 500
    assert not read_bag(out / "bag").truncated


def _pending(pid: int, sig: int) -> bool:
    """``sig`` sent to process ``pid`` and not delivered yet (/proc/PID/status, ShdPnd)."""
    status = Path(f"/proc/{pid}/status").read_text()
    pending = next(line.split()[1] for line in status.splitlines() if line.startswith("ShdPnd"))
    return bool(int(pending, 16) & (1 << (sig - 1)))


def _on_terminal(argv: list[str], env: dict[str, str]) -> tuple[int, int]:
    """``argv`` started on a new pseudo-terminal, as in a terminal window: (pid, master fd)."""
    pid, master = pty.fork()
    if pid == 0:  # the child: its session's controlling terminal is the pty
        try:
            os.execve(argv[0], argv, env)
        finally:
            os._exit(127)
    return pid, master


@pytest.mark.deadline(300)
def test_closing_the_terminal_stops_a_run_like_ctrl_c(tmp_path, ros_env) -> None:
    """A terminal window closed under a run with its progress bar: the kernel hangs the terminal
    up (SIGHUP, and every write to it fails); the nodes stop, the bag is closed, run.json names
    SIGHUP and the exit code is 129 (before: the last message's write failed, exit 1)."""
    out = tmp_path / "run"
    pid, master = _on_terminal(
        [*CLI, "run", str(_experiment(tmp_path)), "--out", str(out)], ros_env
    )
    seen = bytearray()
    try:
        deadline = time.monotonic() + START_TIMEOUT
        while _sim_time(out) <= 0.5:  # drain the terminal meanwhile: a full one blocks writers
            assert time.monotonic() < deadline, f"the run did not get going: {bytes(seen)!r}"
            if select.select([master], [], [], 0.1)[0]:
                with contextlib.suppress(OSError):
                    seen += os.read(master, 65536)
        tree = descendants(pid)
        assert len(tree) >= 4, f"the run's node processes: {tree}"
    finally:
        os.close(master)  # the window closes
    deadline = time.monotonic() + STOP_TIMEOUT
    while (done := os.waitpid(pid, os.WNOHANG))[0] == 0:
        if time.monotonic() > deadline:
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
            pytest.fail(f"still running {STOP_TIMEOUT:g} s after the terminal closed")
        time.sleep(0.05)
    assert os.waitstatus_to_exitcode(done[1]) == 129
    assert not (left := _left(tree)), f"processes left after the hang-up: {left}"
    info = json.loads((out / "run.json").read_text())
    assert info["interrupted_by"] == "SIGHUP" and info["recording_complete"] is True
    assert not read_bag(out / "bag").truncated


def _subscriber(rclpy_context):
    """A /joint_states subscription in the test's domain: (executor, node, received)."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState

    from motor_sim.ros.qos import RELIABLE_ALL

    node = rclpy.create_node(
        "termination_probe", context=rclpy_context, start_parameter_services=False
    )
    received: list[object] = []
    node.create_subscription(JointState, "/joint_states", received.append, RELIABLE_ALL)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)
    return executor, node, received


@pytest.mark.deadline(240)
@pytest.mark.parametrize(
    ("sig", "loop", "code"),
    [
        (signal.SIGTERM, True, 143),
        (signal.SIGHUP, True, 129),
        (signal.SIGTERM, False, 143),
        (signal.SIGINT, True, 0),  # Ctrl-C ends --loop normally, as documented
        (signal.SIGINT, False, 130),
    ],
    ids=["SIGTERM-loop", "SIGHUP-loop", "SIGTERM", "SIGINT-loop", "SIGINT"],
)
def test_a_signal_stops_a_replay_like_ctrl_c(
    tmp_path, start_process, rclpy_context, sig, loop, code
) -> None:
    """A replay publishing to a subscriber stops, destroys its node and exits with the code of
    the signal (before: SIGTERM and SIGHUP killed it by their default action, -15 and -1)."""
    from motor_sim.ros.executors import release

    bag = make_bag(tmp_path / "bag", n=200)  # 2 s of log time: 200 s at --rate 0.01
    executor, node, received = _subscriber(rclpy_context)
    argv = [*CLI, "replay", str(bag), "--topics", "joint_states", "--no-clock", "--rate", "0.01"]
    argv += ["--wait-subscribers", "1"]
    proc = start_process([*argv, *(["--loop"] if loop else [])], start_new_session=True)
    try:
        deadline = time.monotonic() + START_TIMEOUT
        while not received:
            assert proc.poll() is None, f"replay exited {proc.returncode}: {proc.stderr.read()}"
            assert time.monotonic() < deadline, "no /joint_states from the replay"
            executor.spin_once(timeout_sec=0.1)
        _send(proc, sig, "group")
        out, err = _finish(proc)
    finally:
        release(executor, node)
        node.destroy_node()
    assert proc.returncode == code, f"{err}\nstdout: {out}"
    assert "Traceback" not in err, err
    note = "interrupted" if sig == signal.SIGINT else f"interrupted by {signal.Signals(sig).name}"
    assert out.startswith("replayed ") and f"({note})" in out, out


@pytest.mark.deadline(600)
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP], ids=lambda s: s.name)
def test_a_signal_stops_a_sweep_and_keeps_what_was_done(tmp_path, start_process, sig) -> None:
    """``timeout``'s SIGTERM (or a closed terminal's SIGHUP) reaches the whole process group:
    the pool's workers ignore it, the study loop keeps the chunks done, records the signal and
    exits 128 + sig; no worker is left and --resume completes the study."""
    cut = tmp_path / "cut"
    proc = start_process([*SWEEP, "--out", str(cut)], start_new_session=True)
    _wait(lambda: list((cut / store.CHUNKS).glob("chunk-*.parquet")), 300, "a kept chunk", proc)
    workers = set(_pool_workers(proc.pid))
    tree = descendants(proc.pid)  # the workers and multiprocessing's resource tracker
    assert workers and workers <= tree
    for pid in workers:  # paused while the signal lands: the study cannot finish in between
        os.kill(pid, signal.SIGSTOP)
    try:
        os.killpg(proc.pid, sig)
        _wait(lambda: not _pending(proc.pid, sig), 60, "the study loop taking it", proc)
    finally:
        for pid in workers:
            os.kill(pid, signal.SIGCONT)
    _, err = proc.communicate(timeout=300)
    name = signal.Signals(sig).name
    assert proc.returncode == 128 + sig, err
    assert f"interrupted by {name}" in err and "--resume continues" in err, err
    assert "Traceback" not in err, err
    assert not (left := _left(tree)), f"processes left after {name}: {left}"
    record = store.read_record(cut)
    assert record["status"] == "interrupted" and record["runs"][-1]["interrupted_by"] == name
    kept = len(list((cut / store.CHUNKS).glob("chunk-*.parquet")))
    n_chunks = INTERRUPTED_SETS // INTERRUPTED_CHUNK
    assert 0 < kept < n_chunks and not (cut / store.RESULTS).exists()
    subprocess.run([*SWEEP[:4], str(cut), "--resume", "--no-progress"], check=True, timeout=600)
    record = store.read_record(cut)
    assert record["status"] == "complete"
    assert record["runs"][-1]["computed_chunks"] == n_chunks - kept


def _takes_sigterm(pid: int) -> bool:
    """Whether process ``pid`` has a handler for SIGTERM: servo-sim's main has begun (only
    :func:`servo_sim.termination.as_ctrl_c` sets one; before, the interpreter starts and
    imports ``servo_sim.cli``, where Ctrl-C is Python's own: a traceback, exit -2)."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("SigCgt:"):
            return bool(int(line.split()[1], 16) & (1 << (signal.SIGTERM - 1)))
    return False


@pytest.mark.deadline(240)
@pytest.mark.parametrize(
    ("moment", "codes"),
    [
        ("as main begins", {130}),
        ("as the bridge is announced", {0, 130}),  # replay() may not have reached its loop
        ("in the loop, 0.5 s", {0}),
        ("in the loop, 1.0 s", {0}),
        ("in the loop, 1.5 s", {0}),
        ("in the loop, 1.0 s, then every 20 ms until it exits", {0}),
    ],
)
def test_ctrl_c_at_any_moment_of_a_looping_replay_exits_as_documented(
    start_process, tmp_path, moment, codes
) -> None:
    """``replay --loop --foxglove``: Ctrl-C ends the loop normally (0), or the start-up (130);
    never -2, the process killed by SIGINT. It came two ways: a KeyboardInterrupt raised inside
    an exec'd string (rosbags makes its message classes so for every bag it opens, once per
    loop at --rate 0) made CPython 3.11 end the process by SIGINT after main had returned 0
    (3 of 12 single Ctrl-C here); and a second Ctrl-C during the teardown or the interpreter's
    finalization (-2, or -6 from a C++ thread torn down half-way)."""
    bag = make_bag(tmp_path / "bag", n=200)
    proc = start_process(
        [*CLI, "replay", str(bag), "--topics", "joint_states", "--no-clock", "--rate", "0",
         "--loop", "--foxglove", "0"]
    )  # fmt: skip
    again = None
    if moment == "as main begins":
        _wait(lambda: _takes_sigterm(proc.pid), START_TIMEOUT, "servo-sim's main", proc)
    else:
        deadline = time.monotonic() + START_TIMEOUT
        while not (line := proc.stderr.readline()).startswith("Foxglove bridge on"):
            assert line and time.monotonic() < deadline, f"no bridge announced ({proc.poll()})"
        if moment.startswith("in the loop"):
            time.sleep(float(moment.split()[3]))  # "in the loop, 1.0 s"
            again = signal.SIGINT if "every 20 ms" in moment else None
    proc.send_signal(signal.SIGINT)
    out, err = _finish(proc, again=again)
    assert proc.returncode in codes, f"exit {proc.returncode}: {err}\nstdout: {out}"
    assert "Traceback" not in err, err
    if proc.returncode == 0:
        assert out.startswith("replayed ") and "(interrupted)" in out, out
    else:
        assert "servo-sim replay: interrupted" in err, err


HELPERS = Path(__file__).parent / "helpers"


@pytest.mark.parametrize(("extra", "code"), [([], 0), (["--reraise"], 130)], ids=["caught", "main"])
def test_a_caught_ctrl_c_from_an_exec_keeps_the_exit_code(extra, code) -> None:
    """The exit code is the one main returns, also when the KeyboardInterrupt that the command
    (or main) caught passed through an exec'd string: CPython 3.11 marks it unhandled and, for
    ``python -m``, ends the process by SIGINT (-2) instead."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        p for p in (str(HELPERS), os.environ.get("PYTHONPATH")) if p))  # fmt: skip
    done = subprocess.run(
        [sys.executable, "-m", "exec_interrupt", *extra],
        capture_output=True, text=True, timeout=120, env=env,
    )  # fmt: skip
    assert done.returncode == code, done.stderr
    assert "Traceback" not in done.stderr, done.stderr
