"""``servo-sim run``: one experiment through real ROS processes, recorded to a rosbag2 bag.

The plant, the node driving it and the recorder each run in their own process, in a domain of
their own with localhost discovery. The plant waits until everyone is matched before step 0, the
recorder finishes once every publisher's final report is matched by what it received, and
``run.json`` records what ran and how many messages crossed.
"""

from __future__ import annotations

import signal
import sys
import threading
import time
from collections.abc import Callable
from contextlib import AbstractContextManager, nullcontext
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from motor_sim.ros.backpressure import ACK_TIMEOUT
from motor_sim.ros_params import write_node_parameters
from servo_sim import run_files
from servo_sim.experiment import Experiment
from servo_sim.isolation import reserve_domain
from servo_sim.processes import NodeProcess
from servo_sim.progress import Progress
from servo_sim.split_hosts import SplitHosts
from servo_sim.topology import MODULES, RECORDER_FINISH_TIMEOUT, RECORDER_NODE, node_parameters


class RunError(RuntimeError):
    """A run could not complete; the message says which node failed and when."""

    def __init__(self, message: str, exit_code: int = 1) -> None:
        super().__init__(message)
        self.exit_code = exit_code


@dataclass
class RunResult:
    """Where a run's outputs are and how it ended."""

    out: Path
    bag: Path
    summary: dict[str, Any]


def run_experiment(
    exp: Experiment,
    out: Path,
    overwrite: bool = False,
    progress: bool = True,
    on_progress: Callable[[float], None] | None = None,
    wall_timeout: float | None = None,
    domain_id: int | None = None,
    split_hosts: bool = False,
    observer: Callable[[int], AbstractContextManager] | None = None,
    stop_requested: Callable[[], bool] | None = None,
) -> RunResult:
    """Run ``exp`` through ROS processes into ``out``; raises :class:`RunError` on failure.

    ``observer(domain_id)`` gives a context entered before the nodes start and left after they
    stopped, for one more subscriber of every topic (the lab's live view, the Foxglove bridge);
    the nodes wait for it as for the recorder. ``stop_requested()`` true stops the run as
    Ctrl-C does (a caller outside the main thread, where no signal handler can be set).
    """
    out = run_files.prepare_output(out, overwrite)
    bag = out / "bag"
    params = node_parameters(
        exp, bag, run_files.plant_outputs(exp), observers=0 if observer is None else 1
    )
    (out / "params").mkdir()
    (out / "logs").mkdir()
    for node, values in params.items():
        write_node_parameters(out / "params" / f"{node}.yaml", node, values)
    modules = {name: MODULES[name] for name in (RECORDER_NODE, *exp.driver_nodes, "motor_sim")}
    bar = Progress(exp.duration, enabled=progress and on_progress is None, label=exp.name)
    started = time.time()

    def on_event(name: str, event: dict) -> None:
        if event.get("event") == "progress":
            bar.update(float(event["t"]))
            if on_progress is not None:
                on_progress(float(event["t"]))

    with reserve_domain(domain_id=domain_id) as domain:
        if progress and on_progress is None:
            print(
                f"{exp.name} {exp.variant}: ROS domain {domain.domain_id}, logs in {out / 'logs'}",
                file=sys.stderr,
            )
        env = domain.environment()
        hosts = SplitHosts(domain.domain_id) if split_hosts else None
        if hosts is not None:
            hosts.__enter__()
        procs = {
            name: NodeProcess(
                name,
                module,
                out / "params" / f"{name}.yaml",
                out / "logs",
                hosts.environment(name, env) if hosts else env,
                on_event=on_event,
                prefix=hosts.prefix(name) if hosts else [],
            )
            for name, module in modules.items()
        }
        interrupted = False
        failure: str | None = None
        previous = signal.getsignal(signal.SIGINT)

        def on_sigint(signum, frame) -> None:
            nonlocal interrupted
            interrupted = True

        in_main = threading.current_thread() is threading.main_thread()
        if in_main:
            signal.signal(signal.SIGINT, on_sigint)

        def stopping() -> bool:
            nonlocal interrupted
            if stop_requested is not None and stop_requested():
                interrupted = True
            return interrupted

        watching = observer(domain.domain_id) if observer is not None else nullcontext()
        try:
            with watching:
                for p in procs.values():
                    p.start()
                try:
                    failure = _supervise(procs, wall_timeout, stopping, bar)
                finally:
                    _stop(procs, exp.driver_nodes)
        finally:
            if in_main:
                signal.signal(signal.SIGINT, previous)
            bar.close()
            if hosts is not None:
                hosts.__exit__()
        wall = time.time() - started
        summary = run_files.summarize(
            exp,
            procs,
            params,
            domain.domain_id,
            started,
            wall,
            mode="ros",
            interrupted=interrupted,
            failure=failure,
        )
    run_files.write_run_json(out, summary)
    if interrupted:
        raise RunError(f"interrupted: nodes stopped, bag closed at {bag}", exit_code=130)
    if failure:
        raise RunError(failure)
    return RunResult(out=out, bag=bag, summary=summary)


