"""Shared fixtures: an isolated ROS 2 graph per test process, private rclpy contexts, processes.

Isolation: every pytest process claims one ROS_DOMAIN_ID in 215..231 with an exclusive lock
file, so concurrent test runs on one machine never share a graph (runs take 1..100; ids 102..214
put Fast DDS's UDP ports inside Linux's ephemeral range 32768..60999, where another socket may
hold them, which ROS's docs advise against), and discovery is limited to this host
(ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST). The variables are set in ``os.environ`` before any
test runs, so they hold for the test process and, through ``ros_env``, for the subprocesses it
starts.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
import temp_guard
from process_guard import DEFAULT_DEADLINE, Deadline, descendants, describe, stop_leftovers

from servo_sim import blas_threads

# One BLAS thread in the suite and the nodes it starts, as the servo-sim command gives its runs
# (set here, before a test module imports numpy).
blas_threads.pin()

DOMAIN_IDS = range(215, 232)


def pytest_configure(config: pytest.Config) -> None:
    # Started in the background by a shell without job control (`cmd &` in a script), the
    # suite inherits SIGINT ignored, and so would every process it starts: the tests of Ctrl-C
    # would then see a sweep or a replay ignore it. They test the default a terminal gives.
    if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    config.stash[_PRIVATE_TMP] = temp_guard.isolate()
    config.addinivalue_line(
        "markers",
        f"deadline(seconds): fail the test after this many seconds (default {DEFAULT_DEADLINE:g}), "
        "naming the processes still running",
    )


#: Test modules whose tests start ROS nodes or node processes (besides the fixtures below).
ROS_MODULES = frozenset(
    {
        "test_controller_node",
        "test_custom_controller_ros",
        "test_faults",
        "test_foxglove_bridge",
        "test_hot_swap",
        "test_lab",
        "test_node_parameters",
        "test_param_tool",
        "test_realtime",
        "test_recorder",
        "test_replay",
        "test_ros_runs",
        "test_shutdown_hang",
        "test_split_hosts",
        "test_stress_runs",
    }
)
#: Fixtures that mean a test talks DDS.
ROS_FIXTURES = frozenset({"rclpy_context", "start_process", "ros_env"})
#: Test modules that take long (minutes on two cores) and are not needed for a quick check.
SLOW_MODULES = frozenset(
    {
        "test_bench",
        "test_closed_loop",
        "test_colcon",
        "test_faults",
        "test_fuzz_files",
        "test_lab",
        "test_reproduce",
        "test_stress_runs",
    }
)
BENCH_MODULES = frozenset({"test_bench"})
#: Single tests that take long in otherwise quick modules (process pools, a Dask cluster).
SLOW_TESTS = frozenset(
    {
        "test_interrupted_then_resumed_equals_uninterrupted",
        "test_loopback_dask_cluster_gives_the_same_bytes",
    }
)


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Mark tests ``ros``, ``slow`` and ``bench`` by module and fixtures (see pytest.ini)."""
    for item in items:
        module = item.module.__name__.rsplit(".", 1)[-1] if item.module else ""
        if module in ROS_MODULES or ROS_FIXTURES & set(getattr(item, "fixturenames", ())):
            item.add_marker(pytest.mark.ros)
        if module in SLOW_MODULES or item.originalname in SLOW_TESTS:
            item.add_marker(pytest.mark.slow)
        if module in BENCH_MODULES:
            item.add_marker(pytest.mark.bench)


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item: pytest.Item, nextitem: pytest.Item | None):
    """Every test runs under a deadline and must not leave child processes running."""
    marker = item.get_closest_marker("deadline")
    deadline = Deadline(
        float(marker.args[0]) if marker else DEFAULT_DEADLINE, item.nodeid, _LONG_LIVED
    )
    item.stash[_BEFORE] = descendants()
    deadline.arm()
    try:
        yield
    finally:
        deadline.disarm()


@pytest.hookimpl(hookwrapper=True)
def pytest_fixture_setup(fixturedef: pytest.FixtureDef, request: pytest.FixtureRequest):
    """Processes a module or session fixture starts (a browser) outlive the test that set it up."""
    if fixturedef.scope == "function":
        yield
        return
    before = descendants()
    yield
    _LONG_LIVED.update(descendants() - before)


@pytest.fixture(autouse=True)
def _no_leftover_processes(request: pytest.FixtureRequest) -> Iterator[None]:
    """Fail a test that leaves a child process running (the process is killed)."""
    yield
    left = stop_leftovers(request.node.stash[_BEFORE], _LONG_LIVED)
    if left:
        pytest.fail(f"{request.node.nodeid} left processes running (killed): {describe(left)}")


def pytest_unconfigure(config: pytest.Config) -> None:
    if _PRIVATE_TMP in config.stash:
        temp_guard.finish(config.stash[_PRIVATE_TMP])


