"""Shared ground-station helpers for the gcs_scripts (pymavlink): connect, wait for the
heartbeat, arm, modes, parameters, and a context manager that flies (crazyflie's MotionCommander).

    from gcs_scripts.common import connect, flying

    with connect("udpin:127.0.0.1:14540") as vehicle:       # waits for the autopilot's heartbeat
        print(vehicle.mode, vehicle.armed)
        vehicle.set_param("MIS_TAKEOFF_ALT", 5.0)
        with flying(vehicle, altitude_m=5.0):                # arm + take off ... land + disarmed
            vehicle.set_mode(FlightMode.OFFBOARD)

API (every wait is bounded by a wall-clock timeout and raises `VehicleError` on failure):

- `connect(url, timeout_s=30, signing_key=None) -> VehicleConnection`; `VehicleConnection.close()` (also a
  context manager). With a `signing_key` (32 bytes; `--signing-key-file` in every script) the connection
  signs what it sends (MAVLink 2, pymavlink's `setup_signing`) and accepts only validly signed messages.
- `VehicleConnection.recv(types, timeout_s, condition=None)`: the next message of `types`, or None.
- `VehicleConnection.mode` (`px4.modes.FlightMode`, None before a HEARTBEAT), `.mode_name`, `.armed`,
  `.vehicle_time_s` (last timestamp seen, vehicle time), `.statustexts` (texts received so far),
  `.wait_heartbeat(condition, timeout_s)`.
- `VehicleConnection.command(cmd, *params)` -> COMMAND_ACK (retries like MAVSDK: every 0.5 s, up to 4 times).
- `arm(force=False)`, `disarm(force=False)`, `set_mode(FlightMode)`, `takeoff(altitude_m)`, `land()`,
  `wait_mode(FlightMode)`, `wait_disarmed()`.
- `get_param(name)`, `set_param(name, value)`, `list_params()` (PX4 bytewise INT32 encoding).
- `set_message_interval(name, rate_hz)`.

URLs are pymavlink's: `udpin:127.0.0.1:14550` (the autopilot's GCS link), `udpin:127.0.0.1:14540`
(its offboard API link), `serial:/dev/ttyUSB0:57600` is `/dev/ttyUSB0,57600` in pymavlink terms.
The helper sends a 1 Hz GCS HEARTBEAT (wall clock) while it receives.
"""
from __future__ import annotations

import contextlib
import math
import os
import time
from typing import Callable, Iterable, Iterator

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

from px4.modes import FlightMode  # noqa: E402
from px4.signing import key_file_argument  # noqa: E402
from px4.wire import FORCE_ARM_MAGIC, ParamType, decode_param, encode_param  # noqa: E402

DEFAULT_GCS_URL = "udpin:127.0.0.1:14550"
DEFAULT_OFFBOARD_URL = "udpin:127.0.0.1:14540"
PARAM_TYPE_INT32 = ParamType.INT32
PARAM_TYPE_REAL32 = ParamType.REAL32


class VehicleError(RuntimeError):
    """The vehicle did not answer, refused, or did not reach the expected state in time."""


def _time_s(msg) -> float | None:
    """Vehicle time of a message with a boot timestamp (time_boot_ms or time_usec), else None."""
    t = getattr(msg, "time_boot_ms", None)
    if t is not None:
        return t * 1e-3
    t = getattr(msg, "time_usec", None)
    if t is not None and msg.get_type() not in ("SYSTEM_TIME",):
        return t * 1e-6
    return None


