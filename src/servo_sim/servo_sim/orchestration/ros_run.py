"""``servo-sim run``: one experiment through real ROS processes, recorded to a rosbag2 bag.

The plant, the node driving it and the recorder each run in their own process, in a domain of
their own with localhost discovery. The plant waits until everyone is matched before step 0, the
recorder finishes once every publisher's final report is matched by what it received, and
``run.json`` records what ran and how many messages crossed.
"""

from __future__ import annotations

import signal
import sys
import time
from collections.abc import Callable
from contextlib import AbstractContextManager, nullcontext
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from motor_sim import nodes, run_events
from motor_sim.reports import ACK_TIMEOUT
from motor_sim.ros import affinity
from motor_sim.ros.executors import executor_kind
from motor_sim.ros_params import write_node_parameters
from servo_sim import termination
from servo_sim.experiment import Experiment
from servo_sim.experiment.topology import (
    MODULES,
    RECORDER_FINISH_TIMEOUT,
    RECORDER_NODE,
    node_parameters,
)
from servo_sim.orchestration import stacks
from servo_sim.orchestration.domains import reserve_domain
from servo_sim.orchestration.processes import NodeProcess
from servo_sim.orchestration.split_hosts import SplitHosts
from servo_sim.progress import Progress
from servo_sim.results import rundir as run_files
from servo_sim.results.run_result import RunError, RunResult

#: s a node may take to exit on its own once the plant finished and the bag is closed (drivers
#: may still wait up to ACK_TIMEOUT for their report's acknowledgements).
EXIT_GRACE = ACK_TIMEOUT + 1.0
#: s the recorder may take, after the plant's final report, to collect every node's report and
#: close the bag (its own finish timeout, the drivers' acknowledgements, and room to spare).
BAG_CLOSE_TIMEOUT = RECORDER_FINISH_TIMEOUT + ACK_TIMEOUT + EXIT_GRACE
#: s between the signals that stop a node which did not exit in its grace.
STOP_GRACE = 2.0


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
    pin_loop: bool = True,
) -> RunResult:
    """Run ``exp`` through ROS processes into ``out``; raises :class:`RunError` on failure.

    ``observer(domain_id)`` gives a context entered before the nodes start and left after they
    stopped, for one more subscriber of every topic (the lab's live view, the Foxglove bridge);
    the nodes wait for it as for the recorder. ``stop_requested()`` true stops the run as
    Ctrl-C does (a caller outside the main thread, where no signal handler can be set).
    ``pin_loop``: in lockstep with the EventsExecutor (the default), bind the plant and its
    drivers but the reference generator to one core (:mod:`motor_sim.ros.affinity`).
    """
    stop = StopRequest(stop_requested)
    with termination.flagged(stop.on_signal):  # from here on a signal only sets the flag
        result = _run(exp, out, overwrite, progress, on_progress, wall_timeout, domain_id,
                      split_hosts, observer, pin_loop, stop)  # fmt: skip
    if stop.interrupted:
        raise RunError(f"{stop.describe()}: nodes stopped, bag closed at {result.bag}",
                       exit_code=stop.exit_code())  # fmt: skip
    failure = result.summary["failure"]
    if failure:
        raise RunError(failure)
    return result


class StopRequest:
    """Why a run stops early: the first of SIGINT, SIGTERM, SIGHUP (:attr:`signum`), or its
    caller's ``stop_requested()`` (the lab's Stop button, off the main thread)."""

    def __init__(self, requested: Callable[[], bool] | None = None) -> None:
        self.signum: int | None = None
        self._requested = requested
        self._by_caller = False

    def on_signal(self, signum: int) -> None:
        if self.signum is None:
            self.signum = signum

    def describe(self) -> str:
        """``"interrupted"`` (Ctrl-C, the caller), ``"interrupted by SIGTERM"`` ..."""
        return termination.describe(self.signum or signal.SIGINT)

    def exit_code(self) -> int:
        """130 (Ctrl-C, the caller), 143 (SIGTERM) or 129 (SIGHUP)."""
        return termination.exit_code(self.signum or signal.SIGINT)

    @property
    def interrupted(self) -> bool:
        """Whether the run is to stop (polled by the supervision loop)."""
        if not self._by_caller and self._requested is not None and self._requested():
            self._by_caller = True
        return self.signum is not None or self._by_caller