@pytest.fixture(autouse=True)
def _no_temp_leaks(request: pytest.FixtureRequest) -> Iterator[None]:
    """Fail a test that leaves files or directories in the temp directory (they are removed)."""
    private = request.config.stash[_PRIVATE_TMP]
    before = temp_guard.entries(private)
    yield
    left = temp_guard.entries(private) - before
    if left:
        temp_guard.remove_entries(private, left)
        pytest.fail(f"{request.node.nodeid} left in the temp directory (removed): {sorted(left)}")


_BEFORE = pytest.StashKey[set]()
_LONG_LIVED: set[int] = set()
_PRIVATE_TMP = pytest.StashKey[Path]()
VENV_BIN = Path(sys.executable).parent
LOCK_DIR = temp_guard.SYSTEM_TMP / "servo_sim_ros_domains"


def _claim_domain_id() -> tuple[int, Any]:
    """Lock and return a free domain id; the lock lives as long as the returned file object."""
    LOCK_DIR.mkdir(exist_ok=True)
    start = os.getpid() % len(DOMAIN_IDS)
    for offset in range(len(DOMAIN_IDS)):
        domain_id = DOMAIN_IDS[(start + offset) % len(DOMAIN_IDS)]
        handle = (LOCK_DIR / f"{domain_id}.lock").open("a")
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.close()
            continue
        return domain_id, handle
    raise RuntimeError(f"all ROS domain ids {DOMAIN_IDS} are in use by other test runs")


@pytest.fixture(scope="session", autouse=True)
def model_cache_dir() -> Iterator[Path]:
    """A private derived-model cache (motor_sim.model_cache) for the session, removed after."""
    saved = os.environ.get("SERVO_SIM_CACHE")
    with tempfile.TemporaryDirectory(prefix="servo_sim_cache_") as directory:
        os.environ["SERVO_SIM_CACHE"] = directory
        try:
            yield Path(directory)
        finally:
            if saved is None:
                os.environ.pop("SERVO_SIM_CACHE", None)
            else:
                os.environ["SERVO_SIM_CACHE"] = saved


@pytest.fixture(scope="session", autouse=True)
def ros_domain_id() -> Iterator[int]:
    """This test process's ROS_DOMAIN_ID, exported to os.environ with LOCALHOST discovery."""
    domain_id, lock = _claim_domain_id()
    saved = {k: os.environ.get(k) for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")}
    os.environ["ROS_DOMAIN_ID"] = str(domain_id)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ.pop("ROS_STATIC_PEERS", None)
    os.environ.pop("ROS_LOCALHOST_ONLY", None)  # deprecated; conflicts with the range setting
    try:
        yield domain_id
    finally:
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value
        lock.close()


@pytest.fixture
def ros_env(ros_domain_id: int) -> dict[str, str]:
    """Environment for ROS subprocesses: this process's isolated domain, unbuffered output."""
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(ros_domain_id)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["PYTHONUNBUFFERED"] = "1"
    return env


@pytest.fixture
def rclpy_context(ros_domain_id: int) -> Iterator[Any]:
    """A private, initialized rclpy Context (create nodes with ``context=rclpy_context``)."""
    import rclpy
    from rclpy.context import Context

    context = Context()
    rclpy.init(context=context, domain_id=ros_domain_id)
    try:
        yield context
    finally:
        rclpy.try_shutdown(context=context)


@pytest.fixture
def start_process(ros_env: dict[str, str]) -> Iterator[Callable[..., subprocess.Popen[str]]]:
    """Factory: start a subprocess in the isolated ROS environment; leftovers are killed."""
    started: list[subprocess.Popen[str]] = []

    def start(args: list[str], **kwargs: Any) -> subprocess.Popen[str]:
        kwargs.setdefault("env", ros_env)
        kwargs.setdefault("stdout", subprocess.PIPE)
        kwargs.setdefault("stderr", subprocess.PIPE)
        proc = subprocess.Popen(args, text=True, **kwargs)
        started.append(proc)
        return proc

    yield start
    for proc in started:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=5)
        for stream in (proc.stdout, proc.stderr):
            if stream is not None:
                with contextlib.suppress(OSError):
                    stream.close()


def wait_until(condition: Callable[[], Any], timeout: float, what: str, poll: float = 0.02) -> Any:
    """Poll ``condition`` until it returns a truthy value (returned) or fail after ``timeout`` s."""
    deadline = time.monotonic() + timeout
    while True:
        value = condition()
        if value:
            return value
        if time.monotonic() > deadline:
            pytest.fail(f"timed out after {timeout} s waiting for {what}")
        time.sleep(poll)


@pytest.fixture(name="wait_until")
def wait_until_fixture() -> Callable[..., Any]:
    """:func:`wait_until` as a fixture (test modules do not import conftest)."""
    return wait_until
