"""The parameter protocol: PARAM_REQUEST_LIST / PARAM_REQUEST_READ / PARAM_SET -> PARAM_VALUE.

Values go on the wire with PX4's encoding (INT32 bytewise in the float field). `answer_param_set`
is the one PARAM_SET -> PARAM_VALUE helper: an accepted value is broadcast on every GCS link, a
refused one is answered with the value in force plus a STATUSTEXT with the reason.
"""
from __future__ import annotations

from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import common as mavlink

from autopilot.mavlink.faults import InputFault
from autopilot.params.store import SetResult
from px4.wire import Severity, decode_param, encode_param

if TYPE_CHECKING:
    from autopilot.mavlink.context import HandlerContext
    from autopilot.mavlink.link import Link
    from autopilot.params.store import ParamStore


def _name(raw) -> str:
    if isinstance(raw, (bytes, bytearray)):
        raw = bytes(raw).split(b"\0", 1)[0].decode("ascii", "replace")
    return str(raw).split("\0", 1)[0].strip()


def param_value_message(params: "ParamStore", index: int) -> mavlink.MAVLink_param_value_message:
    spec = params.specs[index]
    wire = encode_param(params[spec.name], spec.type)
    return mavlink.MAVLink_param_value_message(spec.name.encode(), wire, int(spec.type), len(params.specs), index)


def handle_request_list(ctx: "HandlerContext", link: "Link", msg) -> None:
    ctx.gcs.queue_param_list(link)


def handle_request_read(ctx: "HandlerContext", link: "Link", msg) -> None:
    index = int(msg.param_index)
    specs = ctx.params.specs
    if index >= 0:
        if index >= len(specs):
            ctx.faults.record(InputFault.BAD_PARAM_REQUEST, f"param index {index} out of range")
            return
    else:
        name = _name(msg.param_id)
        try:
            index = ctx.params.index_of(name)
        except KeyError:
            ctx.faults.record(InputFault.BAD_PARAM_REQUEST)
            ctx.gcs.statustext(Severity.ERROR, f"Unknown parameter {name}")
            return
    link.send(param_value_message(ctx.params, index))


def handle_param_set(ctx: "HandlerContext", link: "Link", msg) -> None:
    answer_param_set(ctx, link, _name(msg.param_id), float(msg.param_value), int(msg.param_type))


def answer_param_set(ctx: "HandlerContext", link: "Link", name: str, wire_value: float, wire_type: int) -> None:
    from autopilot.params.table import BY_NAME

    spec = BY_NAME.get(name)
    value = decode_param(wire_value, wire_type, spec.type) if spec is not None else wire_value
    outcome = ctx.params.set(name, value)
    if outcome.result is SetResult.UNKNOWN_NAME:
        ctx.faults.record(InputFault.BAD_PARAM_REQUEST)
        ctx.gcs.statustext(Severity.ERROR, f"Param set refused: unknown {name}")
        return
    index = ctx.params.index_of(name)
    message = param_value_message(ctx.params, index)
    if outcome.ok:
        ctx.gcs.broadcast(message)
        if link not in ctx.gcs.links:
            link.send(message)
        return
    link.send(message)
    ctx.gcs.statustext(Severity.ERROR, f"Param {name} refused: {outcome.reason}")
