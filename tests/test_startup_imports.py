"""Start-up stays light: `servo-sim --help` imports no numpy, and an in-process run of a cached
model (a friction one, with events) imports none of the heavy libraries it does not need."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

EXPERIMENTS = Path(__file__).resolve().parents[1] / "config" / "experiments"
#: What a cached in-process run must not import (each costs 0.3-2 s of start-up).
HEAVY = ("sympy", "scipy.optimize", "scipy.signal", "scipy.stats", "matplotlib", "control",
         "rclpy", "pandas")  # fmt: skip


def _loaded(code: str) -> list[str]:
    """Top-level and dotted module names loaded by running ``code`` in a fresh interpreter."""
    probe = code + "\nimport sys\nprint('\\n'.join(sorted(sys.modules)))\n"
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                          timeout=300, check=False)  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    return done.stdout.split()


def _heavy(modules: list[str], names: tuple[str, ...]) -> list[str]:
    return sorted(m for m in modules if any(m == n or m.startswith(n + ".") for n in names))


def test_help_imports_no_numpy() -> None:
    modules = _loaded(
        "from servo_sim.cli import main\ntry:\n    main(['--help'])\nexcept SystemExit:\n    pass\n"
    )
    assert _heavy(modules, ("numpy", *HEAVY)) == []


def test_cached_friction_run_imports_no_heavy_library(tmp_path: Path) -> None:
    # The small friction run from the Figs 14/15 file: 0.5 s, Coulomb events included.
    text = (EXPERIMENTS / "arsmc_general.yaml").read_text()
    text = text.replace("duration: 20.0", "duration: 2.0")
    exp = tmp_path / "arsmc_general_short.yaml"
    exp.write_text(text.replace("../", str(EXPERIMENTS.parent) + "/"))
    run = (
        "from servo_sim.cli import main\n"
        f"assert main(['run', {str(exp)!r}, '--in-process', '--out', {str(tmp_path / 'r')!r}, "
        "'--overwrite', '--no-progress']) == 0\n"
    )
    _loaded(run)  # the first run fills the model cache (sympy derives the model once)
    modules = _loaded(run)
    assert _heavy(modules, HEAVY) == []
    assert _heavy(modules, ("tqdm",)) == []  # --no-progress: no bar, no tqdm


def test_a_run_imports_no_other_subcommand_and_help_lists_them_all(tmp_path: Path) -> None:
    """`servo-sim run` parses without loading the modules of the other subcommands (the lab,
    the Foxglove bridge, the param tool, replay, the study), while `--help` lists every one."""
    from servo_sim import cli

    exp = tmp_path / "open_loop_step.yaml"
    exp.write_text(
        (EXPERIMENTS / "open_loop_step.yaml")
        .read_text()
        .replace("../", str(EXPERIMENTS.parent) + "/")
    )
    modules = _loaded(
        "from servo_sim.cli import main\n"
        f"assert main(['run', {str(exp)!r}, '--in-process', '--out', {str(tmp_path / 'r')!r}, "
        "'--no-progress']) == 0\n"
    )
    assert _heavy(modules, tuple(dict.fromkeys(cli.MODULE_COMMANDS.values()))) == []
    assert "servo_sim.tools.foxglove_bridge" not in modules
    listed = cli.build_parser()._subparsers._group_actions[0].choices
    assert set(cli.MODULE_COMMANDS) <= set(listed)
    for command in cli.MODULE_COMMANDS:  # each alone is there with its own options
        parser = cli.build_parser(command)
        assert command in parser._subparsers._group_actions[0].choices
