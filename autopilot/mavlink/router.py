"""Incoming MAVLink from ground stations: one handler per message type in a dispatch table.

`route()` applies the rules every message shares: drop our own echoes, ignore messages addressed
to another system/component, count unknown ids, then call the handler for the type. Handlers see
only a `HandlerContext` (`autopilot.mavlink.context`), never the vehicle.
"""
from __future__ import annotations

from typing import TYPE_CHECKING, Callable

from pymavlink.dialects.v20 import common as mavlink

from autopilot.mavlink import commands, ftp, params_protocol
from autopilot.mavlink.context import HandlerContext
from autopilot.mavlink.faults import InputFault
from autopilot.mavlink.position_targets import PositionTargetMessage
from px4.modes import decode_custom_mode, describe_codes, mode_from_codes
from px4.wire import Severity

if TYPE_CHECKING:
    from autopilot.mavlink.link import Link

Handler = Callable[[HandlerContext, "Link", object], None]


def on_command_long(ctx: HandlerContext, link: "Link", msg) -> None:
    commands.answer_command(ctx, link, commands.request_from_long(msg))


def on_command_int(ctx: HandlerContext, link: "Link", msg) -> None:
    commands.answer_command(ctx, link, commands.request_from_int(msg))


def on_set_mode(ctx: HandlerContext, link: "Link", msg) -> None:
    if not msg.base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
        ctx.faults.record(InputFault.BAD_COMMAND, "SET_MODE without custom mode flag")
        return
    main, sub = decode_custom_mode(int(msg.custom_mode))
    ctx.commander.set_mode(mode_from_codes(main, sub), describe_codes(main, sub))


def on_set_attitude_target(ctx: HandlerContext, link: "Link", msg) -> None:
    ctx.offboard.attitude_target(tuple(msg.q), (msg.body_roll_rate, msg.body_pitch_rate, msg.body_yaw_rate),
                                 float(msg.thrust), int(msg.type_mask), int(msg.time_boot_ms))


def _position_target_message(msg, is_global: bool) -> PositionTargetMessage:
    x, y = (msg.lat_int * 1e-7, msg.lon_int * 1e-7) if is_global else (msg.x, msg.y)
    z = msg.alt if is_global else msg.z
    return PositionTargetMessage(int(msg.coordinate_frame), int(msg.type_mask), float(x), float(y), float(z),
                                 float(msg.vx), float(msg.vy), float(msg.vz), float(msg.afx), float(msg.afy),
                                 float(msg.afz), float(msg.yaw), float(msg.yaw_rate), int(msg.time_boot_ms), is_global)


def on_set_position_target_local_ned(ctx: HandlerContext, link: "Link", msg) -> None:
    """Vertical-only targets in MAV_FRAME_LOCAL_NED take the attitude path they always took (z,
    vz, yaw with SET_ATTITUDE_TARGET, trajectory samples); the others the horizontal loop."""
    target = _position_target_message(msg, False)
    if target.horizontal_ignored and target.frame == mavlink.MAV_FRAME_LOCAL_NED:
        ctx.offboard.position_target(int(msg.coordinate_frame), int(msg.type_mask), float(msg.z), float(msg.vz),
                                     float(msg.yaw), int(msg.time_boot_ms))
    else:
        ctx.offboard.position_target_full(target)


def on_set_position_target_global_int(ctx: HandlerContext, link: "Link", msg) -> None:
    ctx.offboard.position_target_full(_position_target_message(msg, True))


def on_timesync(ctx: HandlerContext, link: "Link", msg) -> None:
    if msg.tc1 == 0:  # a request: answer with our time (ns) and the requester's ts1
        link.send(mavlink.MAVLink_timesync_message(ctx.now_us() * 1000, msg.ts1))


def on_file_transfer_protocol(ctx: HandlerContext, link: "Link", msg) -> None:
    link.send(ftp.nak_for(msg.payload, msg.get_srcSystem(), msg.get_srcComponent()))


def on_mission_message(ctx: HandlerContext, link: "Link", msg) -> None:
    """MISSION_COUNT, _ITEM(_INT), _REQUEST_LIST, _REQUEST(_INT), _ACK, _CLEAR_ALL, _SET_CURRENT:
    the mission protocol (`autopilot.mavlink.mission_protocol`); without one, every plan is empty."""
    if ctx.missions is not None:
        ctx.missions.handle(link, msg)
    elif msg.get_type() == "MISSION_REQUEST_LIST":
        link.send(mavlink.MAVLink_mission_count_message(msg.get_srcSystem(), msg.get_srcComponent(), 0,
                                                        getattr(msg, "mission_type", 0)))


