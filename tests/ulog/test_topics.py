"""The topic registry: PX4's names, fields, types and struct layout; the fast packer against the
field-by-field reference."""
import math
import random
import struct

import pytest

from autopilot.ulog.format import C_TYPES, UlogEncodeError
from autopilot.ulog.registry import TOPICS, LogProfile, TopicId
from autopilot.ulog.topic import FieldKind, px4_wire_layout
from tests.ulog.px4_msg_fields import PX4_FIELDS, SUBSETS, parse


def _format(topic) -> str:
    return "".join(f"{c}[{n}] {f};" if n else f"{c} {f};" for c, n, f in topic.format_fields())


def test_every_topic_outside_the_lpv_prefix_is_a_px4_topic_with_px4_field_names_and_types():
    for topic in TOPICS:
        if topic.name.startswith("lpv_"):
            continue
        px4 = parse(PX4_FIELDS[topic.name])
        ours = {f.name: (f.ctype, f.count) for f in topic.fields}
        if topic.name in SUBSETS:
            assert set(ours) <= set(px4), topic.name
        else:
            assert set(ours) == set(px4), topic.name
        for name, typ in ours.items():
            assert px4[name] == typ, f"{topic.name}.{name}: {typ} != PX4 {px4[name]}"


def test_vehicle_attitude_format_is_the_one_px4_writes():
    assert _format(TOPICS[TopicId.VEHICLE_ATTITUDE]) == (
        "uint64_t timestamp;uint64_t timestamp_sample;float[4] q;float[4] delta_q_reset;"
        "uint8_t quat_reset_counter;uint8_t[7] _padding0;")


def test_wire_layout_sorts_by_element_size_and_pads_to_eight_bytes():
    for topic in TOPICS:
        sizes = [f.element_size for f in topic.wire if f.kind is not FieldKind.PADDING]
        assert sizes == sorted(sizes, reverse=True), topic.name
        assert sum(f.size for f in topic.wire) % 8 == 0, topic.name
        assert all(f.kind is not FieldKind.PADDING for f in topic.wire[:-1]), topic.name
        assert topic.wire[0].name == "timestamp" and topic.wire[0].ctype == "uint64_t"
        # the data leave the trailing padding out
        pad = topic.wire[-1].size if topic.wire[-1].kind is FieldKind.PADDING else 0
        assert topic.payload_size == sum(f.size for f in topic.wire) - pad
        # equal sizes keep the declaration order (a stable sort)
        declared = [f.name for f in topic.fields]
        for size in set(sizes):
            same = [f.name for f in topic.wire if f.element_size == size and f.kind is not FieldKind.PADDING]
            assert same == [n for n in declared if n in same]


def test_px4_wire_layout_of_a_struct_that_needs_no_padding():
    from autopilot.ulog.topic import live
    fields = (live("timestamp", "uint64_t"), live("a", "uint8_t", 4), live("b", "float"))
    assert [f.name for f in px4_wire_layout(fields)] == ["timestamp", "b", "a"]


def _random_values(topic, rng):
    out = []
    for f in topic.fields[1:]:
        if f.kind is not FieldKind.LIVE:
            continue
        code, size = C_TYPES[f.ctype]
        for _ in range(f.width):
            if code in "fd":
                out.append(rng.uniform(-1e3, 1e3))
            elif code == "?":
                out.append(rng.random() < 0.5)
            else:
                signed = code.islower()
                lo, hi = (-(1 << (8 * size - 1)), (1 << (8 * size - 1)) - 1) if signed else (0, (1 << 8 * size) - 1)
                out.append(rng.randint(lo, hi))
    return out


def test_fast_pack_equals_the_reference_for_random_samples_of_every_topic():
    rng = random.Random(7)
    box = ([100.0] * 4 + [0.25, -0.5, -0.5, -0.5], [500.0] * 4 + [1.0, 0.5, 0.5, 0.5])
    for topic in TOPICS:
        for _ in range(20):
            values = _random_values(topic, rng)
            t = rng.randint(0, 1 << 50)
            assert topic.pack(t, values, box) == topic.pack_reference(t, values, box), topic.name
        assert len(topic.pack(1, _random_values(topic, rng), box)) == topic.payload_size


def test_fixed_and_same_time_fields_take_their_values():
    topic = TOPICS[TopicId.VEHICLE_ATTITUDE]
    ts, ts_sample, *q_and_delta, counter = struct.unpack("<QQ8fB", topic.pack(123456, [1.0, 0.0, 0.0, 0.0]))
    assert ts == ts_sample == 123456 and q_and_delta == [1.0, 0, 0, 0, 0, 0, 0, 0] and counter == 0


@pytest.mark.parametrize("values", [[1.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0, 5.0], [1.0, "x", 0.0, 0.0]])
def test_samples_of_the_wrong_shape_or_type_are_refused(values):
    with pytest.raises(UlogEncodeError):
        TOPICS[TopicId.VEHICLE_ATTITUDE].pack(1, values)


def test_integers_out_of_range_and_floats_in_integer_fields_are_refused():
    status = TOPICS[TopicId.VEHICLE_STATUS]
    good = [0, 0, 2, 0, 0, 0, 1, 1, False, 1, 1, True]
    status.pack(1, good)
    for i, bad in ((2, 300), (9, -1), (2, 2.0)):
        vals = list(good)
        vals[i] = bad
        with pytest.raises(UlogEncodeError):
            status.pack(1, vals)


def test_profiles_choose_the_smallest_interval_of_their_groups():
    att_sp = TOPICS[TopicId.VEHICLE_ATTITUDE_SETPOINT]
    assert att_sp.interval_ms(LogProfile.DEFAULT) == 50
    assert att_sp.interval_ms(LogProfile.DEFAULT | LogProfile.HIGH_RATE) == 0
    assert att_sp.interval_ms(LogProfile.ESTIMATOR_REPLAY) is None
    assert TOPICS[TopicId.SENSOR_COMBINED].interval_ms(LogProfile.ESTIMATOR_REPLAY) == 0


def test_lpv_schedule_derives_the_dominant_vertices_from_rho():
    topic = TOPICS[TopicId.LPV_SCHEDULE]
    lower, upper = [100.0] * 4 + [0.25, -0.5, -0.5, -0.5], [500.0] * 4 + [1.0, 0.5, 0.5, 0.5]
    rho = [500.0, 100.0, 500.0, 100.0, 1.0, 0.5, -0.5, 0.5]  # exactly a vertex: bit j set where rho_j = upper_j
    vertex = sum(1 << j for j in range(8) if rho[j] == upper[j])
    raw = topic.pack(1, [*rho, False, 3.0], (lower, upper))
    fields = struct.unpack("<Q8ff4f4H?", raw)
    weights, indices = fields[10:14], fields[14:18]
    assert indices[0] == vertex == 0b10110101 and math.isclose(weights[0], 1.0) and weights[1:] == (0.0, 0.0, 0.0)
    unknown = struct.unpack("<Q8ff4f4H?", topic.pack(1, [*rho, False, 3.0], None))
    assert all(math.isnan(w) for w in unknown[10:14]) and unknown[14:18] == (0xFFFF,) * 4
