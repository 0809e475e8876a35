"""What a MAVLink handler may read and do: the narrow seam between the handlers (`router`,
`commands`, `params_protocol`) and the vehicle shell.

Handlers get one `HandlerContext`: the pure cores they act on (the commander, the parameter
store, the bad-input counter, vehicle time, home), small protocols for everything else,
`GcsOutput` (what goes back to ground stations), `OffboardInput` (where setpoints go) and
`SigningSetup` (SETUP_SIGNING), the log download service
(`autopilot.mavlink.log_transfer.LogService`, tested on its own), the failure relay and the
mission protocol (`autopilot.mavlink.mission_protocol.MissionService`, on the mission store and the
commander). Tests build a context from real pure cores and fakes of the protocols (`tests/mavlink/`).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable, Protocol

if TYPE_CHECKING:
    from autopilot.commander.commander import Commander
    from autopilot.failure_injection import FailureRelay
    from autopilot.mavlink.faults import FaultCounter
    from autopilot.mavlink.link import Link
    from autopilot.mavlink.log_transfer import LogService
    from autopilot.mavlink.signing import SetupOutcome
    from autopilot.mavlink.mission_protocol import MissionService
    from autopilot.mavlink.position_targets import PositionTargetMessage
    from autopilot.mavlink.streams import StreamScheduler
    from autopilot.params.store import ParamStore
    from px4.wire import Severity
    from quadrotor.frames import GeodeticOrigin


class GcsOutput(Protocol):
    """Messages back to ground stations (implemented by `autopilot.gcs_services.GcsServices`)."""

    links: list["Link"]

    def statustext(self, severity: "Severity", text: str) -> None:
        """STATUSTEXT on every GCS link."""

    def broadcast(self, msg) -> None:
        """`msg` on every GCS link."""

    def streams_for(self, link: "Link") -> "StreamScheduler":
        """The stream scheduler of `link` (SET_MESSAGE_INTERVAL, GET_MESSAGE_INTERVAL)."""

    def queue_param_list(self, link: "Link") -> None:
        """Send every PARAM_VALUE on `link`, in bounded batches."""

    def send_after_ack(self, link: "Link", msg) -> None:
        """Send `msg` on `link` right after the COMMAND_ACK being answered."""

    def flush_after_ack(self) -> None:
        """The ACK has gone out: send what was queued behind it, then pending notices."""

    def requested_messages(self, msg_id: int) -> list | None:
        """The messages answering REQUEST_MESSAGE for `msg_id` (None: not available)."""


class OffboardInput(Protocol):
    """Where offboard setpoints go (implemented by `autopilot.offboard.OffboardIntake`)."""

    def attitude_target(self, q: tuple[float, ...], body_rates: tuple[float, float, float], thrust: float,
                        type_mask: int, time_boot_ms: int = 0) -> None:
        """SET_ATTITUDE_TARGET fields."""

    def position_target(self, frame: int, type_mask: int, z_ned_m: float, vz_ned_m_s: float, yaw_rad: float,
                        time_boot_ms: int = 0) -> None:
        """SET_POSITION_TARGET_LOCAL_NED fields (the vertical ones and yaw; horizontal all ignored)."""

    def position_target_full(self, message: "PositionTargetMessage") -> None:
        """SET_POSITION_TARGET_LOCAL_NED with horizontal content or another frame, and
        SET_POSITION_TARGET_GLOBAL_INT."""


class SigningSetup(Protocol):
    """The vehicle's signing key (implemented by `autopilot.mavlink.signing.SigningControl`)."""

    def setup(self, secret_key: bytes, initial_timestamp: int) -> "SetupOutcome":
        """Install `secret_key` (all zero: signing off) and persist it."""


@dataclass(frozen=True)
class HandlerContext:
    sysid: int
    compid: int
    now_us: Callable[[], int]
    commander: "Commander"
    params: "ParamStore"
    faults: "FaultCounter"
    gcs: GcsOutput
    offboard: OffboardInput
    home: Callable[[], "GeodeticOrigin"]
    logs: "LogService"  # LOG_REQUEST_LIST / _DATA / _END, LOG_ERASE
    signing: SigningSetup
    failures: "FailureRelay"  # MAV_CMD_INJECT_FAILURE, relayed to the plant
    missions: "MissionService | None" = None  # the MISSION_* messages (None: no plans, MISSION_COUNT 0)
