"""When a log file starts and stops: SDLOG_MODE as PX4's logger applies it (pure state machine).

    -1  disabled
     0  from arming until disarm (default): one file per arming
     1  from boot until the first disarm, then one file per arming
     2  from boot until shutdown: one file
     4  from the first arming until shutdown: one file

(PX4's 3, "while RC AUX1 is high", needs an RC input this vehicle does not have.)
"""
from __future__ import annotations

import enum
from dataclasses import dataclass


class LoggingMode(enum.IntEnum):
    DISABLED = -1
    WHILE_ARMED = 0
    BOOT_UNTIL_DISARM = 1
    BOOT_UNTIL_SHUTDOWN = 2
    FIRST_ARM_UNTIL_SHUTDOWN = 4


class LogAction(enum.Enum):
    NONE = "none"
    START = "start"
    STOP = "stop"


@dataclass
class LogSchedule:
    """Feed it the vehicle's events; it answers what the logger must do. `mode` may change at any
    time and counts from the next event."""

    mode: LoggingMode = LoggingMode.WHILE_ARMED
    logging: bool = False
    _armed_once: bool = False

    def _to(self, want: bool) -> LogAction:
        if want == self.logging:
            return LogAction.NONE
        self.logging = want
        return LogAction.START if want else LogAction.STOP

    def boot(self) -> LogAction:
        if self.mode in (LoggingMode.BOOT_UNTIL_DISARM, LoggingMode.BOOT_UNTIL_SHUTDOWN):
            return self._to(True)
        return LogAction.NONE

    def armed_changed(self, armed: bool) -> LogAction:
        first = armed and not self._armed_once
        self._armed_once = self._armed_once or armed
        if self.mode is LoggingMode.DISABLED:
            return self._to(False) if self.logging and not armed else LogAction.NONE
        if self.mode is LoggingMode.BOOT_UNTIL_SHUTDOWN:
            return LogAction.NONE
        if self.mode is LoggingMode.FIRST_ARM_UNTIL_SHUTDOWN:
            return self._to(True) if first else LogAction.NONE
        return self._to(armed)  # WHILE_ARMED, and BOOT_UNTIL_DISARM once booted

    def shutdown(self) -> LogAction:
        return self._to(False)
