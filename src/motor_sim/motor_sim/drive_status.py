"""The drive's health as the watchdog sees it: level, message and counters for /diagnostics.

Pure logic shared by the plant node and the in-process loop. Levels follow
diagnostic_msgs/DiagnosticStatus: OK, WARN (commands were clamped or rejected since the last
report), ERROR (no valid command within the timeout: the drive is in its safe state).
"""

from __future__ import annotations

from dataclasses import dataclass

OK, WARN, ERROR = 0, 1, 2
SAFE_STATES = ("coast", "brake")
STATUS_NAME = "motor_sim: drive"


@dataclass
class DriveStatus:
    """Counters of the drive and the level they amount to since the last report."""

    safe_state: str = "coast"
    command_timeouts: int = 0
    rejected_commands: int = 0
    clamped_commands: int = 0
    safe_active: bool = False
    _reported: tuple[int, int] = (0, 0)
    _level: int = OK

    def level(self, rejected: int, clamped: int) -> int:
        """The level now: ERROR in the safe state, WARN if commands were altered since the
        last report, else OK."""
        if self.safe_active:
            return ERROR
        if (rejected, clamped) != self._reported:
            return WARN
        return OK

    def message(self, level: int, voltage_max: float) -> str:
        """A one-line, human-readable state of the drive."""
        if level == ERROR:
            return (
                f"no valid command: safe state ({self.safe_state}), "
                f"{self.command_timeouts} timeouts"
            )
        if level == WARN:
            return (
                f"commands altered: {self.rejected_commands} non-finite rejected, "
                f"{self.clamped_commands} clamped to +-{voltage_max:g} V"
            )
        return "running"

    def report(
        self, rejected: int, clamped: int, voltage_max: float
    ) -> tuple[int, str, dict[str, str]]:
        """Level, message and values of a status report; marks the counters as reported."""
        self.rejected_commands, self.clamped_commands = rejected, clamped
        level = self.level(rejected, clamped)
        self._reported = (rejected, clamped)
        self._level = level
        values = {
            "safe_state": self.safe_state,
            "safe_state_active": str(self.safe_active).lower(),
            "command_timeouts": str(self.command_timeouts),
            "rejected_commands": str(rejected),
            "clamped_commands": str(clamped),
            "voltage_max": repr(voltage_max),
        }
        return level, self.message(level, voltage_max), values

    def changed(self, rejected: int, clamped: int) -> bool:
        """Whether the level differs from the last report (report at once then)."""
        return self.level(rejected, clamped) != self._level
