"""Domain reservations: a held domain is handed to a child run without ever being released."""

from __future__ import annotations

import os
import subprocess
import sys

from servo_sim.orchestration import domains as isolation

CHILD = """
import sys
from pathlib import Path
from servo_sim.errors import DomainError
from servo_sim.orchestration.domains import reserve_domain
try:
    with reserve_domain(domain_id=int(sys.argv[1]), lock_dir=Path(sys.argv[2])) as r:
        print("reserved", r.domain_id)
except DomainError as err:
    print("refused", err)
"""


def _child(domain: int, lock_dir, env=None, pass_fds=()) -> str:
    done = subprocess.run(
        [sys.executable, "-c", CHILD, str(domain), str(lock_dir)],
        env=env if env is not None else dict(os.environ),
        pass_fds=pass_fds,
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    )
    return done.stdout.strip()


def test_a_held_domain_is_handed_to_the_child_and_stays_held(tmp_path):
    with isolation.reserve_domain(domain_id=42, lock_dir=tmp_path) as held:
        assert _child(42, tmp_path).startswith("refused --domain-id: domain 42 is in use")
        env, fds = held.handed_to_child(dict(os.environ))
        assert _child(42, tmp_path, env, fds) == "reserved 42"
        # The child's exit released nothing: the domain is still ours.
        assert _child(42, tmp_path).startswith("refused")
    assert _child(42, tmp_path) == "reserved 42"


def test_a_handed_lock_of_another_domain_is_not_taken_for_this_one(tmp_path):
    with (
        isolation.reserve_domain(domain_id=42, lock_dir=tmp_path) as held,
        isolation.reserve_domain(domain_id=43, lock_dir=tmp_path),
    ):
        env, fds = held.handed_to_child(dict(os.environ))
        assert _child(43, tmp_path, env, fds).startswith("refused --domain-id: domain 43")


def test_children_of_the_run_do_not_see_the_handed_lock(tmp_path):
    with isolation.reserve_domain(domain_id=42, lock_dir=tmp_path) as held:
        env, _ = held.handed_to_child(dict(os.environ))
        assert isolation.INHERITED_LOCK_FD not in held.environment(env)
