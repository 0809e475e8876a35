"""Bad input bookkeeping: every kind of bad input is counted, and reported once by STATUSTEXT."""
from __future__ import annotations

import enum
from collections import Counter


class InputFault(enum.Enum):
    BAD_FRAME = "malformed or corrupt MAVLink frames"
    UNKNOWN_MESSAGE = "unknown message ids"
    FOREIGN_TARGET = "messages for other systems ignored"
    UNHANDLED_MESSAGE = "unhandled message types ignored"
    BAD_SETPOINT = "offboard setpoints rejected"
    SANITISED_SETPOINT = "offboard setpoints sanitised"
    BAD_PLANT_SAMPLE = "plant samples rejected"
    SANITISED_PLANT_SAMPLE = "plant quaternions normalised"
    BAD_COMMAND = "commands with bad parameters"
    BAD_PARAM_REQUEST = "bad parameter requests"
    # signing on (autopilot.mavlink.signing): refused before any handler sees them
    UNSIGNED = "unsigned messages rejected"
    BAD_SIGNATURE = "messages with a wrong signature rejected"
    REPLAYED = "replayed signed messages rejected"
    STALE_TIMESTAMP = "stale signing timestamps rejected"
    BAD_MISSION_ITEM = "mission items refused"


# Faults too ordinary to announce (a GCS sends many message types we do not use).
QUIET = frozenset({InputFault.UNHANDLED_MESSAGE, InputFault.FOREIGN_TARGET})


class FaultCounter:
    def __init__(self) -> None:
        self.counts: Counter[InputFault] = Counter()
        self._announced: set[InputFault] = set()
        self._pending: list[str] = []

    def record(self, fault: InputFault, detail: str = "", n: int = 1) -> None:
        if n <= 0:
            return
        self.counts[fault] += n
        if fault not in self._announced and fault not in QUIET:
            self._announced.add(fault)
            self._pending.append(f"Input: {detail or fault.value}")

    def has_reports(self) -> bool:
        """A report is waiting for `drain_reports` (the notice flush's cheap check)."""
        return bool(self._pending)

    def drain_reports(self) -> list[str]:
        out, self._pending = self._pending, []
        return out

    @property
    def total(self) -> int:
        return sum(v for k, v in self.counts.items() if k not in QUIET)