class VehicleConnection:
    """A pymavlink connection to one autopilot (the first system that sends a HEARTBEAT)."""

    def __init__(self, url: str, source_system: int = 255, source_component: int = 190,
                 signing_key: bytes | None = None):
        self.url = url
        self.conn = mavutil.mavlink_connection(url, source_system=source_system,
                                               source_component=source_component, dialect="common")
        self.signed = signing_key is not None
        if signing_key is not None:  # timestamp from the wall clock; unsigned messages are refused
            self.conn.setup_signing(signing_key, sign_outgoing=True)
        self.mav = self.conn.mav
        self.target_system = 0
        self.target_component = 0
        self.last_heartbeat = None
        self.vehicle_time_s = 0.0
        self.statustexts: list[str] = []
        self.on_message: Callable | None = None  # called with every message received
        self._next_gcs_heartbeat = 0.0

    # ---- receiving ------------------------------------------------------------------------
    def _note(self, msg) -> None:
        if msg.get_srcSystem() != self.target_system and self.target_system:
            return
        kind = msg.get_type()
        if kind == "HEARTBEAT" and msg.autopilot != mavlink.MAV_AUTOPILOT_INVALID:
            self.last_heartbeat = msg
        elif kind == "STATUSTEXT":
            self.statustexts.append(msg.text)
        t = _time_s(msg)
        if t is not None and kind not in ("HEARTBEAT",):
            self.vehicle_time_s = max(self.vehicle_time_s, t)
        if self.on_message is not None:
            self.on_message(msg)

    def send_gcs_heartbeat(self) -> None:
        """Our 1 Hz HEARTBEAT (wall clock), as every ground station sends."""
        now = time.monotonic()
        if now >= self._next_gcs_heartbeat:
            self._next_gcs_heartbeat = now + 1.0
            self.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)

    def poll(self, timeout_s: float = 0.0):
        """One message (any type) or None, after at most `timeout_s`."""
        self.send_gcs_heartbeat()
        msg = self.conn.recv_match(blocking=timeout_s > 0, timeout=timeout_s if timeout_s > 0 else None)
        if msg is None or msg.get_type() == "BAD_DATA":
            return None
        self._note(msg)
        return msg

    def recv(self, types: str | Iterable[str] | None = None, timeout_s: float = 3.0, condition=None):
        """The next message of `types` from the vehicle matching `condition`, or None after `timeout_s`."""
        wanted = {types} if isinstance(types, str) else (set(types) if types is not None else None)
        deadline = time.monotonic() + timeout_s
        for _ in range(1_000_000):
            left = deadline - time.monotonic()
            if left <= 0:
                return None
            msg = self.poll(min(left, 0.2))
            if msg is None or (self.target_system and msg.get_srcSystem() != self.target_system):
                continue
            if wanted is not None and msg.get_type() not in wanted:
                continue
            if condition is None or condition(msg):
                return msg
        return None

    def wait_heartbeat(self, condition=None, timeout_s: float = 10.0):
        """The next vehicle HEARTBEAT matching `condition`; `VehicleError` after `timeout_s`."""
        msg = self.recv("HEARTBEAT", timeout_s, lambda m: m.autopilot != mavlink.MAV_AUTOPILOT_INVALID
                        and (condition is None or condition(m)))
        if msg is None:
            hint = "; signing: does the vehicle have this key?" if self.signed else ""
            raise VehicleError(f"no matching HEARTBEAT from the vehicle within {timeout_s:g} s ({self.url}{hint})")
        if not self.target_system:
            self.target_system, self.target_component = msg.get_srcSystem(), msg.get_srcComponent()
        return msg

    @property
    def mode(self) -> FlightMode | None:
        """The mode the last HEARTBEAT showed (None before one arrived, or for a code PX4 does not define)."""
        hb = self.last_heartbeat
        return None if hb is None else FlightMode.from_custom_mode(hb.custom_mode)

    @property
    def mode_name(self) -> str:
        mode = self.mode
        return "UNKNOWN" if mode is None else mode.name

    @property
    def armed(self) -> bool:
        hb = self.last_heartbeat
        return bool(hb is not None and hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)

    # ---- commands -------------------------------------------------------------------------
    def command(self, command: int, *params: float, retries: int = 8, retry_s: float = 0.5):
        """COMMAND_LONG, resent every `retry_s` until a COMMAND_ACK; the ACK or `VehicleError`."""
        p = (list(params) + [0.0] * 7)[:7]
        for attempt in range(retries):
            self.mav.command_long_send(self.target_system, self.target_component, command, attempt, *p)
            ack = self.recv("COMMAND_ACK", retry_s, lambda m: m.command == command)
            if ack is not None:
                return ack
        raise VehicleError(f"no COMMAND_ACK for command {command} after {retries} tries")

    def _accepted(self, command: int, *params: float, what: str):
        n = len(self.statustexts)
        ack = self.command(command, *params)
        if ack.result != mavlink.MAV_RESULT_ACCEPTED:
            self.recv("STATUSTEXT", 0.5)
            reason = "; ".join(self.statustexts[n:]) or mavlink.enums["MAV_RESULT"][ack.result].name
            raise VehicleError(f"{what} refused: {reason}")
        return ack

    def arm(self, force: bool = False, timeout_s: float = 30.0) -> None:
        """Arm (retrying while the vehicle says TEMPORARILY_REJECTED, e.g. gains still loading)."""
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                self._accepted(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1, FORCE_ARM_MAGIC if force else 0, what="arming")
                break
            except VehicleError:
                if time.monotonic() > deadline:
                    raise
                # wait by reading, not sleeping: a lockstep vehicle streams at many times real
                # time, and a socket left unread for 0.5 s overflows and drops what comes next
                # (the ACK, the armed HEARTBEATs), while COM_DISARM_PRFLT runs on vehicle time
                self.recv(None, 0.5, lambda m: False)
        self.wait_heartbeat(lambda m: m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED, 10.0)

    def disarm(self, force: bool = False) -> None:
        self._accepted(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, FORCE_ARM_MAGIC if force else 0, what="disarming")
        self.wait_disarmed(10.0)

    def set_mode(self, mode: FlightMode, timeout_s: float = 5.0) -> None:
        """DO_SET_MODE, then wait until the heartbeat shows `mode`."""
        main, sub = mode.value
        self._accepted(mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, main, sub,
                       what=f"mode {mode.name}")
        self.wait_mode(mode, timeout_s)

    def wait_mode(self, mode: FlightMode, timeout_s: float = 10.0):
        return self.wait_heartbeat(lambda m: FlightMode.from_custom_mode(m.custom_mode) is mode, timeout_s)

    def wait_disarmed(self, timeout_s: float = 60.0):
        return self.wait_heartbeat(lambda m: not m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED, timeout_s)

    def home_amsl_m(self, timeout_s: float = 20.0, ask_every_s: float = 1.0) -> float:
        """Home's altitude AMSL [m], asked for every `ask_every_s` (a vehicle sends none before its
        estimator has an origin, which a lockstep vehicle on a busy machine reaches late)."""
        deadline = time.monotonic() + timeout_s
        while True:
            self.command(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_HOME_POSITION)
            left = deadline - time.monotonic()
            msg = self.recv("HOME_POSITION", max(0.0, min(ask_every_s, left)))
            if msg is not None:
                return msg.altitude * 1e-3
            if time.monotonic() >= deadline:
                raise VehicleError(f"no HOME_POSITION within {timeout_s:g} s")

    def takeoff(self, altitude_m: float | None = None, timeout_s: float = 120.0) -> None:
        """NAV_TAKEOFF to `altitude_m` above home (None: MIS_TAKEOFF_ALT); wait for AUTO LOITER."""
        alt = math.nan if altitude_m is None else self.home_amsl_m() + altitude_m
        self._accepted(mavlink.MAV_CMD_NAV_TAKEOFF, *([math.nan] * 6), alt, what="takeoff")
        self.wait_mode(FlightMode.AUTO_LOITER, timeout_s)

    def land(self) -> None:
        self._accepted(mavlink.MAV_CMD_NAV_LAND, *([math.nan] * 7), what="land")

    def set_message_interval(self, name: str, rate_hz: float) -> None:
        """Stream `name` at `rate_hz` on this link (vehicle time); 0: the default rate, < 0: off."""
        msg_id = getattr(mavlink, f"MAVLINK_MSG_ID_{name}")
        interval = 1e6 / rate_hz if rate_hz > 0 else (0 if rate_hz == 0 else -1)
        self._accepted(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, interval, what=f"{name} at {rate_hz:g} Hz")

    # ---- parameters -----------------------------------------------------------------------
    def get_param(self, name: str, timeout_s: float = 3.0) -> float:
        for _ in range(3):
            self.mav.param_request_read_send(self.target_system, self.target_component, name.encode(), -1)
            msg = self.recv("PARAM_VALUE", timeout_s / 3, lambda m: m.param_id == name)
            if msg is not None:
                return decode_param(msg.param_value, msg.param_type)
        raise VehicleError(f"no PARAM_VALUE for {name}")

    def list_params(self, timeout_s: float = 20.0) -> dict[str, tuple[float, int]]:
        """All parameters: {name: (value, param_type)}; missing indices are re-read one by one."""
        self.mav.param_request_list_send(self.target_system, self.target_component)
        got: dict[int, tuple[str, float, int]] = {}
        count = None
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline and (count is None or len(got) < count):
            msg = self.recv("PARAM_VALUE", 1.0)
            if msg is None:
                if count is None:
                    continue
                for i in range(count):
                    if i not in got:
                        self.mav.param_request_read_send(self.target_system, self.target_component, b"", i)
                continue
            count = msg.param_count
            got[msg.param_index] = (msg.param_id, decode_param(msg.param_value, msg.param_type), msg.param_type)
        if count is None or len(got) < count:
            raise VehicleError(f"parameter list incomplete: {len(got)} of {count}")
        return {name: (value, ptype) for _, (name, value, ptype) in sorted(got.items())}

    def set_param(self, name: str, value: float, timeout_s: float = 3.0) -> float:
        """PARAM_SET; the value in force afterwards. `VehicleError` if the vehicle kept another value."""
        ptype = None
        for _ in range(3):
            self.mav.param_request_read_send(self.target_system, self.target_component, name.encode(), -1)
            msg = self.recv("PARAM_VALUE", 1.0, lambda m: m.param_id == name)
            if msg is not None:
                ptype = msg.param_type
                break
        if ptype is None:
            raise VehicleError(f"unknown parameter {name} (no PARAM_VALUE)")
        n = len(self.statustexts)
        for _ in range(3):
            self.mav.param_set_send(self.target_system, self.target_component, name.encode(),
                                    encode_param(value, ptype), ptype)
            msg = self.recv("PARAM_VALUE", timeout_s / 3, lambda m: m.param_id == name)
            if msg is None:
                continue
            now = decode_param(msg.param_value, msg.param_type)
            if math.isclose(now, value, rel_tol=1e-6, abs_tol=1e-6):
                return now
            self.recv("STATUSTEXT", 0.3)
            reason = "; ".join(self.statustexts[n:]) or "value not accepted"
            raise VehicleError(f"{name}={value:g} refused ({name} is {now:g}): {reason}")
        raise VehicleError(f"no PARAM_VALUE answer to setting {name}")

    # ---- life cycle -----------------------------------------------------------------------
    def close(self) -> None:
        self.conn.close()

    def __enter__(self) -> "VehicleConnection":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def connect(url: str, timeout_s: float = 30.0, source_system: int = 255, source_component: int = 190,
            signing_key: bytes | None = None) -> VehicleConnection:
    """Open `url`, wait for the autopilot's HEARTBEAT (which fixes the target system)."""
    vehicle = VehicleConnection(url, source_system, source_component, signing_key)
    try:
        vehicle.wait_heartbeat(timeout_s=timeout_s)
    except BaseException:
        vehicle.close()
        raise
    return vehicle


