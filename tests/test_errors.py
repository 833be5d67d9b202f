"""Error contract: user errors subclass one root per package and exit 2 with one line; anything
else is a bug and ends with a traceback and exit 1."""

from __future__ import annotations

import inspect
import subprocess
import sys

import pytest

import controllers.base
import controllers.motor_design
import motor_sim.bondgraph.errors
import motor_sim.events
import motor_sim.plant
import motor_sim.profiles
import motor_sim.ros_params
import servo_sim.analysis.plots
import servo_sim.experiment.located_yaml
import servo_sim.orchestration.split_hosts
import servo_sim.recording.bag_reader
import servo_sim.results.rundir
import servo_sim.sim.batch
from controllers.errors import ControllersError
from motor_sim.errors import MotorSimError
from servo_sim.errors import USER_ERRORS, DomainError, ServoSimError
from servo_sim.orchestration import domains as isolation

ROOTS = {
    "motor_sim": MotorSimError,
    "controllers": ControllersError,
    "servo_sim": ServoSimError,
}
MODULES = (
    controllers.base,
    controllers.motor_design,
    motor_sim.bondgraph.errors,
    motor_sim.events,
    motor_sim.plant,
    motor_sim.profiles,
    motor_sim.ros_params,
    servo_sim.recording.bag_reader,
    servo_sim.sim.batch,
    servo_sim.analysis.plots,
    servo_sim.results.rundir,
    servo_sim.orchestration.split_hosts,
    servo_sim.experiment.located_yaml,
)


@pytest.mark.parametrize("module", MODULES, ids=lambda m: m.__name__)
def test_every_error_class_derives_from_its_package_root(module):
    classes = [
        c
        for _, c in inspect.getmembers(module, inspect.isclass)
        if issubclass(c, Exception) and c.__module__ == module.__name__
    ]
    assert classes, f"{module.__name__} defines no error class"
    root = ROOTS[module.__name__.split(".")[0]]
    for cls in classes:
        assert issubclass(cls, root), f"{cls.__qualname__} is not a {root.__name__}"


def _cli(code: str) -> subprocess.CompletedProcess[str]:
    """Run ``code`` (which ends by calling the CLI) in a fresh interpreter."""
    return subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=False
    )


def test_a_user_error_exits_2_with_one_line(tmp_path):
    missing = tmp_path / "missing"
    proc = _cli(
        "import sys; from servo_sim.cli import main; "
        f"sys.exit(main(['export', {str(missing)!r}, '--csv', {str(tmp_path / 'x.csv')!r}]))"
    )
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.strip().splitlines() == [f"servo-sim export: {missing}: does not exist"]


def test_an_internal_error_is_a_traceback_and_exit_1(tmp_path):
    """A ValueError from a bug (here injected into the export) is not reported as bad input."""
    proc = _cli(
        "import sys\n"
        "import servo_sim.analysis.export\n"
        "def broken(*args, **kwargs):\n"
        "    raise ValueError('injected internal error')\n"
        "servo_sim.analysis.export.export_csv = broken\n"
        "from servo_sim.cli import main\n"
        f"sys.exit(main(['export', {str(tmp_path)!r}, '--csv', {str(tmp_path / 'x.csv')!r}]))\n"
    )
    assert proc.returncode == 1, proc.stderr
    assert "Traceback (most recent call last)" in proc.stderr
    assert proc.stderr.strip().splitlines()[-1] == "ValueError: injected internal error"


def test_the_cli_catches_exactly_the_package_roots():
    assert set(USER_ERRORS) == set(ROOTS.values())


def test_auto_pick_with_every_domain_taken_names_the_range(monkeypatch, tmp_path):
    """With all candidates held, the error says none is free (not that --domain-id is taken)."""
    monkeypatch.setattr(isolation, "LOCK_DIR", tmp_path)
    candidates = range(7, 9)
    held = [isolation.reserve_domain(domain_id=d) for d in candidates]
    try:
        with pytest.raises(DomainError, match=r"^no free ROS domain id in 7\.\.8"):
            isolation.reserve_domain(candidates)
        with pytest.raises(DomainError, match=r"^--domain-id: domain 8 is in use"):
            isolation.reserve_domain(domain_id=8)
    finally:
        for reservation in held:
            reservation.close()
