"""Offboard trajectory samples (LPV_OFB_TRAJ = 1): the reconstruction between samples, its edges,
and the intake's time stamps."""
import math

import numpy as np
import pytest

from autopilot.commander.commander import Commander
from autopilot.control.interface import AttitudeAltitudeSetpoint
from autopilot.control.limits import ReferenceLimits
from autopilot.control.reference import SetpointTarget
from autopilot.mavlink.faults import FaultCounter
from autopilot.offboard import OffboardIntake
from autopilot.offboard_trajectory import ChannelHistory, OffboardTrajectory
from autopilot.params.store import ParamStore
from quadrotor.frames import body_rates_from_euler_rates, quat_from_euler_zyx


def test_a_cubic_sampled_with_its_rate_is_reconstructed_exactly_with_its_derivatives():
    c = (0.3, -1.2, 0.7, 2.5)  # r(t) = c0 + c1 t + c2 t^2 + c3 t^3
    ch = ChannelHistory()
    for k in range(5):
        t = 0.02 * k
        ch.add(t, c[0] + c[1] * t + c[2] * t * t + c[3] * t ** 3, c[1] + 2 * c[2] * t + 3 * c[3] * t * t)
    for t in np.linspace(0.0, 0.0799, 37):
        r = ch.derivatives(float(t))
        exact = (c[0] + c[1] * t + c[2] * t * t + c[3] * t ** 3, c[1] + 2 * c[2] * t + 3 * c[3] * t * t,
                 2 * c[2] + 6 * c[3] * t, 6 * c[3], 0.0)
        assert r == pytest.approx(exact, abs=1e-9)


def test_a_sine_at_50_hz_gives_its_derivatives_to_high_accuracy():
    amp, w = math.pi / 4, 2 * math.pi / 5  # scenario 2's roll
    ch = ChannelHistory()
    for k in range(8):
        t = 0.02 * k
        ch.add(t, amp * math.sin(w * t), amp * w * math.cos(w * t))
    t = 0.091
    r = ch.derivatives(t)
    exact = [amp * w ** n * math.sin(w * t + n * math.pi / 2) for n in range(4)]
    assert r[0] == pytest.approx(exact[0], abs=1e-8)
    assert r[1] == pytest.approx(exact[1], abs=1e-6)
    assert r[2] == pytest.approx(exact[2], abs=2e-3)
    assert r[3] == pytest.approx(exact[3], abs=0.1)


def test_edges_hold_before_and_extrapolate_with_constant_acceleration_after():
    ch = ChannelHistory()
    assert ch.derivatives(0.0) is None
    for k in range(3):  # r = t^2 with its rate
        ch.add(0.02 * k, (0.02 * k) ** 2, 2 * 0.02 * k)
    assert ch.derivatives(-1.0) == (0.0, 0.0, 0.0, 0.0, 0.0)
    r = ch.derivatives(0.1)  # 60 ms past the newest sample: t^2 continues exactly
    assert r[:3] == pytest.approx((0.01, 0.2, 2.0), abs=1e-9) and r[3:] == (0.0, 0.0)


def test_samples_out_of_order_are_sorted_and_a_repeat_replaces():
    ch = ChannelHistory()
    for t in (0.0, 0.04, 0.02, 0.06):
        ch.add(t, t, 1.0)
    ch.add(0.04, 0.04, 1.0)
    assert len(ch) == 4 and ch.derivatives(0.03)[:2] == pytest.approx((0.03, 1.0))


def test_yaw_is_unwrapped_across_pi():
    ch = ChannelHistory(angle=True)
    rate = 1.0
    for k in range(4):  # crosses +pi between the 2nd and 3rd sample
        ch.add(0.02 * k, math.remainder(math.pi - 0.03 + rate * 0.02 * k, 2 * math.pi), rate)
    r = ch.derivatives(0.05)
    assert r[1] == pytest.approx(rate, abs=1e-9) and r[2] == pytest.approx(0.0, abs=1e-6)
    assert math.remainder(r[0] - (math.pi - 0.03 + 0.05), 2 * math.pi) == pytest.approx(0.0, abs=1e-9)
    assert -math.pi <= r[0] < math.pi


