"""PARAM_REQUEST_LIST / READ / SET -> PARAM_VALUE with PX4's encoding, on a real parameter store."""
from pymavlink.dialects.v20 import common as mavlink

from autopilot.mavlink import router
from autopilot.mavlink.faults import InputFault
from px4.wire import ParamType, Severity, decode_param, encode_param
from tests.mavlink.fakes import Env, wire


def values(link):
    return [m for m in link.sent if m.get_type() == "PARAM_VALUE"]


def test_request_list_is_queued_for_the_asking_link():
    env = Env()
    router.route(env.ctx, env.links[1], wire(mavlink.MAVLink_param_request_list_message(1, 1)))
    assert env.gcs.queued_param_lists == [env.links[1]]


def test_request_read_by_name_and_index_and_unknown_names():
    env = Env()
    link = env.links[0]
    router.route(env.ctx, link, wire(mavlink.MAVLink_param_request_read_message(1, 1, b"LPV_RATE_HZ", -1)))
    (v,) = values(link)
    index = env.params.index_of("LPV_RATE_HZ")
    assert (v.param_id, v.param_index, v.param_count, v.param_type) == ("LPV_RATE_HZ", index, len(env.params.specs),
                                                                        ParamType.INT32)
    assert decode_param(v.param_value, v.param_type) == 250  # bytewise, not 250.0
    router.route(env.ctx, link, wire(mavlink.MAVLink_param_request_read_message(1, 1, b"", index)))
    assert values(link)[-1].param_id == "LPV_RATE_HZ"
    router.route(env.ctx, link, wire(mavlink.MAVLink_param_request_read_message(1, 1, b"NO_SUCH", -1)))
    assert env.gcs.statustexts[-1] == (Severity.ERROR, "Unknown parameter NO_SUCH")
    router.route(env.ctx, link, wire(mavlink.MAVLink_param_request_read_message(1, 1, b"", 10_000)))
    assert env.faults.counts[InputFault.BAD_PARAM_REQUEST] == 2 and len(values(link)) == 2


def test_accepted_set_is_broadcast_and_refused_set_answers_the_value_in_force():
    env = Env()
    asker = env.links[1]
    router.route(env.ctx, asker, wire(mavlink.MAVLink_param_set_message(
        1, 1, b"MIS_TAKEOFF_ALT", 6.5, ParamType.REAL32)))
    assert env.params["MIS_TAKEOFF_ALT"] == 6.5
    assert [len(values(link)) for link in env.links] == [1, 1]  # every GCS link hears it
    router.route(env.ctx, asker, wire(mavlink.MAVLink_param_set_message(
        1, 1, b"MIS_TAKEOFF_ALT", 1e6, ParamType.REAL32)))
    assert env.params["MIS_TAKEOFF_ALT"] == 6.5
    assert [len(values(link)) for link in env.links] == [1, 2] and values(asker)[-1].param_value == 6.5
    assert env.gcs.statustexts[-1][1].startswith("Param MIS_TAKEOFF_ALT refused: ")
    router.route(env.ctx, asker, wire(mavlink.MAVLink_param_set_message(
        1, 1, b"LPV_SCHEME", encode_param(2, ParamType.INT32), ParamType.INT32)))
    assert env.params["LPV_SCHEME"] == 2  # INT32 decoded bytewise
    router.route(env.ctx, asker, wire(mavlink.MAVLink_param_set_message(1, 1, b"NOPE", 1.0, ParamType.REAL32)))
    assert env.gcs.statustexts[-1] == (Severity.ERROR, "Param set refused: unknown NOPE")


def test_design_parameters_are_refused_while_armed_through_the_store_veto():
    env = Env()
    env.params.add_veto(lambda spec, value: "refused while armed" if spec.name == "LPV_SCHEME" else None)
    router.route(env.ctx, env.links[0], wire(mavlink.MAVLink_param_set_message(
        1, 1, b"LPV_SCHEME", encode_param(3, ParamType.INT32), ParamType.INT32)))
    assert env.params["LPV_SCHEME"] == 1
    assert env.gcs.statustexts[-1] == (Severity.ERROR, "Param LPV_SCHEME refused: refused while armed")
