"""COMMAND_LONG / COMMAND_INT: one handler per MAV_CMD, one helper that answers with COMMAND_ACK.

Handlers are idempotent (clients retry every ~0.5 s with the same command): asking for the state
the vehicle is already in is ACCEPTED again. Unused parameters may be NaN.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable

from pymavlink.dialects.v20 import common as mavlink

from autopilot.commander.commander import Decision, Verdict
from px4.modes import FlightMode, describe_codes, mode_from_codes
from px4.wire import FORCE_ARM_MAGIC
from autopilot.mavlink.faults import InputFault

if TYPE_CHECKING:
    from autopilot.mavlink.link import Link
    from autopilot.vehicle import Vehicle

MAV_RESULT = {
    Verdict.ACCEPTED: mavlink.MAV_RESULT_ACCEPTED,
    Verdict.TEMPORARILY_REJECTED: mavlink.MAV_RESULT_TEMPORARILY_REJECTED,
    Verdict.DENIED: mavlink.MAV_RESULT_DENIED,
    Verdict.UNSUPPORTED: mavlink.MAV_RESULT_UNSUPPORTED,
    Verdict.FAILED: mavlink.MAV_RESULT_FAILED,
}


@dataclass(frozen=True)
class CommandRequest:
    """COMMAND_LONG and COMMAND_INT in one form (COMMAND_INT's x/y are kept as floats)."""

    command: int
    params: tuple[float, float, float, float, float, float, float]
    source_system: int
    source_component: int
    is_int: bool = False

    def p(self, i: int) -> float:
        """Parameter i (1-based)."""
        return float(self.params[i - 1])


Handler = Callable[["Vehicle", CommandRequest, "Link"], Decision]


def _finite_or(value: float, default: float) -> float:
    return value if math.isfinite(value) else default


def cmd_arm_disarm(v: "Vehicle", req: CommandRequest, link: "Link") -> Decision:
    arm = req.p(1)
    force = _finite_or(req.p(2), 0.0) == FORCE_ARM_MAGIC
    if arm == 1.0:
        return v.commander.arm(force=force)
    if arm == 0.0:
        return v.commander.disarm(force=force)
    return v.bad_command(req, f"ARM_DISARM param1 {arm!r} is not 0 or 1")


def cmd_do_set_mode(v: "Vehicle", req: CommandRequest, link: "Link") -> Decision:
    base, main, sub = req.p(1), _finite_or(req.p(2), 0.0), _finite_or(req.p(3), 0.0)
    if not math.isfinite(base) or not int(base) & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
        return v.bad_command(req, "DO_SET_MODE needs MAV_MODE_FLAG_CUSTOM_MODE_ENABLED")
    main_i, sub_i = int(main), int(sub)
    return v.commander.set_mode(mode_from_codes(main_i, sub_i), describe_codes(main_i, sub_i))


def cmd_nav_takeoff(v: "Vehicle", req: CommandRequest, link: "Link") -> Decision:
    alt_amsl = req.p(7)
    if req.is_int:
        alt_amsl = req.p(7)  # COMMAND_INT z is a float altitude too
    rel = None
    if math.isfinite(alt_amsl):
        rel = alt_amsl - v.home_alt_amsl_m()
    return v.commander.takeoff(rel)


def cmd_nav_land(v: "Vehicle", req: CommandRequest, link: "Link") -> Decision:
    return v.commander.land()


def cmd_nav_loiter(v: "Vehicle", req: CommandRequest, link: "Link") -> Decision:
    return v.commander.set_mode(FlightMode.AUTO_LOITER)


def cmd_set_message_interval(v: "Vehicle", req: CommandRequest, link: "Link") -> Decision:
    msg_id, interval = req.p(1), req.p(2)
    if not (math.isfinite(msg_id) and math.isfinite(interval)):
        return v.bad_command(req, "SET_MESSAGE_INTERVAL needs a message id and an interval")
    if not v.streams_for(link).set_interval(int(msg_id), interval):
        return Decision(Verdict.DENIED, f"message {int(msg_id)} cannot be streamed")
    return Decision(Verdict.ACCEPTED)


def cmd_get_message_interval(v: "Vehicle", req: CommandRequest, link: "Link") -> Decision:
    msg_id = req.p(1)
    if not math.isfinite(msg_id):
        return v.bad_command(req, "GET_MESSAGE_INTERVAL needs a message id")
    interval = v.streams_for(link).interval_us(int(msg_id))
    value = 0 if interval is None else (interval if interval > 0 else -1)
    link.send(mavlink.MAVLink_message_interval_message(int(msg_id), int(value)))
    return Decision(Verdict.ACCEPTED)


def cmd_request_message(v: "Vehicle", req: CommandRequest, link: "Link") -> Decision:
    msg_id = req.p(1)
    if not math.isfinite(msg_id):
        return v.bad_command(req, "REQUEST_MESSAGE needs a message id")
    if not v.send_requested_message(int(msg_id), link, after_ack=True):
        return Decision(Verdict.DENIED, f"message {int(msg_id)} not available")
    return Decision(Verdict.ACCEPTED)


def cmd_request_autopilot_capabilities(v: "Vehicle", req: CommandRequest, link: "Link") -> Decision:
    v.send_requested_message(mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION, link, after_ack=True)
    return Decision(Verdict.ACCEPTED)


def cmd_preflight_storage(v: "Vehicle", req: CommandRequest, link: "Link") -> Decision:
    v.params.save()  # parameters are written after every change; this is only a flush
    return Decision(Verdict.ACCEPTED)


COMMAND_HANDLERS: dict[int, Handler] = {
    mavlink.MAV_CMD_COMPONENT_ARM_DISARM: cmd_arm_disarm,
    mavlink.MAV_CMD_DO_SET_MODE: cmd_do_set_mode,
    mavlink.MAV_CMD_NAV_TAKEOFF: cmd_nav_takeoff,
    mavlink.MAV_CMD_NAV_LAND: cmd_nav_land,
    mavlink.MAV_CMD_NAV_LOITER_UNLIM: cmd_nav_loiter,
    mavlink.MAV_CMD_SET_MESSAGE_INTERVAL: cmd_set_message_interval,
    mavlink.MAV_CMD_GET_MESSAGE_INTERVAL: cmd_get_message_interval,
    mavlink.MAV_CMD_REQUEST_MESSAGE: cmd_request_message,
    mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: cmd_request_autopilot_capabilities,
    mavlink.MAV_CMD_PREFLIGHT_STORAGE: cmd_preflight_storage,
}


def request_from_long(msg) -> CommandRequest:
    return CommandRequest(int(msg.command), (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5,
                                             msg.param6, msg.param7), msg.get_srcSystem(), msg.get_srcComponent())


def request_from_int(msg) -> CommandRequest:
    return CommandRequest(int(msg.command), (msg.param1, msg.param2, msg.param3, msg.param4, float(msg.x),
                                             float(msg.y), msg.z), msg.get_srcSystem(), msg.get_srcComponent(),
                          is_int=True)


def answer_command(v: "Vehicle", link: "Link", req: CommandRequest) -> Decision:
    """Run the handler for `req` and answer the sender with one COMMAND_ACK (the shared helper)."""
    handler = COMMAND_HANDLERS.get(req.command)
    if handler is None:
        decision = Decision(Verdict.UNSUPPORTED, f"command {req.command} not supported")
    else:
        try:
            decision = handler(v, req, link)
        except (ValueError, OverflowError, TypeError) as exc:  # e.g. int(inf) in a param
            v.faults.record(InputFault.BAD_COMMAND, f"command {req.command}: {exc}")
            decision = Decision(Verdict.DENIED, str(exc))
    link.send(mavlink.MAVLink_command_ack_message(
        req.command, MAV_RESULT[decision.verdict], 0, 0, req.source_system, req.source_component))
    v.flush_after_ack(link)
    return decision


__all__ = ["COMMAND_HANDLERS", "CommandRequest", "answer_command", "request_from_long", "request_from_int"]