def _run(
    exp: Experiment,
    out: Path,
    overwrite: bool,
    progress: bool,
    on_progress: Callable[[float], None] | None,
    wall_timeout: float | None,
    domain_id: int | None,
    split_hosts: bool,
    observer: Callable[[int], AbstractContextManager] | None,
    pin_loop: bool,
    stop: StopRequest,
) -> RunResult:
    """The run of :func:`run_experiment`: its directory, its nodes, and ``run.json`` (also when
    stopped early; nodes are started only if no stop came before)."""
    out = run_files.prepare_output(out, overwrite)
    bag = out / "bag"
    params = node_parameters(
        exp, bag, run_files.plant_outputs(exp), observers=0 if observer is None else 1
    )
    (out / "params").mkdir()
    (out / "logs").mkdir()
    for node, values in params.items():
        write_node_parameters(out / "params" / f"{node}.yaml", node, values)
    modules = {name: MODULES[name] for name in (RECORDER_NODE, *exp.driver_nodes, nodes.PLANT)}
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
        core = None
        # With the wait-set executor each node spends ~0.6 ms of CPU per step rebuilding its
        # wait set: two of them on one core are slower than apart (BENCHMARKS.md section 3).
        lockstep = exp.plant_settings.timing_mode == "lockstep"
        if pin_loop and lockstep and executor_kind() == "events":
            core = affinity.loop_core(domain.domain_id)
        loop = {nodes.PLANT, *exp.driver_nodes} - {nodes.REFERENCE}

        def env_of(name: str) -> dict[str, str]:
            base = hosts.environment(name, env) if hosts else env
            if core is None or name not in loop:
                return base
            return {**base, affinity.AFFINITY_VARIABLE: str(core)}

        hosts = SplitHosts(domain.domain_id) if split_hosts else None
        if hosts is not None:
            hosts.__enter__()
        procs = {
            name: NodeProcess(
                name,
                module,
                out / "params" / f"{name}.yaml",
                out / "logs",
                env_of(name),
                on_event=on_event,
                prefix=hosts.prefix(name) if hosts else [],
            )
            for name, module in modules.items()
        }
        supervision = Supervision()
        failure: str | None = None
        watching = observer(domain.domain_id) if observer is not None else nullcontext()
        try:
            with watching:
                if not stop.interrupted:  # a signal during the set-up: no node to start
                    for p in procs.values():
                        p.start()
                try:
                    supervision = _supervise(procs, wall_timeout, lambda: stop.interrupted, bar)
                    failure = supervision.failure
                finally:
                    _stop(procs, exp.driver_nodes)
        finally:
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
            interrupted=stop.interrupted,
            failure=failure,
            interrupted_by=None if stop.signum is None else termination.name(stop.signum),
        )
        summary["stopped_after_finish"] = supervision.stopped_after_finish
        summary["exit_after_finish_s"] = supervision.exit_after_finish_s
    run_files.write_run_json(out, summary)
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


@dataclass
class Supervision:
    """How the nodes of a run ended: the failure (if any), who had to be stopped, exit times."""

    failure: str | None = None
    #: nodes that finished their work but did not exit within EXIT_GRACE, and how they ended
    stopped_after_finish: list[dict[str, Any]] = field(default_factory=list)
    #: s from the end of the run's work (plant finished, bag closed) to each node's exit
    exit_after_finish_s: dict[str, float] = field(default_factory=dict)


def _has_event(proc: NodeProcess, event: str) -> bool:
    return any(e.get("event") == event for e in proc.events)


def _work_done(procs: dict[str, NodeProcess]) -> bool:
    """The plant finished and the recorder closed its bag (said so, or exited cleanly)."""
    plant, recorder = procs[nodes.PLANT], procs[RECORDER_NODE]
    return (plant.poll() == 0 or _has_event(plant, run_events.PLANT_FINISHED)) and (
        recorder.poll() == 0 or _has_event(recorder, run_events.RECORDER_FINISHED)
    )


