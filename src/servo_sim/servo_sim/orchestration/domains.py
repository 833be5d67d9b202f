"""Keep runs apart: each run gets its own ROS domain id and localhost-only discovery.

A domain id is reserved by holding an exclusive lock on a file for the whole run, so two
``servo-sim run`` on one machine never share a domain (and so never see each other's topics).
The children also get the shipped Fast DDS profile (``config/fastdds.xml``: a 50 ms heartbeat,
so finished nodes are not held 3 s for their last acknowledgements) unless one is set already.

A parent that already holds a domain (a test that talks to the run's nodes) hands the lock to
the run instead of releasing it first, which would let another run take the domain in between:
it passes the locked file descriptor to the child and names it in ``SERVO_SIM_DOMAIN_LOCK_FD``
(:meth:`DomainReservation.handed_to_child`), and the child's ``reserve_domain(domain_id=N)``
takes that lock over after checking it is the lock of domain N.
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
#: Where the domain locks live: one directory for every run on the machine.
LOCK_DIR = Path(
    os.environ.get("SERVO_SIM_LOCK_DIR") or Path(tempfile.gettempdir()) / "servo_sim_domains"
)
FASTDDS_PROFILES = "fastdds.xml"
#: Fast DDS 2 reads the first, Fast DDS 3 the second; a user's own file wins.
PROFILES_VARIABLES = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")
#: Names an inherited file descriptor that holds the lock of the domain asked for.
INHERITED_LOCK_FD = "SERVO_SIM_DOMAIN_LOCK_FD"


class DomainReservation:
    """An exclusively locked ROS domain id; release it with :meth:`close` (or use ``with``)."""

    def __init__(self, domain_id: int, handle, inherited: bool = False) -> None:
        self.domain_id = domain_id
        self._handle = handle
        self._inherited = inherited

    def handed_to_child(self, env: dict[str, str]) -> tuple[dict[str, str], tuple[int, ...]]:
        """``env`` and ``pass_fds`` for a child (``servo-sim run --domain-id N``) that is to run
        in this held domain: the lock is shared with it, never released in between."""
        fd = self._handle.fileno()
        return {**env, INHERITED_LOCK_FD: str(fd)}, (fd,)

    def environment(self, base: dict[str, str] | None = None) -> dict[str, str]:
        """Environment for child processes: this domain id and localhost discovery only."""
        env = dict(os.environ if base is None else base)
        env["ROS_DOMAIN_ID"] = str(self.domain_id)
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        env.pop("ROS_LOCALHOST_ONLY", None)
        env.pop("ROS_STATIC_PEERS", None)
        env.pop(INHERITED_LOCK_FD, None)  # the nodes reserve nothing
        env["PYTHONUNBUFFERED"] = "1"
        profiles = config_dir() / FASTDDS_PROFILES
        if profiles.is_file() and not any(env.get(k) for k in PROFILES_VARIABLES):
            env[PROFILES_VARIABLES[0]] = str(profiles)
        return env

    def close(self) -> None:
        """Release the domain id (an inherited lock stays with the parent that holds it)."""
        if self._handle is not None:
            if not self._inherited:
                fcntl.flock(self._handle, fcntl.LOCK_UN)
            self._handle.close()
            self._handle = None

    def __enter__(self) -> DomainReservation:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _inherited_lock(domain_id: int, lock_dir: Path) -> DomainReservation | None:
    """The reservation handed down by the parent for ``domain_id``, if there is one."""
    fd_text = os.environ.get(INHERITED_LOCK_FD)
    if not fd_text:
        return None
    try:
        fd = int(fd_text)
        same_file = os.path.samestat(os.fstat(fd), os.stat(lock_dir / f"{domain_id}.lock"))
    except (ValueError, OSError):
        return None
    if not same_file:
        return None
    handle = os.fdopen(os.dup(fd), "w")  # closing it leaves the holder's descriptor open
    try:  # a lock held through the same open file is granted again; another one would block
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        handle.close()
        return None
    return DomainReservation(domain_id, handle, inherited=True)


def reserve_domain(
    candidates: range = DOMAIN_RANGE, domain_id: int | None = None, lock_dir: Path | None = None
) -> DomainReservation:
    """Lock a free domain id: ``domain_id`` if given, else the first free one from a start
    derived from the process id.

    Raises :class:`DomainError` when ``domain_id`` is out of range or taken, or no candidate is
    free.
    """
    lock_dir = LOCK_DIR if lock_dir is None else lock_dir
    lock_dir.mkdir(parents=True, exist_ok=True)
    if domain_id is not None:
        if not 0 <= domain_id <= MAX_DOMAIN_ID:
            raise DomainError(f"--domain-id: {domain_id} is outside 0..{MAX_DOMAIN_ID}")
        inherited = _inherited_lock(domain_id, lock_dir)
        if inherited is not None:
            return inherited
        candidates = range(domain_id, domain_id + 1)
    ids = list(candidates)
    start = os.getpid() % len(ids)
    for candidate in ids[start:] + ids[:start]:
        handle = open(lock_dir / f"{candidate}.lock", "w")  # noqa: SIM115 - held for the run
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