@contextlib.contextmanager
def flying(vehicle: VehicleConnection, altitude_m: float | None = None, takeoff_timeout_s: float = 120.0,
           land_timeout_s: float = 180.0) -> Iterator[VehicleConnection]:
    """Arm and take off (to AUTO LOITER at `altitude_m` above home) on entry; on exit, however the
    block ends, land and wait until the vehicle has disarmed itself after touchdown. A vehicle left
    in an automatic mode by an earlier flight (LAND, RTL, MISSION) is switched to hold first (it
    cannot be armed in LAND or RTL, and arming in MISSION would fly the mission)."""
    if vehicle.mode in (FlightMode.AUTO_LAND, FlightMode.AUTO_RTL, FlightMode.AUTO_MISSION) and not vehicle.armed:
        vehicle.set_mode(FlightMode.AUTO_LOITER)
    vehicle.arm()
    try:
        vehicle.takeoff(altitude_m, takeoff_timeout_s)
        yield vehicle
    finally:
        if vehicle.armed or vehicle.mode is not FlightMode.AUTO_LAND:
            try:
                vehicle.land()
            except VehicleError:
                pass
        vehicle.wait_disarmed(land_timeout_s)


def add_connection_args(parser, default_url: str = DEFAULT_GCS_URL) -> None:
    """`--url` (pymavlink connection string), `--timeout` and `--signing-key-file` (the key as
    `args.signing_key`, bytes or None) for every script."""
    parser.add_argument("--url", default=default_url, help=f"pymavlink connection (default {default_url})")
    parser.add_argument("--timeout", type=float, default=30.0, help="seconds to wait for the vehicle's heartbeat")
    parser.add_argument("--signing-key-file", dest="signing_key", type=key_file_argument, default=None,
                        metavar="FILE", help="MAVLink 2 signing key (64 hex characters): sign what is sent")
