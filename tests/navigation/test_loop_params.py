"""The horizontal loop's parameters and the navigator's approach limits are read once and again only
after a parameter changed (`autopilot.params.derived`)."""
import math

import pytest

from autopilot.guidance import HorizontalLoopParams
from autopilot.navigation.position_control import PositionController
from autopilot.navigation.types import PositionGains, PositionLimits
from autopilot.params.store import ParamStore


def test_a_store_is_read_again_only_after_a_parameter_changed():
    store = ParamStore(None)
    source = HorizontalLoopParams(store)
    gains, limits, dt = source.current()
    assert gains == PositionGains.from_params(store) and limits == PositionLimits.from_params(store)
    assert dt == 1.0 / store["LPV_RATE_HZ"]
    assert source.current()[0] is gains  # cached
    store.set("MIS_TAKEOFF_ALT", 3.0)  # not the loop's: built again, the same values
    assert source.current()[0] is not gains and source.current()[0] == gains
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


def test_the_navigator_keeps_its_approach_limits_until_a_parameter_changes():
    from autopilot.navigation.mission import MissionStore
    from autopilot.navigation.navigator import Navigator

    store = ParamStore(None)
    nav = Navigator(lambda: 0, store, MissionStore())
    first = nav._limits(None)
    assert first == nav._build_limits(store["MPC_XY_CRUISE"]) and nav._limits(None) is first
    assert nav._limits(2.0).speed_xy_m_s == 2.0 and nav._limits(None) is first
    store.set("MIS_TAKEOFF_ALT", 4.0)  # not a limit: built again, the same values
    assert nav._limits(None) is not first and nav._limits(None) == first
    store.set("MPC_ACC_HOR", 2.0)
    assert nav._limits(None).acc_xy_m_s2 == 2.0 and nav._limits(2.0).acc_xy_m_s2 == 2.0
    plain = ParamStore(None).as_dict()
    nav = Navigator(lambda: 0, plain, MissionStore())
    plain["MPC_XY_CRUISE"] = 1.5
    assert nav._limits(None).speed_xy_m_s == 1.5


def test_the_loop_reads_float64_estimates_as_float_of_each_element():
    """`HorizontalLoop.attitude` takes a float64 estimate's north/east through `tolist`, anything
    else through float() of each element: the same commands."""
    import numpy as np

    from autopilot.guidance import HorizontalLoop
    from autopilot.navigation.types import HorizontalTarget
    from quadrotor.state import VehicleState

    rng = np.random.default_rng(9)
    loops = [HorizontalLoop(PositionController(9.81), None, PositionGains(), PositionLimits(), 0.004) for _ in range(2)]
    for k in range(300):
        pos, vel = rng.normal(scale=5.0, size=3), rng.normal(size=3)
        if k % 3 == 1:
            pos, vel = pos.astype(np.float32), vel.astype(np.float32)
        q, w = np.array([1.0, 0.0, 0.0, 0.0]), np.zeros(3)
        loops[0].state = VehicleState(k, q, w, pos, vel)
        loops[1].state = VehicleState(k, q, w, [float(x) for x in pos], tuple(float(x) for x in vel))
        target = HorizontalTarget(tuple(float(x) for x in rng.normal(size=2)), (0.1, -0.2), (0.0, 0.3))
        got, want = (loop.attitude(target, 0.4, 0.1) for loop in loops)
        assert got == want and loops[0].command == loops[1].command, k
