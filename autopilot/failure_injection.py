"""Failure injection (MAV_CMD_INJECT_FAILURE behind SYS_FAILURE_EN, docs/safety.md).

PX4 injects failures in its simulator's sensor and motor models; here the plant is another
process, so the autopilot checks the request, acknowledges it to the ground station (as PX4 does,
once it has dispatched it) and relays it on the plant link, where `lpv-sitl` carries it out and
answers with COMMAND_ACK. The plant's answer is reported as STATUSTEXT: "Failure injected: gps off"
(or "Failure cleared: gps") when carried out, an error when refused or not answered within
`PLANT_ACK_TIMEOUT_US`.

The vocabulary (units, types, instances, what the plant simulates) is `px4.failure`.
"""
from __future__ import annotations

from collections import deque
from typing import Callable

from pymavlink.dialects.v20 import common as mavlink

from px4.failure import FailureRequest, FailureType
from px4.wire import Severity

PLANT_ACK_TIMEOUT_US = 1_000_000
MAX_PENDING = 16


def inject_failure_message(request: FailureRequest, target_system: int, target_component: int):
    """The COMMAND_LONG that asks the plant to carry out `request`."""
    return mavlink.MAVLink_command_long_message(
        target_system, target_component, mavlink.MAV_CMD_INJECT_FAILURE, 0,
        float(request.unit), float(request.kind), float(request.instance), float(request.thrust_fraction),
        0.0, 0.0, 0.0)


class FailureRelay:
    """Requests sent to the plant and waiting for its COMMAND_ACK (oldest first).

    Parameters
    ----------
    send : sends a message on the plant link (None: no plant, every request fails)
    statustext : tells the operator
    target : (system, component) of the plant
    """

    def __init__(self, send: Callable[[object], None] | None, statustext: Callable[[Severity, str], None],
                 target: tuple[int, int] = (1, 25)) -> None:
        self._send = send
        self._statustext = statustext
        self._target = target
        self._pending: deque[tuple[int, FailureRequest]] = deque()
        self.active: dict[str, FailureRequest] = {}  # what the plant confirmed, by unit/instance

    @property
    def plant_present(self) -> bool:
        return self._send is not None

    def request(self, request: FailureRequest, now_us: int) -> None:
        if self._send is None:
            return
        if len(self._pending) >= MAX_PENDING:  # the plant stopped answering: the oldest is lost
            _, lost = self._pending.popleft()
            self._statustext(Severity.ERROR, f"Failure injection: no answer from the plant for {lost.label}")
        self._pending.append((now_us, request))
        self._send(inject_failure_message(request, *self._target))

    def on_plant_ack(self, msg) -> bool:
        """A COMMAND_ACK from the plant; True when it answered a pending injection."""
        if int(msg.command) != mavlink.MAV_CMD_INJECT_FAILURE or not self._pending:
            return False
        _, request = self._pending.popleft()
        key = f"{request.unit.name}/{request.instance}"
        if int(msg.result) == mavlink.MAV_RESULT_ACCEPTED:
            if request.kind is FailureType.OK:
                self.active = {k: v for k, v in self.active.items() if not k.startswith(request.unit.name + "/")
                               or (request.instance and k != key)}
                self._statustext(Severity.INFO, f"Failure cleared: {request.label.rsplit(' ', 1)[0]}")
            else:
                self.active[key] = request
                self._statustext(Severity.WARNING, f"Failure injected: {request.label}")
        else:
            self._statustext(Severity.ERROR, f"Failure injection refused by the plant: {request.label}")
        return True

    def service(self, now_us: int) -> None:
        while self._pending and now_us - self._pending[0][0] > PLANT_ACK_TIMEOUT_US:
            _, request = self._pending.popleft()
            self._statustext(Severity.ERROR, f"Failure injection: no answer from the plant for {request.label}")
