"""The lab's runs: one experiment in-process or through ROS, its samples as they come, its
outputs (bag, CSV, metrics) when it ends, and parameter changes while it goes.

A ROS run is the ``servo-sim run`` of the same experiment, with a monitor node subscribed
best-effort to the plotted topics (a slow page never slows the loop), and a slider change is
``servo-sim param set`` on the running node. The plotted values after the end are the bag's.
A lab runs at most ``max_runs`` at once; any run can be stopped (an in-process one at its next
step, a ROS one as on Ctrl-C).
"""

from __future__ import annotations

import itertools
import math
import shutil
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from servo_sim.experiment import Experiment
from servo_sim.lab.catalog import check_gain
from servo_sim.lab.inputs import MAX_RUNS, LabError

#: Samples shown per run at most (the bag keeps every step).
MAX_POINTS = 2000
BASE_COLUMNS = ("t", "theta", "omega", "theta_ref", "omega_ref", "voltage")
#: Controller signals plotted, by their published names.
PLOTTED_SIGNALS = ("error", "error_rate", "sliding_surface", "inertia_estimate")
#: Steps of an in-process lab run at most (it holds its whole trace in memory, ~100 B/step;
#: a ROS run's recorder writes the bag as it goes).
MAX_STEPS = 1_000_000


class RunStoppedError(Exception):
    """Raised inside an in-process run's loop when its stop was asked for."""


@dataclass
class LabRun:
    """One run of the lab: what ran, the rows so far and how it ended."""

    id: int
    name: str
    mode: str
    exp: Experiment
    out: Path
    columns: list[str]
    rows: list[list[float | None]] = field(default_factory=list)
    status: str = "running"
    message: str = ""
    metrics: dict[str, Any] | None = None
    domain_id: int | None = None
    changes: list[dict[str, Any]] = field(default_factory=list)
    lock: threading.Lock = field(default_factory=threading.Lock, repr=False)
    stop: threading.Event = field(default_factory=threading.Event, repr=False)
    #: the ``servo-sim param`` session of a ROS run's slider changes, opened by the first one:
    #: one DDS participant discovered once, not one per change (each took seconds under load)
    param_session: Any = field(default=None, repr=False)
    param_lock: threading.Lock = field(default_factory=threading.Lock, repr=False)

    def close_param_session(self) -> None:
        """Leave the run's parameter session (its participant), if one was opened."""
        with self.param_lock:
            session, self.param_session = self.param_session, None
            if session is not None:
                session.__exit__()

    @property
    def node(self) -> str | None:
        """The active controller's node name (None in open loop)."""
        return self.exp.controllers[0].node if self.exp.controllers else None

    @property
    def every(self) -> int:
        """Steps between two plotted samples."""
        return max(1, math.ceil((self.exp.steps + 1) / MAX_POINTS))

    def add(self, row: list[float | None]) -> None:
        with self.lock:
            self.rows.append(row)

    def snapshot(self, since: int = 0) -> dict[str, Any]:
        """What the page polls: status, columns and the rows from index ``since``."""
        with self.lock:
            rows = self.rows[since:]
        return {
            "id": self.id,
            "name": self.name,
            "mode": self.mode,
            "status": self.status,
            "message": self.message,
            "columns": self.columns,
            "since": since,
            "rows": rows,
            "metrics": self.metrics,
            "changes": self.changes,
        }


def columns_of(exp: Experiment) -> list[str]:
    """The plotted columns of ``exp``: state, reference, applied voltage, law signals."""
    cols = list(BASE_COLUMNS)
    if exp.controllers:
        law_names = _law_signals(exp)
        cols += [name for name in PLOTTED_SIGNALS if name in law_names.values()]
    return cols


def _law_signals(exp: Experiment) -> dict[str, str]:
    from servo_sim.experiment.topology import published_signals

    return published_signals(exp.controllers[0])


