"""Parameter table, PX4 encoding, validation and atomic persistence (no sockets)."""
import json
import math
import struct


from autopilot.params.store import ParamStore, SetResult
from autopilot.params.table import BY_NAME, PARAMS
from px4.wire import ParamType, decode_param, encode_param

REQUIRED = ["LPV_SCHEME", "LPV_RATE_HZ", "LPV_ALPHA", "LPV_DISK_R", "LPV_DISK_Q", "LPV_CONE_DEG", "LPV_BOX",
            "COM_OF_LOSS_T", "COM_OBL_ACT", "MIS_TAKEOFF_ALT", "MPC_Z_VEL_MAX_UP", "LPV_TILT_MAX"]


def test_table_has_required_parameters_with_valid_defaults():
    for name in REQUIRED:
        assert name in BY_NAME
    for p in PARAMS:
        assert len(p.name) <= 16 and p.description and p.accepts(p.default)


def test_int32_is_encoded_bytewise_and_decoded_back():
    wire = encode_param(250, ParamType.INT32)
    assert struct.pack("<f", wire) == struct.pack("<i", 250)
    assert wire != 250.0
    assert decode_param(wire, ParamType.INT32, ParamType.INT32) == 250
    # a client that sends an INT32 parameter as REAL32 gets the float value read as is
    assert decode_param(3.0, ParamType.REAL32, ParamType.INT32) == 3
    assert decode_param(1.25, ParamType.REAL32, ParamType.REAL32) == 1.25


def test_set_validates_range_type_and_name(tmp_path):
    store = ParamStore(tmp_path / "p.json")
    assert store.set("LPV_ALPHA", 3.0).result is SetResult.ACCEPTED
    assert store.set("LPV_ALPHA", 3.0).result is SetResult.UNCHANGED
    out = store.set("LPV_ALPHA", 1e6)
    assert out.result is SetResult.OUT_OF_RANGE and store["LPV_ALPHA"] == 3.0 and out.value == 3.0
    assert store.set("LPV_ALPHA", math.nan).result is SetResult.OUT_OF_RANGE
    assert store.set("LPV_SCHEME", 2.5).result is SetResult.OUT_OF_RANGE
    assert store.set("NO_SUCH_PARAM", 1.0).result is SetResult.UNKNOWN_NAME
    assert store.set("COM_OBL_ACT", 1).ok


def test_values_persist_atomically_and_reload(tmp_path):
    path = tmp_path / "sub" / "p.json"
    store = ParamStore(path)
    store.set("MIS_TAKEOFF_ALT", 4.0)
    store.set("LPV_SCHEME", 3)
    assert json.loads(path.read_text())["MIS_TAKEOFF_ALT"] == 4.0
    assert [p.name for p in path.parent.iterdir()] == ["p.json"]  # no temp file left behind
    again = ParamStore(path)
    assert again["MIS_TAKEOFF_ALT"] == 4.0 and again["LPV_SCHEME"] == 3


def test_bad_file_contents_fall_back_to_defaults(tmp_path):
    path = tmp_path / "p.json"
    path.write_text(json.dumps({"LPV_ALPHA": 1e9, "BOGUS": 1, "MIS_TAKEOFF_ALT": 3.0}))
    store = ParamStore(path)
    assert store["LPV_ALPHA"] == BY_NAME["LPV_ALPHA"].default
    assert store["MIS_TAKEOFF_ALT"] == 3.0
    assert len(store.load_warnings) == 2
    path.write_text("{not json")
    assert ParamStore(path)["MIS_TAKEOFF_ALT"] == BY_NAME["MIS_TAKEOFF_ALT"].default


def test_veto_refuses_and_listener_sees_accepted_changes(tmp_path):
    store = ParamStore(None)
    seen = []
    store.add_veto(lambda spec, v: "refused while armed" if spec.name == "LPV_ALPHA" else None)
    store.add_listener(lambda spec, v: seen.append((spec.name, v)))
    assert store.set("LPV_ALPHA", 3.0).result is SetResult.REFUSED
    assert store.set("MIS_TAKEOFF_ALT", 5.0).ok
    assert seen == [("MIS_TAKEOFF_ALT", 5.0)]


def test_docs_parameter_table_matches_the_table():
    from autopilot.params.doc import check_doc

    problems = check_doc()
    assert problems == [], "\n".join(problems) + "\nregenerate: python -m autopilot.params.doc --write"


def test_a_value_in_force_reaches_derived_values_even_when_the_file_cannot_be_written(tmp_path):
    import shutil

    import pytest

    from autopilot.params.derived import DerivedParams
    path = tmp_path / "gone" / "p.json"
    store = ParamStore(path)
    store.set("MIS_TAKEOFF_ALT", 4.0)
    derived = DerivedParams(store, lambda p: p["MIS_TAKEOFF_ALT"] * 2.0)
    assert derived() == 8.0
    shutil.rmtree(path.parent)
    path.parent.write_text("a file where the folder was")  # the next write fails
    with pytest.raises(OSError):
        store.set("MIS_TAKEOFF_ALT", 5.0)
    assert store["MIS_TAKEOFF_ALT"] == 5.0 and derived() == 10.0