def intake(traj: bool):
    now = [10_000_000]
    params = ParamStore(None)
    params.set("LPV_OFB_TRAJ", 1 if traj else 0)
    intake = OffboardIntake(params, Commander(lambda: now[0], params), FaultCounter(), lambda: now[0])
    return intake, now


def test_intake_stamps_samples_with_their_vehicle_time_and_drops_an_old_trajectory():
    it, now = intake(True)
    for k in range(4):  # samples 20 ms apart, sent 100 ms ahead of their time
        t_ms = 10_100 + 20 * k
        phi = 0.01 * k
        rates = body_rates_from_euler_rates(phi, 0.0, 0.5, 0.0, 0.0)
        it.attitude_target(tuple(quat_from_euler_zyx(phi, 0.0, 0.0)), tuple(rates), 0.5, 0, t_ms)
        it.position_target(1, 1499, -(5.0 + 0.01 * k), -0.5, 0.0, t_ms)
    rows = it.trajectory.attitude_rows(10_130_000)
    assert rows[0][:2] == pytest.approx((0.015, 0.5), abs=1e-6)
    assert it.trajectory.altitude_row(10_130_000)[:2] == pytest.approx((5.015, 0.5), abs=1e-6)
    now[0] += 5_000_000  # 5 s later a new stream: the old samples are dropped
    it.attitude_target(tuple(quat_from_euler_zyx(0.2, 0.0, 0.0)), (0.0, 0.0, 0.0), 0.5, 0, 15_000)
    assert len(it.trajectory.attitude[0]) == 1
    it.attitude_target(tuple(quat_from_euler_zyx(0.3, 0.0, 0.0)), (0.0, 0.0, 0.0), 0.5, 0, 99_000)  # not plausible
    assert it.trajectory.attitude[0].derivatives(15.0)[0] == pytest.approx(0.3)  # stamped on arrival


def test_without_the_parameter_setpoints_are_held_as_px4_does():
    it, _ = intake(False)
    it.attitude_target(tuple(quat_from_euler_zyx(0.2, 0.0, 0.0)), (0.0, 0.0, 0.0), 0.5, 0, 10_000)
    assert len(it.trajectory.attitude[0]) == 0 and it.setpoint.phi_rad == pytest.approx(0.2)


def test_the_reference_generator_takes_the_derivatives_of_a_trajectory_setpoint():
    target = SetpointTarget(ReferenceLimits(), 0.004)
    att = ((0.1, 0.2, 0.3, 0.4, 0.5), (0.0, -0.1, 0.0, 0.0, 0.0), (3.2, 1.0, 0.0, 0.0, 0.0))
    t = target.update(AttitudeAltitudeSetpoint(phi_rad=9.0, altitude_m=3.0, attitude_reference=att,
                                               altitude_reference=(4.0, 0.5, 0.1, 0.0, 0.0)))
    assert t[0].tolist() == [4.0, 0.5, 0.1, 0.0, 0.0]
    assert t[1].tolist() == list(att[0]) and t[2].tolist() == list(att[1])
    assert t[3, 0] == pytest.approx(3.2 - 2 * math.pi) and t[3, 1] == 1.0  # yaw wrapped


def test_trajectory_rows_feed_the_controller_setpoint_only_in_offboard():
    from autopilot.commander.types import Guidance, GuidanceKind
    from autopilot.guidance import compose_setpoint

    traj = OffboardTrajectory()
    for k in range(3):
        traj.add_attitude(20_000 * k, 0.1, 0.0, 0.0, (0.0, 0.0, 0.0))
    from autopilot.mavlink.setpoints import OffboardSetpoint

    sp = compose_setpoint(Guidance(GuidanceKind.OFFBOARD), OffboardSetpoint(phi_rad=0.1), 30_000, 1_000_000, traj)
    assert sp.attitude_reference[0][0] == pytest.approx(0.1) and sp.altitude_reference is None
    hold = compose_setpoint(Guidance(GuidanceKind.HOLD, altitude_m=2.0), OffboardSetpoint(), 30_000, 1_000_000, traj)
    assert hold.attitude_reference is None and hold.altitude_m == 2.0
