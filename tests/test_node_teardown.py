"""A node process ends promptly once its work is done: no interpreter finalization to wait for,
a signal during its teardown ends it at once (``motor_sim.ros.teardown``), and a peer leaving
while its participant is deleted does not stall it (``motor_sim.ros.participant_teardown``)."""

from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

HELPER = Path(__file__).parent / "helpers" / "teardown_node.py"
PEER = HELPER.parent / "discovery_peer.py"
ROOT = Path(__file__).resolve().parents[1]


def _start(
    problem: str, ros_env: dict[str, str], stdin: int = subprocess.DEVNULL, script: Path = HELPER
) -> subprocess.Popen[str]:
    env = dict(ros_env, PYTHONPATH=os.pathsep.join(
        p for p in (str(HELPER.parent), ros_env.get("PYTHONPATH")) if p))  # fmt: skip
    return subprocess.Popen(
        [sys.executable, str(script), *([problem] if problem else [])], env=env, text=True,
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, stdin=stdin,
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


#: The DomainParticipant::set_listener overload rmw_fastrtps' destroy_participant ends up in.
SET_LISTENER = (
    "eprosima::fastdds::dds::DomainParticipant::set_listener(eprosima::fastdds::dds::"
    "DomainParticipantListener*, eprosima::fastdds::dds::StatusMask const&, "
    "std::chrono::duration<long, std::ratio<1l, 1l> >)"
)
#: rmw_fastrtps' participant-discovery callback: Fast DDS calls it inside its callback guard.
CALLBACK = "ParticipantListener::on_participant_discovery"


class _Gdb:
    """gdb in non-stop mode attached to a process: a breakpoint stops only the thread that hits
    it, the others run on."""

    def __init__(self, pid: int, breakpoints: list[str]) -> None:
        argv = ["gdb", "-q", "-nx", "-ex", "set pagination off", "-ex", "set confirm off",
                "-ex", "set non-stop on", "-ex", f"attach {pid}",
                *[arg for b in breakpoints for arg in ("-ex", f"break '{b}'")]]  # fmt: skip
        self.proc = subprocess.Popen(
            argv, text=True, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT, bufsize=1,
        )  # fmt: skip
        self.lines: list[str] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.lines.append(line)

    def send(self, command: str) -> None:
        assert self.proc.stdin is not None
        self.proc.stdin.write(command + "\n")
        self.proc.stdin.flush()

    def wait_for(self, pattern: str, timeout: float = 120.0) -> re.Match[str]:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            for line in list(self.lines):
                if "ptrace: Operation not permitted" in line:
                    pytest.skip("gdb may not attach to the node (ptrace not permitted)")
                if found := re.search(pattern, line):
                    return found
            time.sleep(0.05)
        pytest.fail(f"gdb: no {pattern!r} within {timeout:g} s: {''.join(self.lines)[-3000:]}")

    def close(self) -> None:
        if self.proc.poll() is None:
            self.send("detach")
            self.send("quit")
            try:
                self.proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()


def _line(proc: subprocess.Popen[str], text: str) -> None:
    _wait_for_line(proc, text, 60.0)


@pytest.mark.skipif(shutil.which("gdb") is None, reason="needs gdb (non-stop breakpoints)")
@pytest.mark.deadline(300)
def test_a_peer_leaving_as_the_participant_is_deleted_does_not_stall_the_teardown(ros_env):
    """The stuck teardowns: a peer's participant-removed callback in progress (held here at a
    breakpoint) when the node's teardown reaches DomainParticipant::set_listener. rmw's call
    waits with no time limit, which Fast DDS 2.14 turns into a spin that holds the mutex the
    callback needs to finish: the node never exited (minutes). The node now detaches the
    listener first with a bounded wait, which lets the callback finish."""
    peer = _start("", ros_env, subprocess.PIPE, PEER)
    node = _start("on_stdin", ros_env, subprocess.PIPE)
    gdb = None
    try:
        _line(peer, "discovery_peer: ready")
        _line(node, "teardown_node: waiting")
        time.sleep(2.0)  # the node's participant has discovered the peer's
        gdb = _Gdb(node.pid, [SET_LISTENER, CALLBACK])
        gdb.wait_for(r"Breakpoint 2 at")
        time.sleep(1.0)  # the attach has stopped every thread; now run them all
        gdb.send("continue -a &")
        gdb.wait_for(r"Continuing")
        node.stdin.write("done\n")
        node.stdin.flush()  # the node's work ends; its teardown stops at set_listener
        main = gdb.wait_for(r'Thread (\d+) "python" hit Breakpoint 1').group(1)
        peer.stdin.write("leave\n")
        peer.stdin.flush()  # the node's receive thread runs the participant-removed callback
        receiver = gdb.wait_for(r'Thread (\d+) "([^"]+)" hit Breakpoint 2').group(1)
        gdb.send("delete")
        gdb.send(f"thread {main}")
        gdb.send("continue &")  # set_listener runs while the callback is in progress
        time.sleep(1.0)
        gdb.send(f"thread {receiver}")
        gdb.send("continue &")  # the callback may finish now
        time.sleep(0.5)
        gdb.close()
        code = _exit_code(node, 20.0, "after the peer's callback was released")
        assert code == 0, node.stderr.read()
    finally:
        if gdb is not None:
            gdb.close()
        for proc in (node, peer):
            if proc.poll() is None:
                proc.kill()
            proc.wait()