def _describe_exit(code: int) -> str:
    if code < 0:
        try:
            return f"was killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"was killed by signal {-code}"
    return f"exited with code {code}"


def _sim_time(proc: NodeProcess, event: str) -> float | None:
    found = [e.get("t") for e in proc.events if e.get("event") == event]
    return found[-1] if found else None


def _supervise(
    procs: dict[str, NodeProcess], wall_timeout: float | None, interrupted, bar: Progress
) -> str | None:
    """Wait until every node finished; on a failure, the message saying who and when."""
    deadline = None if wall_timeout is None else time.monotonic() + wall_timeout
    t0 = time.monotonic()
    order = list(procs)
    plant = procs["motor_sim"]
    while True:
        if interrupted():
            return None
        for name in order:
            code = procs[name].poll()
            if code is not None and code != 0:
                return _failure(procs, name, code, t0)
        if all(procs[n].poll() == 0 for n in order):
            return None
        if deadline is not None and time.monotonic() > deadline:
            running = [n for n in order if procs[n].poll() is None]
            return f"wall timeout of {wall_timeout} s reached with {', '.join(running)} running"
        if plant.poll() is None and _sim_time(plant, "safe_state") is not None:
            bar.update(_sim_time(plant, "safe_state") or 0.0)
        time.sleep(0.05)


def _failure(procs: dict[str, NodeProcess], name: str, code: int, t0: float) -> str:
    """Who failed, when (wall and sim time) and what the plant did about it."""
    proc, plant = procs[name], procs["motor_sim"]
    sim = _sim_time(plant, "progress")
    text = f"node '{name}' {_describe_exit(code)} {proc.ended - t0:.1f} s into the run" + (
        f" (sim time about {sim:.3f} s)" if sim is not None else ""
    )
    reason = proc.last_error_line()
    if reason and code > 0:
        text += f": {reason}"
    if name != "motor_sim" and name != RECORDER_NODE:
        # Give the watchdog its timeout to put the drive in its safe state, then stop.
        deadline = time.monotonic() + 5.0
        while (
            _sim_time(plant, "safe_state") is None
            and plant.poll() is None
            and time.monotonic() < deadline
        ):
            time.sleep(0.05)
        safe = _sim_time(plant, "safe_state")
        if safe is not None:
            text += f"; the plant went to its safe state at sim time {safe:.3f} s"
    return text


def _stop(procs: dict[str, NodeProcess], drivers: list[str]) -> None:
    """Stop what still runs: the plant and the drivers finish gracefully (SIGTERM: they report
    what they published), then the recorder completes its bag by those reports, else SIGINT."""
    procs["motor_sim"].stop(first=signal.SIGTERM)
    for name in drivers:
        # They stop by themselves on the plant's final report; a signal while they exit
        # would only cut their shutdown short.
        procs[name].wait(ACK_TIMEOUT + 2.0)
        procs[name].stop(first=signal.SIGTERM)
    recorder = procs[RECORDER_NODE]
    if recorder.poll() is None:
        recorder.wait(RECORDER_FINISH_TIMEOUT + 5.0)
    recorder.stop()


def _counts_line(summary: dict[str, Any]) -> str:
    counts = summary.get("message_counts", {})
    return ", ".join(f"{t} {c}" for t, c in sorted(counts.items()))


def describe_result(result: RunResult) -> str:
    """Lines telling the user where the outputs are."""
    s = result.summary
    lines = [
        f"run '{s['experiment']['name']}' ({s['mode']}): {s['steps']} steps, "
        f"{s['sim_time']:.3f} s simulated in {s['wall_time']:.1f} s",
        f"  bag:      {result.bag}",
        f"  run.json: {result.out / 'run.json'}",
    ]
    if s.get("message_counts"):
        lines.append(f"  recorded: {_counts_line(s)}")
    return "\n".join(lines)