def _finite(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


class Runner:
    """Starts runs in threads and keeps them (the page's run history)."""

    def __init__(self, out_dir: Path, max_runs: int = MAX_RUNS) -> None:
        self.out_dir = out_dir
        self.max_runs = max_runs
        self.runs: dict[int, LabRun] = {}
        self._ids = itertools.count(1)
        self._threads: list[threading.Thread] = []
        self._lock = threading.Lock()

    def start(self, exp: Experiment, mode: str, label: str) -> LabRun:
        """Start ``exp`` in a thread; a :class:`LabError` (429) while ``max_runs`` are going."""
        if mode == "in-process" and exp.steps > MAX_STEPS:
            raise LabError(
                f"duration {exp.duration:g} s is {exp.steps} steps of "
                f"{exp.plant_settings.period:g} s: the lab runs at most {MAX_STEPS} "
                "in-process (a run through ROS or servo-sim run has no such limit)"
            )
        with self._lock:
            self._threads = [t for t in self._threads if t.is_alive()]
            if len(self._threads) >= self.max_runs:
                going = ", ".join(str(r.id) for r in self.runs.values() if r.status == "running")
                raise LabError(
                    f"{len(self._threads)} runs are going (run {going}), the most this lab runs "
                    "at once: wait for one to end or stop it",
                    429,
                )
            run_id = next(self._ids)
            stamp = time.strftime("%Y%m%d-%H%M%S")
            out = self.out_dir / f"{stamp}-{run_id:03d}-{exp.name}"
            run = LabRun(run_id, label, mode, exp, out, columns_of(exp))
            self.runs[run_id] = run
            target = self._in_process if mode == "in-process" else self._ros
            thread = threading.Thread(target=self._guard, args=(target, run), daemon=True)
            self._threads.append(thread)
            thread.start()
        return run

    def stop(self, run: LabRun) -> None:
        """Ask ``run`` to stop (it ends as ``stopped``; a run that ended stays as it was)."""
        run.stop.set()

    def stop_all(self) -> None:
        """Stop running ROS runs (their nodes stop as on Ctrl-C) and wait for their threads to
        end: a run's own stop is bounded (SIGINT, SIGTERM, SIGKILL after a grace each), and
        leaving before it ends would let the interpreter tear rclpy down under a live thread
        (seen under load with a 30 s limit: ``terminate called``, SIGABRT instead of exit 0)."""
        for run in self.runs.values():
            run.stop.set()
        alive = [t for t in self._threads if t.is_alive()]
        if alive:
            print(f"servo-sim lab: stopping {len(alive)} run(s)", file=sys.stderr, flush=True)
        for thread in alive:
            thread.join()

    # -- running -----------------------------------------------------------------------------------
    def _guard(self, target, run: LabRun) -> None:
        from servo_sim.orchestration.ros_run import RunError

        try:
            try:
                target(run)
            finally:
                run.close_param_session()
            self._finish(run)
        except RunError as err:
            run.status, run.message = ("stopped" if err.exit_code == 130 else "failed"), str(err)
        except RunStoppedError:
            run.status, run.message = "stopped", f"stopped at t = {_latest_t(run) or 0.0:g} s"
        except Exception as err:  # shown on the page: a failed run must not take the lab down
            run.status, run.message = "failed", f"{type(err).__name__}: {err}"

    def _in_process(self, run: LabRun) -> None:
        from servo_sim.sim.in_process import run_in_process

        node = run.node
        names = _law_signals(run.exp) if node else {}
        wanted = [(law, pub) for law, pub in names.items() if pub in run.columns]
        every = run.every

        def observe(k: int, trace) -> None:
            if run.stop.is_set():
                raise RunStoppedError
            if k % every and k != run.exp.steps:
                return
            p, r = trace.plant, trace.reference
            row = [
                trace.stamp_ns[k] * 1e-9,
                p["theta"][k],
                p["omega"][k],
                r["theta"][k] if r else math.nan,
                r["omega"][k] if r else math.nan,
                p["voltage"][k],
            ]
            row += [trace.signals[node][law][k] for law, _ in wanted]
            run.add([_finite(v) for v in row])

        run_in_process(run.exp, run.out, progress=False, observe=observe)

    def _ros(self, run: LabRun) -> None:
        from servo_sim.lab.monitor import Monitor
        from servo_sim.orchestration.ros_run import run_experiment

        monitor = Monitor(run)

        def observer(domain_id: int) -> Monitor:
            run.domain_id = domain_id
            return monitor.for_domain(domain_id)

        run_experiment(
            run.exp,
            run.out,
            progress=False,
            observer=observer,
            stop_requested=run.stop.is_set,
        )

    def _finish(self, run: LabRun) -> None:
        """Replace the live rows by the bag's, compute the metrics, write the CSV and zip."""
        from servo_sim.analysis.export import export_csv
        from servo_sim.analysis.loaded_run import load_run, run_metrics, write_summary

        loaded = load_run(run.out)
        metrics = run_metrics(loaded)
        write_summary(loaded, metrics)
        table = loaded.table
        rows = [
            [_finite(table[col][k]) if col in table else None for col in run.columns]
            for k in range(0, len(table["t"]), run.every)
        ]
        export_csv(run.out / "bag", run.out / "run.csv")
        shutil.make_archive(str(run.out / "bag"), "zip", run.out, "bag")
        with run.lock:
            run.rows = rows
        run.metrics = metrics
        run.status = "done"
        run.message = f"{run.exp.steps} steps, bag {run.out / 'bag'}"

    # -- parameters --------------------------------------------------------------------------------
    def set_gain(self, run: LabRun | None, kind: str, gains: dict, name: str, value: Any) -> dict:
        """A slider change: ``servo-sim param set`` on a running ROS node, else the same
        validation in this process. Returns ``{"ok": bool, "message": str}``."""
        if run is None or run.mode != "ros" or run.status != "running" or run.domain_id is None:
            reason = check_gain(kind, gains, name, value)
            return {"ok": reason is None, "message": reason or f"{name} = {value}"}
        from servo_sim.tools import param as param_tool

        with run.param_lock:
            try:
                session = run.param_session
                if session is None:
                    session = param_tool.Session(run.node, PARAM_TIMEOUT, run.domain_id)
                    run.param_session = session.__enter__()
                else:
                    session.renew()
                text = param_tool.format_value(value)
                code, line = param_tool.set_value(session, name, param_tool.parse_value(text))
            except param_tool.ParamToolError as err:
                code, line = param_tool.USER_ERROR, f"servo-sim param: {err}"
        ok = code == 0
        if ok:
            run.changes.append({"name": name, "value": value, "t": _latest_t(run)})
        return {"ok": ok, "message": line}


#: s a slider change waits for the node: the run's first change opens a new DDS participant,
#: and on a loaded machine its discovery alone took over 5 s (`servo-sim param`'s default).
PARAM_TIMEOUT = 20.0


def _latest_t(run: LabRun) -> float | None:
    with run.lock:
        return run.rows[-1][0] if run.rows else None