def on_log_message(ctx: HandlerContext, link: "Link", msg) -> None:
    """LOG_REQUEST_LIST / LOG_REQUEST_DATA / LOG_REQUEST_END / LOG_ERASE: answered by the log
    download service on the link they came on (in bounded batches from the service tick)."""
    ctx.logs.handle(link, msg)


def on_setup_signing(ctx: HandlerContext, link: "Link", msg) -> None:
    """SETUP_SIGNING reaches a handler only if the link let it through: unsigned while signing is
    off, else signed with the current key (autopilot.mavlink.signing). Refused while armed."""
    if ctx.commander.armed:
        ctx.gcs.statustext(Severity.WARNING, "Signing setup refused: vehicle armed")
        return
    outcome = ctx.signing.setup(bytes(msg.secret_key), int(msg.initial_timestamp))
    ctx.gcs.statustext(outcome.severity, outcome.text)


def on_heartbeat(ctx: HandlerContext, link: "Link", msg) -> None:
    """A ground station's HEARTBEAT (type GCS, as QGroundControl, MAVProxy and MAVSDK send them)
    keeps the data link alive (the data link loss failsafe, docs/safety.md); other components'
    are ignored."""
    if int(msg.type) == mavlink.MAV_TYPE_GCS:
        ctx.commander.gcs_heartbeat()


def on_ignore(ctx: HandlerContext, link: "Link", msg) -> None:
    """Messages a ground station sends routinely that need no answer."""


GCS_HANDLERS: dict[str, Handler] = {
    "COMMAND_LONG": on_command_long,
    "COMMAND_INT": on_command_int,
    "SET_MODE": on_set_mode,
    "PARAM_REQUEST_LIST": params_protocol.handle_request_list,
    "PARAM_REQUEST_READ": params_protocol.handle_request_read,
    "PARAM_SET": params_protocol.handle_param_set,
    "SET_ATTITUDE_TARGET": on_set_attitude_target,
    "SET_POSITION_TARGET_LOCAL_NED": on_set_position_target_local_ned,
    "SET_POSITION_TARGET_GLOBAL_INT": on_set_position_target_global_int,
    "TIMESYNC": on_timesync,
    "FILE_TRANSFER_PROTOCOL": on_file_transfer_protocol,
    **{name: on_mission_message for name in ("MISSION_COUNT", "MISSION_ITEM", "MISSION_ITEM_INT", "MISSION_REQUEST_LIST",
                                             "MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_ACK",
                                             "MISSION_CLEAR_ALL", "MISSION_SET_CURRENT")},
    "LOG_REQUEST_LIST": on_log_message,
    "LOG_REQUEST_DATA": on_log_message,
    "LOG_REQUEST_END": on_log_message,
    "LOG_ERASE": on_log_message,
    "SETUP_SIGNING": on_setup_signing,
    "HEARTBEAT": on_heartbeat,
    "REQUEST_DATA_STREAM": on_ignore,
    "SYSTEM_TIME": on_ignore,
    "MANUAL_CONTROL": on_ignore,
}


def is_for_us(msg, sysid: int, compid: int) -> bool:
    """Messages with a target are ours when addressed to us or broadcast (0)."""
    target_system = getattr(msg, "target_system", None)
    if target_system is not None and target_system not in (0, sysid):
        return False
    target_component = getattr(msg, "target_component", None)
    if target_component is not None and target_component not in (0, compid):
        return False
    return True


def route(ctx: HandlerContext, link: "Link", msg, handlers: dict[str, Handler] = GCS_HANDLERS) -> None:
    mtype = msg.get_type()
    if mtype.startswith("UNKNOWN_"):
        ctx.faults.record(InputFault.UNKNOWN_MESSAGE, f"unknown message id {msg.get_msgId()}")
        return
    if msg.get_srcSystem() == ctx.sysid and msg.get_srcComponent() == ctx.compid:
        return  # our own message echoed back
    if not is_for_us(msg, ctx.sysid, ctx.compid):
        ctx.faults.record(InputFault.FOREIGN_TARGET)
        return
    handler = handlers.get(mtype)
    if handler is None:
        ctx.faults.record(InputFault.UNHANDLED_MESSAGE)
        return
    try:
        handler(ctx, link, msg)
    except (ValueError, OverflowError, TypeError, ArithmeticError) as exc:
        # a value that slipped past the checks must not stop the loop
        ctx.faults.record(InputFault.BAD_COMMAND, f"{mtype}: {type(exc).__name__}")
