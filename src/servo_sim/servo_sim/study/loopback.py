"""A Dask cluster on 127.0.0.1 as real processes: ``dask scheduler`` plus ``dask worker`` s.

For the tests and the benchmarks (and as the recipe for a real cluster: the same two commands
on other hosts, with the project installed and the experiment files at the same paths).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from servo_sim import blas_threads

#: Seconds to wait for the scheduler file and for every worker to register.
START_TIMEOUT = 120.0


def _bin(name: str) -> str:
    return str(Path(sys.executable).parent / name)


@contextmanager
def loopback_cluster(workdir: Path, workers: int = 2) -> Iterator[str]:
    """Start a scheduler and ``workers`` single-threaded worker processes; yield the address."""
    workdir.mkdir(parents=True, exist_ok=True)
    scheduler_file = workdir / "scheduler.json"
    common = ["--no-dashboard"]
    procs: list[subprocess.Popen] = []
    # Dask's scratch space (locks, spilled data) in workdir, not in the system temp directory.
    env = blas_threads.pin({**os.environ, "DASK_TEMPORARY_DIRECTORY": str(workdir / "scratch")})
    log = (workdir / "cluster.log").open("w")
    try:
        procs.append(
            subprocess.Popen(
                [
                    _bin("dask"),
                    "scheduler",
                    "--host",
                    "127.0.0.1",
                    "--port",
                    "0",
                    "--scheduler-file",
                    str(scheduler_file),
                    *common,
                ],
                stdout=log,
                env=env,
                stderr=subprocess.STDOUT,
            )
        )
        deadline = time.monotonic() + START_TIMEOUT
        while not scheduler_file.is_file():
            if procs[0].poll() is not None or time.monotonic() > deadline:
                raise RuntimeError(f"dask scheduler did not start (see {workdir / 'cluster.log'})")
            time.sleep(0.1)
        address = json.loads(scheduler_file.read_text())["address"]
        for i in range(workers):
            procs.append(
                subprocess.Popen(
                    [
                        _bin("dask"),
                        "worker",
                        address,
                        "--host",
                        "127.0.0.1",
                        "--nworkers",
                        "1",
                        "--nthreads",
                        "1",
                        "--local-directory",
                        str(workdir / f"worker{i}"),
                        *common,
                    ],
                    stdout=log,
                    env=env,
                    stderr=subprocess.STDOUT,
                )
            )
        from distributed import Client

        with Client(address, timeout=START_TIMEOUT, set_as_default=False) as client:
            client.wait_for_workers(workers, timeout=max(1.0, deadline - time.monotonic()))
        yield address
    finally:
        for p in reversed(procs):
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        for p in reversed(procs):
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        log.close()
