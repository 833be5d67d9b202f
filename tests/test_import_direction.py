"""The import direction of the three packages is one-way (see docs/architecture.md).

* servo_sim's layers import only the layers before them (and the base modules);
* motor_sim's core never imports its ROS shell, rclpy or the other packages; controllers never
  import servo_sim;
* the laws never import the plant;
* experiment, results, sim, analysis and the bag reader/writer import no ROS at all.

Written by the layout script (``layout_move.py``); modules it does not know are not judged.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
SERVO_SIM = SRC / "servo_sim" / "servo_sim"
MOTOR_SIM = SRC / "motor_sim" / "motor_sim"
CONTROLLERS = SRC / "controllers" / "controllers"
BASE = ("errors", "paths", "progress")
LAYERS = ("experiment", "recording", "results", "sim", "analysis", "orchestration", "tools")
ROS_PACKAGES = (
    "rclpy",
    "rcl_interfaces",
    "builtin_interfaces",
    "diagnostic_msgs",
    "geometry_msgs",
    "rosgraph_msgs",
    "sensor_msgs",
    "std_msgs",
    "trajectory_msgs",
)


def _imports(path: Path) -> set[str]:
    """Every module ``path`` imports, at the top or inside functions (absolute names)."""
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
            names.update(f"{node.module}.{alias.name}" for alias in node.names)
    return names


def _layer(module: str) -> str | None:
    """The layer of a servo_sim module name (None: the base, the CLI or not classified)."""
    parts = module.split(".")
    if parts[0] != "servo_sim" or len(parts) < 2:
        return None
    return parts[1] if parts[1] in LAYERS else None


def _modules(root: Path, package: str) -> list[tuple[str, Path]]:
    out = []
    for path in sorted(root.rglob("*.py")):
        rel = path.relative_to(root).with_suffix("")
        parts = [package, *rel.parts]
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out.append((".".join(parts), path))
    return out


@pytest.mark.parametrize(
    ("module", "path"), _modules(SERVO_SIM, "servo_sim"), ids=lambda v: str(v).split("/")[-1]
)
def test_servo_sim_layers_import_only_the_layers_before_them(module: str, path: Path) -> None:
    own = _layer(module)
    if own is None:
        return
    allowed = set(LAYERS[: LAYERS.index(own) + 1])
    for name in _imports(path):
        target = _layer(name)
        if target is not None:
            assert target in allowed, f"{module} (layer {own}) imports {name} (layer {target})"
        elif name.startswith("servo_sim.") and name.split(".")[1] == "cli":
            pytest.fail(f"{module} imports the CLI")


@pytest.mark.parametrize(
    ("module", "path"), _modules(MOTOR_SIM, "motor_sim"), ids=lambda v: str(v).split("/")[-1]
)
def test_motor_sim_core_imports_no_ros_and_no_other_package(module: str, path: Path) -> None:
    for name in _imports(path):
        top = name.split(".")[0]
        assert top not in ("controllers", "servo_sim"), f"{module} imports {name}"
        if not module.startswith("motor_sim.ros"):
            assert top not in ROS_PACKAGES, f"{module} imports {name}"
            assert not name.startswith("motor_sim.ros"), f"{module} imports {name}"


@pytest.mark.parametrize(
    ("module", "path"), _modules(CONTROLLERS, "controllers"), ids=lambda v: str(v).split("/")[-1]
)
def test_controllers_never_import_servo_sim(module: str, path: Path) -> None:
    for name in _imports(path):
        assert name.split(".")[0] != "servo_sim", f"{module} imports {name}"
        if not module.startswith("controllers.ros"):
            assert name.split(".")[0] not in ROS_PACKAGES, f"{module} imports {name}"


def _fresh_import(code: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=300, check=False
    )


def test_the_laws_never_import_the_plant() -> None:
    laws = [
        m for m, _ in _modules(CONTROLLERS, "controllers") if not m.startswith("controllers.ros")
    ]
    plant = (
        "motor_sim.plant",
        "motor_sim.integrator",
        "motor_sim.plant_settings",
        "motor_sim.models",
    )
    done = _fresh_import(
        "import importlib, sys\n"
        f"for m in {laws!r}:\n"
        "    importlib.import_module(m)\n"
        "print(sorted(m for m in sys.modules\n"
        f"             if m in {plant!r} or m.startswith('motor_sim.bondgraph')))\n"
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "[]", f"the laws import the plant: {done.stdout.strip()}"


def test_the_layers_without_ros_import_with_rclpy_unimportable() -> None:
    pure = [
        m
        for m, _ in _modules(SERVO_SIM, "servo_sim")
        if _layer(m) in ("experiment", "results", "sim", "analysis")
    ]
    pure += ["servo_sim.recording.bag_reader", "servo_sim.recording.bag_writer"]
    done = _fresh_import(
        "import importlib, sys\n"
        f"for name in {ROS_PACKAGES!r}:\n"
        "    sys.modules[name] = None\n"
        f"for m in {pure!r}:\n"
        "    importlib.import_module(m)\n"
    )
    assert done.returncode == 0, done.stderr
