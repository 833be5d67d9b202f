"""Child ROS processes of a run: start, watch their output, stop them cleanly."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from motor_sim import run_events


@dataclass
class NodeProcess:
    """One node in its own process, its stdout parsed for JSON events, stderr kept in a log."""

    name: str
    module: list[str]
    params_file: Path
    log_dir: Path
    env: dict[str, str]
    on_event: Callable[[str, dict], None] | None = None
    prefix: list[str] = field(default_factory=list)
    popen: subprocess.Popen | None = None
    events: list[dict] = field(default_factory=list)
    started: float = 0.0
    ended: float | None = None
    #: the last signal :meth:`stop` had to send (None: it exited by itself)
    stopped_by: str | None = None
    _threads: list[threading.Thread] = field(default_factory=list)

    def start(self) -> None:
        """Start ``python -m module --ros-args --params-file params_file`` in a new session."""
        argv = [
            *self.prefix,
            sys.executable,
            "-m",
            *self.module,
            "--ros-args",
            "--params-file",
            str(self.params_file),
        ]
        self.started = time.monotonic()
        self.popen = subprocess.Popen(
            argv,
            env=self.env,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            bufsize=1,
            start_new_session=True,
        )
        self._threads = [
            threading.Thread(target=self._read_stdout, daemon=True),
            threading.Thread(target=self._read_stderr, daemon=True),
        ]
        for t in self._threads:
            t.start()

    def _read_stdout(self) -> None:
        assert self.popen is not None and self.popen.stdout is not None
        with open(self.log_dir / f"{self.name}.stdout", "w") as log:
            for line in self.popen.stdout:
                log.write(line)
                log.flush()
                event = run_events.parse(line)
                if event is not None:
                    self.events.append(event)
                    if self.on_event is not None:
                        self.on_event(self.name, event)

    def _read_stderr(self) -> None:
        assert self.popen is not None and self.popen.stderr is not None
        with open(self.log_dir / f"{self.name}.log", "w") as log:
            for line in self.popen.stderr:
                log.write(line)
                log.flush()

    def poll(self) -> int | None:
        """Exit code, or None while running (or never started)."""
        if self.popen is None:
            return None
        code = self.popen.poll()
        if code is not None and self.ended is None:
            self.ended = time.monotonic()
        return code

    def wait(self, timeout: float) -> int | None:
        """Wait up to ``timeout`` s; the exit code, or None if still running (or never started)."""
        if self.popen is None:
            return None
        try:
            self.popen.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            return None
        return self.poll()

    def send_signal(self, sig: int) -> None:
        """Send ``sig`` to the process if it is still running."""
        if self.popen is not None and self.popen.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.kill(self.popen.pid, sig)

    def stop(
        self,
        grace: float = 10.0,
        first: int = signal.SIGINT,
        before: Callable[[int], None] | None = None,
    ) -> int | None:
        """``first`` (SIGINT), then SIGINT/SIGTERM, then SIGKILL, each after ``grace`` s;
        ``before(sig)`` is called before each signal is sent (to see where the node is)."""
        if self.popen is None:
            return None  # never started: nothing to stop
        sequence = [first] + [s for s in (signal.SIGINT, signal.SIGTERM) if s != first]
        for sig in (*sequence, signal.SIGKILL):
            if self.poll() is not None:
                break
            if before is not None:
                before(sig)
                if self.poll() is not None:
                    break
            self.send_signal(sig)
            self.stopped_by = signal.Signals(sig).name
            self.wait(grace)
        for t in self._threads:
            t.join(timeout=2.0)
        return self.poll()

    def last_error_line(self) -> str:
        """The last non-empty stderr line (the reason a node gave for failing)."""
        try:
            lines = (self.log_dir / f"{self.name}.log").read_text().splitlines()
        except OSError:
            return ""
        lines = [ln for ln in lines if ln.strip()]
        return lines[-1] if lines else ""
