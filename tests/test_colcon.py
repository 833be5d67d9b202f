"""The colcon workspace builds: a copy of ``ros_ws`` (its ``src/`` symlinks resolved, so the copy
builds the real packages) goes through a plain ``colcon build`` with no ROS underlay, and every
console script lands in ``install/<pkg>/lib/<pkg>/`` as ``setup.cfg`` asks."""

from __future__ import annotations

import ast
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

VENV_BIN = Path(sys.executable).parent
REPO = Path(__file__).resolve().parent.parent
WORKSPACE = REPO / "ros_ws"
PACKAGES = ("motor_sim", "controllers", "servo_sim")


def console_scripts(setup_py: Path) -> list[str]:
    """The names of the ``console_scripts`` entry points in a setup.py (read, not run)."""
    tree = ast.parse(setup_py.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.keyword) and node.arg == "entry_points":
            entry_points = ast.literal_eval(node.value)
            return [spec.split("=")[0].strip() for spec in entry_points["console_scripts"]]
    raise AssertionError(f"{setup_py}: no entry_points")


def test_console_scripts_are_the_documented_executables() -> None:
    """The expectation below is not just read back from setup.py: these names are the interface."""
    found = {pkg: console_scripts(WORKSPACE / "src" / pkg / "setup.py") for pkg in PACKAGES}
    assert "motor_sim_node" in found["motor_sim"]
    expected = {"pid_controller", "smc_controller", "arsmc_controller", "bond_graph_controller"}
    assert expected <= set(found["controllers"])
    assert {"servo-sim", "recorder"} <= set(found["servo_sim"])


@pytest.fixture(scope="module")
def built_workspace(tmp_path_factory) -> Path:
    colcon = shutil.which("colcon", path=str(VENV_BIN)) or shutil.which("colcon")
    if colcon is None:
        pytest.skip("colcon is not installed (pip install colcon-common-extensions)")
    ws = tmp_path_factory.mktemp("ros_ws")
    for entry in (WORKSPACE / "src").iterdir():
        source = entry.resolve()  # the src/ entries are symlinks to ../../src/<pkg>
        shutil.copytree(
            source,
            ws / "src" / entry.name,
            ignore=shutil.ignore_patterns("*.egg-info", "__pycache__", "build", "install"),
        )
    env = dict(os.environ)
    env["PATH"] = f"{VENV_BIN}{os.pathsep}{env.get('PATH', '')}"
    for var in ("AMENT_PREFIX_PATH", "COLCON_PREFIX_PATH", "CMAKE_PREFIX_PATH"):
        env.pop(var, None)
    result = subprocess.run(
        [colcon, "build"], cwd=ws, env=env, capture_output=True, text=True, timeout=300
    )
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    return ws


@pytest.mark.parametrize("package", PACKAGES)
def test_colcon_build_installs_every_executable(built_workspace: Path, package: str) -> None:
    lib = built_workspace / "install" / package / "lib" / package
    expected = console_scripts(built_workspace / "src" / package / "setup.py")
    assert expected
    for name in expected:
        script = lib / name
        assert script.is_file(), f"{script} missing; {package}/lib has {sorted(os.listdir(lib))}"
        assert os.access(script, os.X_OK), f"{script} is not executable"
    share = built_workspace / "install" / package / "share"
    assert (share / package / "package.xml").is_file()
    assert (share / "ament_index" / "resource_index" / "packages" / package).is_file()


def test_installed_package_holds_the_real_sources(built_workspace: Path) -> None:
    """The copy built the project's packages, not empty shells: modules are installed."""
    source = built_workspace / "src" / "motor_sim"
    assert not source.is_symlink()
    site = next((built_workspace / "install" / "motor_sim" / "lib").glob("python3*/site-packages"))
    installed = (site / "motor_sim" / "plant.py").read_text()
    assert "class Plant" in installed
    assert installed == (source / "motor_sim" / "plant.py").read_text()


def test_installed_servo_sim_script_runs(built_workspace: Path) -> None:
    script = built_workspace / "install" / "servo_sim" / "lib" / "servo_sim" / "servo-sim"
    result = subprocess.run(
        [str(script), "-h"], capture_output=True, text=True, timeout=60, check=False
    )
    assert result.returncode == 0, result.stderr
    assert "run" in result.stdout and "export" in result.stdout
