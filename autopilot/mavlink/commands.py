"""COMMAND_LONG / COMMAND_INT: one handler per MAV_CMD, one helper that answers with COMMAND_ACK.

Handlers are idempotent (clients retry every ~0.5 s with the same command): asking for the state
the vehicle is already in is ACCEPTED again. Unused parameters may be NaN. A handler sees only the
`HandlerContext` (`autopilot.mavlink.context`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable

from pymavlink.dialects.v20 import common as mavlink

from autopilot.commander.types import Decision, Verdict
from px4.failure import InvalidFailure, decode_failure
from px4.modes import FlightMode, describe_codes, mode_from_codes
from px4.wire import FORCE_ARM_MAGIC, Severity
from autopilot.mavlink.context import HandlerContext
from autopilot.mavlink.faults import InputFault

if TYPE_CHECKING:
    from autopilot.mavlink.link import Link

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
    frame: int | None = None  # COMMAND_INT's frame

    def position(self) -> tuple[float, float] | None:
        """Latitude and longitude [deg] from params 5 and 6 (COMMAND_INT: x, y in 1e-7 deg), or
        None when unset (NaN; INT32_MAX for COMMAND_INT, MAVLink's marker)."""
        x, y = self.p(5), self.p(6)
        if self.is_int:
            if x >= INT32_MAX or y >= INT32_MAX:
                return None
            x, y = x * 1e-7, y * 1e-7
        if not (math.isfinite(x) and math.isfinite(y)) or abs(x) > 90 or abs(y) > 180:
            return None
        return x, y

    def p(self, i: int) -> float:
        """Parameter i (1-based)."""
        return float(self.params[i - 1])


INT32_MAX = 2**31 - 1
RELATIVE_ALT_FRAMES = (mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT)

Handler = Callable[[HandlerContext, CommandRequest, "Link"], Decision]


def _finite_or(value: float, default: float) -> float:
    return value if math.isfinite(value) else default


def bad_command(ctx: HandlerContext, reason: str) -> Decision:
    """A command with unusable parameters: counted, told to the operator, DENIED."""
    ctx.faults.record(InputFault.BAD_COMMAND, reason[:43])
    ctx.gcs.statustext(Severity.ERROR, reason)
    return Decision(Verdict.DENIED, reason)


def cmd_arm_disarm(ctx: HandlerContext, req: CommandRequest, link: "Link") -> Decision:
    arm = req.p(1)
    force = _finite_or(req.p(2), 0.0) == FORCE_ARM_MAGIC
    if arm == 1.0:
        return ctx.commander.arm(force=force)
    if arm == 0.0:
        return ctx.commander.disarm(force=force)
    return bad_command(ctx, f"ARM_DISARM param1 {arm!r} is not 0 or 1")


def cmd_do_set_mode(ctx: HandlerContext, req: CommandRequest, link: "Link") -> Decision:
    base, main, sub = req.p(1), _finite_or(req.p(2), 0.0), _finite_or(req.p(3), 0.0)
    if not math.isfinite(base) or not int(base) & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
        return bad_command(ctx, "DO_SET_MODE needs MAV_MODE_FLAG_CUSTOM_MODE_ENABLED")
    main_i, sub_i = int(main), int(sub)
    return ctx.commander.set_mode(mode_from_codes(main_i, sub_i), describe_codes(main_i, sub_i))


def cmd_nav_takeoff(ctx: HandlerContext, req: CommandRequest, link: "Link") -> Decision:
    alt_amsl = req.p(7)  # AMSL [m]; COMMAND_INT carries it as its float z
    rel = None
    if math.isfinite(alt_amsl):
        rel = alt_amsl - ctx.home().alt_amsl_m
    return ctx.commander.takeoff(rel)


def cmd_nav_land(ctx: HandlerContext, req: CommandRequest, link: "Link") -> Decision:
    return ctx.commander.land()


def cmd_nav_loiter(ctx: HandlerContext, req: CommandRequest, link: "Link") -> Decision:
    return ctx.commander.set_mode(FlightMode.AUTO_LOITER)


def _target_ned(ctx: HandlerContext, req: CommandRequest) -> tuple[float, float, float]:
    """The point of a DO_REPOSITION / DO_SET_HOME in the local frame: latitude/longitude (params
    5, 6) and altitude (param 7: AMSL, or above home in a COMMAND_INT relative-altitude frame); an
    unset part keeps the vehicle's own."""
    origin, obs = ctx.home(), ctx.commander.observation
    here_up = obs.altitude_m
    n, e = obs.pos_ne_m
    latlon = req.position()
    if latlon is not None:
        n, e, _ = (float(v) for v in origin.to_ned(latlon[0], latlon[1], origin.alt_amsl_m))
    alt = req.p(7)
    up = here_up
    if math.isfinite(alt):
        home_up = -ctx.commander.navigator.home_ned_m[2]
        up = alt + home_up if req.frame in RELATIVE_ALT_FRAMES else alt - origin.alt_amsl_m
    return float(n), float(e), -min(up, float(ctx.params["LPV_ALT_MAX"]))


def cmd_do_reposition(ctx: HandlerContext, req: CommandRequest, link: "Link") -> Decision:
    """DO_REPOSITION (MAVSDK goto_location): param1 ground speed (< 0: default), param4 yaw [rad]
    (NaN: keep), the point from params 5-7 -> AUTO LOITER there."""
    speed = req.p(1) if math.isfinite(req.p(1)) and req.p(1) > 0 else None
    yaw = req.p(4) if math.isfinite(req.p(4)) else None
    return ctx.commander.reposition(_target_ned(ctx, req), speed, yaw)


def cmd_return_to_launch(ctx: HandlerContext, req: CommandRequest, link: "Link") -> Decision:
    return ctx.commander.set_mode(FlightMode.AUTO_RTL)


def cmd_do_set_home(ctx: HandlerContext, req: CommandRequest, link: "Link") -> Decision:
    """DO_SET_HOME: param1 1 = the vehicle's position, else the point of params 5-7 (AMSL)."""
    obs = ctx.commander.observation
    if req.p(1) == 1.0:
        if not obs.horizontal_ok:
            return bad_command(ctx, "DO_SET_HOME: no position estimate")
        home = (float(obs.pos_ne_m[0]), float(obs.pos_ne_m[1]), -float(obs.altitude_m))
    else:
        if req.position() is None or not math.isfinite(req.p(7)):
            return bad_command(ctx, "DO_SET_HOME needs latitude, longitude and altitude")
        home = _target_ned(ctx, CommandRequest(req.command, req.params, req.source_system, req.source_component,
                                                req.is_int, mavlink.MAV_FRAME_GLOBAL))
    ctx.commander.navigator.set_home(home)
    _send_after_ack(ctx, link, mavlink.MAVLINK_MSG_ID_HOME_POSITION)
    return Decision(Verdict.ACCEPTED)


def cmd_mission_start(ctx: HandlerContext, req: CommandRequest, link: "Link") -> Decision:
    """MISSION_START: param1 the first item (NaN or < 0: the current one); param2 is ignored."""
    first = req.p(1)
    return ctx.commander.start_mission(int(first) if math.isfinite(first) and first >= 0 else None)


def cmd_set_mission_current(ctx: HandlerContext, req: CommandRequest, link: "Link") -> Decision:
    seq = req.p(1)
    if not (math.isfinite(seq) and ctx.commander.navigator.set_mission_current(int(seq))):
        return Decision(Verdict.DENIED, f"no mission item {seq!r}")
    return Decision(Verdict.ACCEPTED)


def cmd_get_home_position(ctx: HandlerContext, req: CommandRequest, link: "Link") -> Decision:
    if not _send_after_ack(ctx, link, mavlink.MAVLINK_MSG_ID_HOME_POSITION):
        return Decision(Verdict.DENIED, "home not known yet")
    return Decision(Verdict.ACCEPTED)


def cmd_set_message_interval(ctx: HandlerContext, req: CommandRequest, link: "Link") -> Decision:
    msg_id, interval = req.p(1), req.p(2)
    if not (math.isfinite(msg_id) and math.isfinite(interval)):
        return bad_command(ctx, "SET_MESSAGE_INTERVAL needs a message id and an interval")
    if not ctx.gcs.streams_for(link).set_interval(int(msg_id), interval):
        return Decision(Verdict.DENIED, f"message {int(msg_id)} cannot be streamed")
    return Decision(Verdict.ACCEPTED)


def cmd_get_message_interval(ctx: HandlerContext, req: CommandRequest, link: "Link") -> Decision:
    msg_id = req.p(1)
    if not math.isfinite(msg_id):
        return bad_command(ctx, "GET_MESSAGE_INTERVAL needs a message id")
    interval = ctx.gcs.streams_for(link).interval_us(int(msg_id))
    value = 0 if interval is None else (interval if interval > 0 else -1)
    link.send(mavlink.MAVLink_message_interval_message(int(msg_id), int(value)))
    return Decision(Verdict.ACCEPTED)


def cmd_request_message(ctx: HandlerContext, req: CommandRequest, link: "Link") -> Decision:
    msg_id = req.p(1)
    if not math.isfinite(msg_id):
        return bad_command(ctx, "REQUEST_MESSAGE needs a message id")
    if not _send_after_ack(ctx, link, int(msg_id)):
        return Decision(Verdict.DENIED, f"message {int(msg_id)} not available")
    return Decision(Verdict.ACCEPTED)


def _send_after_ack(ctx: HandlerContext, link: "Link", msg_id: int) -> bool:
    msgs = ctx.gcs.requested_messages(msg_id)
    for m in msgs or ():
        ctx.gcs.send_after_ack(link, m)
    return bool(msgs)


def cmd_request_autopilot_capabilities(ctx: HandlerContext, req: CommandRequest, link: "Link") -> Decision:
    _send_after_ack(ctx, link, mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    return Decision(Verdict.ACCEPTED)


def cmd_preflight_storage(ctx: HandlerContext, req: CommandRequest, link: "Link") -> Decision:
    ctx.params.save()  # parameters are written after every change; this is only a flush
    return Decision(Verdict.ACCEPTED)


def cmd_inject_failure(ctx: HandlerContext, req: CommandRequest, link: "Link") -> Decision:
    """MAV_CMD_INJECT_FAILURE (PX4: only with SYS_FAILURE_EN = 1): checked against what the plant
    simulates, acknowledged, relayed to the plant (autopilot.failure_injection)."""
    if int(ctx.params["SYS_FAILURE_EN"]) != 1:
        reason = "Failure injection disabled (SYS_FAILURE_EN = 0)"
        ctx.gcs.statustext(Severity.WARNING, reason)
        return Decision(Verdict.DENIED, reason)
    try:
        request = decode_failure(req.p(1), req.p(2), req.p(3), req.p(4))
    except InvalidFailure as exc:
        ctx.gcs.statustext(Severity.WARNING, f"Failure injection: {exc}")
        return Decision(Verdict.UNSUPPORTED, str(exc))
    if not ctx.failures.plant_present:
        return Decision(Verdict.FAILED, "no plant to inject the failure into")
    ctx.failures.request(request, ctx.now_us())
    return Decision(Verdict.ACCEPTED)


COMMAND_HANDLERS: dict[int, Handler] = {
    mavlink.MAV_CMD_COMPONENT_ARM_DISARM: cmd_arm_disarm,
    mavlink.MAV_CMD_DO_SET_MODE: cmd_do_set_mode,
    mavlink.MAV_CMD_NAV_TAKEOFF: cmd_nav_takeoff,
    mavlink.MAV_CMD_NAV_LAND: cmd_nav_land,
    mavlink.MAV_CMD_NAV_LOITER_UNLIM: cmd_nav_loiter,
    mavlink.MAV_CMD_DO_REPOSITION: cmd_do_reposition,
    mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH: cmd_return_to_launch,
    mavlink.MAV_CMD_DO_SET_HOME: cmd_do_set_home,
    mavlink.MAV_CMD_MISSION_START: cmd_mission_start,
    mavlink.MAV_CMD_DO_SET_MISSION_CURRENT: cmd_set_mission_current,
    mavlink.MAV_CMD_GET_HOME_POSITION: cmd_get_home_position,
    mavlink.MAV_CMD_SET_MESSAGE_INTERVAL: cmd_set_message_interval,
    mavlink.MAV_CMD_GET_MESSAGE_INTERVAL: cmd_get_message_interval,
    mavlink.MAV_CMD_REQUEST_MESSAGE: cmd_request_message,
    mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: cmd_request_autopilot_capabilities,
    mavlink.MAV_CMD_PREFLIGHT_STORAGE: cmd_preflight_storage,
    mavlink.MAV_CMD_INJECT_FAILURE: cmd_inject_failure,
}


def request_from_long(msg) -> CommandRequest:
    return CommandRequest(int(msg.command), (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5,
                                             msg.param6, msg.param7), msg.get_srcSystem(), msg.get_srcComponent())


def request_from_int(msg) -> CommandRequest:
    return CommandRequest(int(msg.command), (msg.param1, msg.param2, msg.param3, msg.param4, float(msg.x),
                                             float(msg.y), msg.z), msg.get_srcSystem(), msg.get_srcComponent(),
                          is_int=True, frame=int(msg.frame))


def answer_command(ctx: HandlerContext, link: "Link", req: CommandRequest) -> Decision:
    """Run the handler for `req` and answer the sender with one COMMAND_ACK (the shared helper)."""
    handler = COMMAND_HANDLERS.get(req.command)
    if handler is None:
        decision = Decision(Verdict.UNSUPPORTED, f"command {req.command} not supported")
    else:
        try:
            decision = handler(ctx, req, link)
        except (ValueError, OverflowError, TypeError) as exc:  # e.g. int(inf) in a param
            ctx.faults.record(InputFault.BAD_COMMAND, f"command {req.command}: {exc}")
            decision = Decision(Verdict.DENIED, str(exc))
    link.send(mavlink.MAVLink_command_ack_message(
        req.command, MAV_RESULT[decision.verdict], 0, 0, req.source_system, req.source_component))
    ctx.gcs.flush_after_ack()
    return decision


__all__ = ["COMMAND_HANDLERS", "CommandRequest", "answer_command", "request_from_long", "request_from_int"]
