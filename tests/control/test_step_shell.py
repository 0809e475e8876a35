"""The control period's shell caches: the horizontal loop object reused between steps, the
offboard parameters read each step derived once per change (exactly the values read afresh)."""
from __future__ import annotations

from autopilot.guidance import HorizontalLoopParams
from autopilot.navigation.position_control import PositionController
from autopilot.offboard import OffboardIntake
from autopilot.params.store import ParamStore


def test_the_loop_object_is_reused_only_with_the_same_controller_and_parameters():
    store = ParamStore(None)
    source = HorizontalLoopParams(store)
    ctrl = PositionController(9.81)
    first = source.loop(ctrl, None)
    first.command = object()
    again = source.loop(ctrl, "state")
    assert again is first and again.state == "state" and again.command is None
    other = source.loop(PositionController(9.81), None)
    assert other is not first and other.controller is not ctrl
    before = source.loop(ctrl, None)
    store.set("MPC_XY_P", 1.1)
    after = source.loop(ctrl, None)
    assert after is not before and after.gains.xy_p_1_s == 1.1 and after.gains is source.current()[0]
    plain = HorizontalLoopParams(ParamStore(None).as_dict())  # a plain mapping: built every time
    assert plain.loop(ctrl, None) is not plain.loop(ctrl, None)


def test_offboard_trajectory_mode_and_timeout_follow_the_parameters():
    store = ParamStore(None)
    intake = OffboardIntake(store, None, None, lambda: 0)
    assert intake.trajectory_mode() is (int(store["LPV_OFB_TRAJ"]) == 1)
    assert intake.timeout_us() == int(store["COM_OF_LOSS_T"] * 1e6)
    for traj, loss_s in ((1, 0.7), (0, 1.3), (1, 0.25)):
        store.set("LPV_OFB_TRAJ", traj)
        store.set("COM_OF_LOSS_T", loss_s)
        assert intake.trajectory_mode() is (traj == 1) and intake.timeout_us() == int(loss_s * 1e6)
        assert intake.step_trajectory() is (intake.trajectory if traj == 1 else None)
    plain = {"LPV_OFB_TRAJ": 1.0, "COM_OF_LOSS_T": 0.5}
    intake = OffboardIntake(plain, None, None, lambda: 0)
    assert intake.trajectory_mode() and intake.timeout_us() == 500000
    plain["LPV_OFB_TRAJ"], plain["COM_OF_LOSS_T"] = 0.0, 2.0
    assert not intake.trajectory_mode() and intake.timeout_us() == 2000000


def test_the_flight_log_line_is_the_same_for_the_mode_and_its_name(tmp_path):
    import numpy as np

    from autopilot.control.interface import AttitudeAltitudeSetpoint, ControlOutput
    from autopilot.control_step import ControlStep
    from px4.modes import FlightMode
    from quadrotor.state import VehicleState

    class Stub:
        def reset(self, state, sp):
            pass

        def hold_integrators(self, hold):
            pass

        def step(self, state, sp):
            return ControlOutput(np.array([100.0, np.nan, 900.0, 400.0]), np.zeros(4), np.zeros(8), False)

    s = VehicleState(time_us=4000, q_ned_frd=np.array([1.0, 0.0, 0.0, 0.0]), omega_frd_rad_s=np.zeros(3),
                     pos_ned_m=np.array([0.0, 0.0, -2.0]), vel_ned_m_s=np.zeros(3))
    sp = AttitudeAltitudeSetpoint(0.1, -0.2, 0.3, 2.0, 0.0)
    lines = []
    for k, mode in enumerate((FlightMode.AUTO_LOITER, FlightMode.AUTO_LOITER.name)):
        path = tmp_path / f"log{k}.jsonl"
        step = ControlStep(800.0, path)
        step.controller = Stub()
        step.run(4000, s, True, lambda: sp, mode)
        step.close()
        lines.append(path.read_text())
        assert step.controls == [0.125, 0.0, 1.0, 0.5]
    assert lines[0] == lines[1] and '"mode": "AUTO_LOITER"' in lines[0]
