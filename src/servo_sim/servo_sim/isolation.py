"""Keep runs apart: each run gets its own ROS domain id and localhost-only discovery.

A domain id is reserved by holding an exclusive lock on a file for the whole run, so two
``servo-sim run`` on one machine never share a domain (and so never see each other's topics).
The children also get the shipped Fast DDS profile (``config/fastdds.xml``: a 50 ms heartbeat,
so finished nodes are not held 3 s for their last acknowledgements) unless one is set already.
"""

from __future__ import annotations

import fcntl
import os
import tempfile
from pathlib import Path

from servo_sim.errors import DomainError
from servo_sim.paths import config_dir

DOMAIN_RANGE = range(1, 101)
#: The largest ROS domain id (ROS 2 allows 0..232 on Linux).
MAX_DOMAIN_ID = 232
LOCK_DIR = Path(tempfile.gettempdir()) / "servo_sim_domains"
FASTDDS_PROFILES = "fastdds.xml"
#: Fast DDS 2 reads the first, Fast DDS 3 the second; a user's own file wins.
PROFILES_VARIABLES = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")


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
        profiles = config_dir() / FASTDDS_PROFILES
        if profiles.is_file() and not any(env.get(k) for k in PROFILES_VARIABLES):
            env[PROFILES_VARIABLES[0]] = str(profiles)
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


def reserve_domain(
    candidates: range = DOMAIN_RANGE, domain_id: int | None = None
) -> DomainReservation:
    """Lock a free domain id: ``domain_id`` if given, else the first free one from a start
    derived from the process id.

    Raises :class:`DomainError` when ``domain_id`` is out of range or taken, or no candidate is
    free.
    """
    LOCK_DIR.mkdir(parents=True, exist_ok=True)
    if domain_id is not None:
        if not 0 <= domain_id <= MAX_DOMAIN_ID:
            raise DomainError(f"--domain-id: {domain_id} is outside 0..{MAX_DOMAIN_ID}")
        candidates = range(domain_id, domain_id + 1)
    ids = list(candidates)
    start = os.getpid() % len(ids)
    for candidate in ids[start:] + ids[:start]:
        handle = open(LOCK_DIR / f"{candidate}.lock", "w")  # noqa: SIM115 - held for the run
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.close()
            continue
        return DomainReservation(candidate, handle)
    if domain_id is not None:
        raise DomainError(f"--domain-id: domain {domain_id} is in use by another servo-sim run")
    raise DomainError(
        f"no free ROS domain id in {candidates.start}..{candidates.stop - 1}: "
        "every one is reserved by another servo-sim run"
    )