def _supervise(
    procs: dict[str, NodeProcess], wall_timeout: float | None, interrupted, bar: Progress
) -> Supervision:
    """Wait until every node finished; a node still running EXIT_GRACE s after the run's work
    is done is stopped (SIGINT, SIGTERM, SIGKILL) and named, without failing the run."""
    result = Supervision()
    deadline = None if wall_timeout is None else time.monotonic() + wall_timeout
    t0 = time.monotonic()
    order = list(procs)
    plant = procs[nodes.PLANT]
    done_at: float | None = None
    plant_done_at: float | None = None
    while True:
        if interrupted():
            return result
        for name in order:
            code = procs[name].poll()
            if code is not None and code != 0:
                result.failure = _failure(procs, name, code, t0)
                return result
        if done_at is None and _work_done(procs):
            done_at = time.monotonic()
        if plant_done_at is None and _has_event(plant, run_events.PLANT_FINISHED):
            plant_done_at = time.monotonic()
        now = time.monotonic()
        bag_late = plant_done_at is not None and now > plant_done_at + BAG_CLOSE_TIMEOUT
        if done_at is None and bag_late:
            result.failure = (
                f"node '{RECORDER_NODE}' did not close its bag within "
                f"{BAG_CLOSE_TIMEOUT:g} s after the plant finished"
            )
            return result
        if all(procs[n].poll() == 0 for n in order):
            break
        if deadline is not None and time.monotonic() > deadline:
            running = [n for n in order if procs[n].poll() is None]
            result.failure = (
                f"wall timeout of {wall_timeout} s reached with {', '.join(running)} running"
            )
            return result
        if done_at is not None and time.monotonic() > done_at + EXIT_GRACE:
            for name in [n for n in order if procs[n].poll() is None]:
                result.stopped_after_finish.append(_stop_finished(procs[name]))
            break
        if plant.poll() is None and _sim_time(plant, "safe_state") is not None:
            bar.update(_sim_time(plant, "safe_state") or 0.0)
        time.sleep(0.05)
    for name in order:
        ended = procs[name].ended
        if done_at is not None and ended is not None:
            result.exit_after_finish_s[name] = round(max(0.0, ended - done_at), 3)
    return result


def _stop_finished(proc: NodeProcess) -> dict[str, Any]:
    """Stop a node whose work is done but which did not exit; say which signal ended it."""
    finished = _has_event(proc, run_events.NODE_FINISHED) or proc.name == RECORDER_NODE

    def where(sig: int) -> None:  # with SERVO_SIM_NATIVE_STACKS=1, where it is stuck
        if proc.popen is not None and sig in (signal.SIGINT, signal.SIGKILL):
            name = signal.Signals(sig).name
            stacks.capture(proc.popen.pid, proc.log_dir / f"{proc.name}.stacks-{name}.txt")

    proc.stop(grace=STOP_GRACE, before=where)
    how = proc.stopped_by or "nothing (it exited as it was stopped)"
    print(
        f"servo-sim run: node '{proc.name}' "
        + ("finished its work but " if finished else "")
        + f"did not exit within {EXIT_GRACE:g} s after the run ended: stopped with {how}",
        file=sys.stderr,
    )
    return {"node": proc.name, "signal": how, "finished_work": finished, "grace_s": EXIT_GRACE}


def _failure(procs: dict[str, NodeProcess], name: str, code: int, t0: float) -> str:
    """Who failed, when (wall and sim time) and what the plant did about it."""
    proc, plant = procs[name], procs[nodes.PLANT]
    sim = _sim_time(plant, "progress")
    text = f"node '{name}' {_describe_exit(code)} {proc.ended - t0:.1f} s into the run" + (
        f" (sim time about {sim:.3f} s)" if sim is not None else ""
    )
    reason = proc.last_error_line()
    if reason and code > 0:
        text += f": {reason}"
    if name != nodes.PLANT and name != RECORDER_NODE:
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
    procs[nodes.PLANT].stop(first=signal.SIGTERM)
    for name in drivers:
        # They stop by themselves on the plant's final report; a signal while they exit
        # would only cut their shutdown short.
        procs[name].wait(ACK_TIMEOUT + 2.0)
        procs[name].stop(first=signal.SIGTERM)
    recorder = procs[RECORDER_NODE]
    if recorder.poll() is None:
        recorder.wait(RECORDER_FINISH_TIMEOUT + 5.0)
    recorder.stop()
