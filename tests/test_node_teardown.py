"""A node process ends promptly once its work is done: no interpreter finalization to wait for,
and a signal during its teardown ends it at once (``motor_sim.ros.teardown``)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

HELPER = Path(__file__).parent / "helpers" / "teardown_node.py"
ROOT = Path(__file__).resolve().parents[1]


def _start(problem: str, ros_env: dict[str, str]) -> subprocess.Popen[str]:
    env = dict(ros_env, PYTHONPATH=os.pathsep.join(
        p for p in (str(HELPER.parent), ros_env.get("PYTHONPATH")) if p))  # fmt: skip
    return subprocess.Popen(
        [sys.executable, str(HELPER), problem], env=env, text=True,
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, stdin=subprocess.DEVNULL,
    )  # fmt: skip


def _wait_for_line(proc: subprocess.Popen[str], text: str, timeout: float) -> float:
    """Read stdout until a line holds ``text``; the time it came. Fails after ``timeout`` s."""
    deadline = time.monotonic() + timeout
    assert proc.stdout is not None
    for line in proc.stdout:
        if text in line:
            return time.monotonic()
        assert time.monotonic() < deadline, f"no {text!r} from the node within {timeout} s"
    pytest.fail(f"the node exited ({proc.wait()}) without printing {text!r}: {proc.stderr.read()}")


def _exit_code(proc: subprocess.Popen[str], timeout: float, what: str) -> int:
    try:
        return proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        pytest.fail(f"teardown_node did not exit within {timeout} s {what}")


@pytest.mark.deadline(90)
def test_a_torn_down_node_exits_without_waiting_for_the_interpreters_finalization(
    ros_env,
) -> None:
    proc = _start("slow_exit", ros_env)
    finished = _wait_for_line(proc, '"node_finished"', 60.0)
    # The finalization (here an atexit handler sleeping 60 s) would keep it for a minute.
    assert _exit_code(proc, 10.0, "after it finished its work") == 0
    assert time.monotonic() - finished < 10.0
    assert "Traceback" not in proc.stderr.read()


@pytest.mark.deadline(90)
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_during_the_teardown_ends_the_node_at_once(ros_env, sig) -> None:
    """servo-sim run sends SIGINT, then SIGTERM, to a node still there after EXIT_GRACE; before,
    SIGTERM only asked the (finished) node to stop, and SIGINT was a KeyboardInterrupt that a
    hang could swallow or that aborted the teardown half-way."""
    proc = _start("hang", ros_env)
    _wait_for_line(proc, "teardown_node: in teardown", 60.0)
    proc.send_signal(sig)
    assert _exit_code(proc, 5.0, f"after {sig.name} in its teardown") == -sig


def test_a_native_crash_of_the_recorder_leaves_its_python_stacks(ros_env, tmp_path) -> None:
    """A segfault in the middleware (seen once in the recorder at SIGINT on a loaded machine)
    prints every thread's Python stack to the recorder's stderr, its log in a run."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "servo_sim.recording.recorder_node", "--ros-args",
         "-p", f"output:={tmp_path / 'bag'}", "-p", "topics:=[/joint_states]"],
        env=ros_env, text=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        stdin=subprocess.DEVNULL,
    )  # fmt: skip
    assert proc.stderr is not None
    deadline = time.monotonic() + 60.0
    for line in proc.stderr:
        if "] [recorder]: recording " in line:
            break
        assert time.monotonic() < deadline, "the recorder did not start within 60 s"
    proc.send_signal(signal.SIGSEGV)
    assert _exit_code(proc, 30.0, "after SIGSEGV") == -signal.SIGSEGV
    err = proc.stderr.read()
    assert "Fatal Python error: Segmentation fault" in err, err
    assert "recorder_node.py" in err, err  # the stack shows where the main thread was
