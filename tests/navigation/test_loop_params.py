"""The horizontal loop's parameters are read once and again only after one of them changed."""
import math

import pytest

from autopilot.guidance import HorizontalLoopParams
from autopilot.navigation.position_control import PositionController
from autopilot.navigation.types import PositionGains, PositionLimits
from autopilot.params.store import ParamStore


def test_a_store_is_read_again_only_after_a_loop_parameter_changed():
    store = ParamStore(None)
    source = HorizontalLoopParams(store)
    gains, limits, dt = source.current()
    assert gains == PositionGains.from_params(store) and limits == PositionLimits.from_params(store)
    assert dt == 1.0 / store["LPV_RATE_HZ"]
    assert source.current()[0] is gains  # cached
    store.set("MIS_TAKEOFF_ALT", 3.0)  # not the loop's
    assert source.current()[0] is gains
    store.set("MPC_XY_P", 1.1)
    assert source.current()[0].xy_p_1_s == pytest.approx(1.1)
    store.set("LPV_TILT_MAX", 20.0)
    assert source.current()[1].tilt_max_rad == pytest.approx(math.radians(min(20.0, store["MPC_TILTMAX_AIR"])))
    loop = source.loop(PositionController(9.81), None)
    assert loop.gains is source.current()[0] and loop.dt_s == dt and loop.command is None


def test_a_plain_mapping_is_read_every_time_and_a_refused_value_raises_every_time():
    params = ParamStore(None).as_dict()
    source = HorizontalLoopParams(params)
    first = source.current()
    params["MPC_XY_VEL_P_ACC"] = 3.0
    assert source.current()[0].vel_p_1_s == 3.0 and first[0].vel_p_1_s != 3.0
    params["MPC_XY_P"] = 0.0
    for _ in range(2):
        with pytest.raises(ValueError):
            source.current()
