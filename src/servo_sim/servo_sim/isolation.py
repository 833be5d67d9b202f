"""Keep runs apart: each run gets its own ROS domain id and localhost-only discovery.

A domain id is reserved by holding an exclusive lock on a file for the whole run, so two
``servo-sim run`` on one machine never share a domain (and so never see each other's topics).
"""

from __future__ import annotations

import fcntl
import os
import tempfile
from pathlib import Path

DOMAIN_RANGE = range(1, 101)
LOCK_DIR = Path(tempfile.gettempdir()) / "servo_sim_domains"


class DomainReservation:
    """An exclusively locked ROS domain id; release it with :meth:`close` (or use ``with``)."""

    def __init__(self, domain_id: int, handle) -> None:
        self.domain_id = domain_id
        self._handle = handle

    def environment(self, base: dict[str, str] | None = None) -> dict[str, str]:
        """Environment for child processes: this domain id and localhost discovery only."""
        env = dict(os.environ if base is None else base)
        env["ROS_DOMAIN_ID"] = str(self.domain_id)
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        env.pop("ROS_LOCALHOST_ONLY", None)
        env.pop("ROS_STATIC_PEERS", None)
        env["PYTHONUNBUFFERED"] = "1"
        return env

    def close(self) -> None:
        """Release the domain id."""
        if self._handle is not None:
            fcntl.flock(self._handle, fcntl.LOCK_UN)
            self._handle.close()
            self._handle = None

    def __enter__(self) -> DomainReservation:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def reserve_domain(candidates: range = DOMAIN_RANGE) -> DomainReservation:
    """Lock the first free domain id, starting from one derived from the process id."""
    LOCK_DIR.mkdir(parents=True, exist_ok=True)
    ids = list(candidates)
    start = os.getpid() % len(ids)
    for domain_id in ids[start:] + ids[:start]:
        handle = open(LOCK_DIR / f"{domain_id}.lock", "w")  # noqa: SIM115 - held for the run
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.close()
            continue
        return DomainReservation(domain_id, handle)
    raise RuntimeError(f"no free ROS domain id in {candidates.start}..{candidates.stop - 1}")
