"""The command watchdog: a step without a valid command in time puts the drive in its safe
state (counted in :class:`~motor_sim.drive_status.DriveStatus`); the next valid command
leaves it. Each streak is reported once, on entering and on leaving."""

from __future__ import annotations

from motor_sim.drive_status import DriveStatus


class Watchdog:
    """Safe-state transitions of the drive, on top of its :class:`DriveStatus`."""

    def __init__(self, status: DriveStatus) -> None:
        self.status = status

    def timed_out(self) -> bool:
        """No valid command this step: count it; True when this enters the safe state."""
        self.status.command_timeouts += 1
        if self.status.safe_active:
            return False
        self.status.safe_active = True
        return True

    def command_arrived(self) -> bool:
        """A valid command this step: True when this leaves the safe state."""
        if not self.status.safe_active:
            return False
        self.status.safe_active = False
        return True
