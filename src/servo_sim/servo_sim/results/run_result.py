"""What a run returns and how it fails, without the ROS imports of
:mod:`servo_sim.orchestration.ros_run`."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from servo_sim.errors import ServoSimError


class RunError(ServoSimError, RuntimeError):
    """A run could not complete; the message says which node failed and when."""

    def __init__(self, message: str, exit_code: int = 1) -> None:
        super().__init__(message)
        self.exit_code = exit_code


@dataclass
class RunResult:
    """Where a run's outputs are and how it ended."""

    out: Path
    bag: Path
    summary: dict[str, Any]
    #: What reading the bag back gives, when the run has it in memory (in-process runs).
    data: Any = None


def _counts_line(summary: dict[str, Any]) -> str:
    counts = summary.get("message_counts", {})
    return ", ".join(f"{t} {c}" for t, c in sorted(counts.items()))


def describe_result(result: RunResult) -> str:
    """Lines telling the user where the outputs are."""
    s = result.summary
    lines = [
        f"run '{s['experiment']['name']}' ({s['mode']}): {s['steps']} steps, "
        f"{s['sim_time']:.3f} s simulated in {s['wall_time']:.1f} s",
        f"  bag:      {result.bag}",
        f"  run.json: {result.out / 'run.json'}",
    ]
    if s.get("message_counts"):
        lines.append(f"  recorded: {_counts_line(s)}")
    return "\n".join(lines)
