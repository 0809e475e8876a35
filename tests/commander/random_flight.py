"""Random commander sessions: what the vehicle tells the commander (observations at 100 Hz with
lift-offs, landings, attitude and estimator failures, a dying battery, a failed motor or IMU, lost
position, a geofence breach, lost plant data, silent ground stations), the operator's requests
(arm, take off, land, modes, offboard setpoints) and parameter changes, all at random but
reproducible by seed; and the commander's trace through one (every decision, notice and state).

`play(events, commander, clock, set_param)` drives any commander with the same interface, so the
trace of one implementation (or of one parameter mapping) can be compared with another's."""
from __future__ import annotations

import math
import random
from typing import Callable, Iterator

from autopilot.battery import ChargeState
from autopilot.commander.types import Observation
from px4.modes import FlightMode
from quadrotor.frames import GeodeticOrigin

STEP_US = 10_000
ORIGIN = GeodeticOrigin(47.397742, 8.545594, 488.0)
# parameters the commander's monitors derive values from, with values to switch between
PARAM_CHOICES = {
    "FD_FAIL_R": [20.0, 45.0, 60.0], "FD_FAIL_P": [20.0, 45.0, 60.0], "FD_FAIL_R_TTRI": [0.02, 0.3],
    "FD_FAIL_P_TTRI": [0.02, 0.3], "COM_EKF_FAIL_T": [0.1, 0.5, 2.0], "LNDMC_ALT_MAX": [0.3, 1.0],
    "LNDMC_LOW_T_THR": [0.1, 0.3], "LNDMC_Z_VEL_MAX": [0.25, 0.5], "LNDMC_TRIG_TIME": [0.3, 1.0],
    "COM_DL_LOSS_T": [5.0, 8.0], "NAV_DLL_ACT": [0, 1, 2, 3, 5, 6], "COM_LOW_BAT_ACT": [0, 2, 3],
    "COM_BAT_ACT_T": [0.0, 1.0], "GF_MAX_HOR_DIST": [0.0, 20.0], "GF_MAX_VER_DIST": [0.0, 8.0],
    "GF_ACTION": [0, 1, 2, 3, 4, 5], "COM_ACT_FAIL_ACT": [0, 1, 2, 3, 4], "COM_DISARM_LAND": [0.5, 2.0],
    "COM_DISARM_PRFLT": [0.0, 3.0], "COM_OF_LOSS_T": [0.5, 1.0], "COM_OBL_ACT": [0, 1],
}
MODES = [FlightMode.ALTCTL, FlightMode.POSCTL, FlightMode.AUTO_LOITER, FlightMode.AUTO_LAND, FlightMode.AUTO_RTL,
         FlightMode.OFFBOARD, FlightMode.AUTO_TAKEOFF]


def events(seed: int, seconds: float = 60.0) -> Iterator[tuple]:
    """("advance", µs), ("observe", Observation fields), ("heartbeat",), ("setpoint", needs_position),
    ("arm", force), ("disarm", force), ("takeoff",), ("land",), ("mode", FlightMode), ("param", name, value)."""
    rng = random.Random(seed)
    alt, climb, target_climb = 0.0, 0.0, 0.0
    north, east = 0.0, 0.0
    until: dict[str, int] = {}  # condition -> step it lasts to
    battery = ChargeState.OK
    failed_motor: int | None = None
    imu_fault: str | None = None
    heartbeats = rng.random() < 0.7
    for k in range(int(seconds * 1e6 / STEP_US)):
        yield ("advance", STEP_US)
        if rng.random() < 0.004:  # a condition starts, for a while
            what = rng.choice(["tilt", "estimator", "plant", "position", "silence", "low_thrust", "far"])
            until[what] = k + rng.randrange(2, 1200 if what == "silence" else 400)
        if rng.random() < 0.002 and battery < ChargeState.EMERGENCY:
            battery = ChargeState(battery + 1)
        if rng.random() < 0.0007:
            failed_motor = rng.randrange(1, 5)
        if rng.random() < 0.0005:
            imu_fault = rng.choice(["gyro stuck", "accel off", "gyro garbage"])
        if rng.random() < 0.002:  # a new pack, a repaired vehicle
            battery, failed_motor, imu_fault = ChargeState.OK, None, None
        on = {w for w, end in until.items() if k <= end}
        if rng.random() < 0.01:  # climb, hold, descend
            target_climb = rng.choice([0.0, 0.0, -0.8, 1.0])
        climb = target_climb + rng.gauss(0.0, 0.03)
        alt = max(0.0, alt + climb * STEP_US * 1e-6)
        if alt == 0.0:  # on the ground
            climb = rng.gauss(0.0, 0.03)
        if "far" in on:
            north, east = north + 0.3, east + 0.1
        else:
            north, east = north * 0.99, east * 0.99
        tilt = math.radians(70.0) if "tilt" in on else rng.gauss(0.0, 0.05)
        yield ("observe", dict(
            altitude_m=alt, climb_rate_m_s=climb, psi_rad=rng.uniform(-0.1, 0.1), plant_alive="plant" not in on,
            estimator_valid=True, gains_verified=True, controller_ready=True, plant_rate_ok=True,
            estimator_failing="estimator" in on, roll_rad=tilt if rng.random() < 0.5 else 0.0,
            pitch_rad=tilt if rng.random() < 0.5 else 0.0, pos_ne_m=(north, east), vel_ne_m_s=(0.0, 0.0),
            horizontal_ok="position" not in on, origin=ORIGIN, battery=battery, failed_motor=failed_motor,
            motor_loss=0.6 if failed_motor else 0.0, imu_fault=imu_fault,
            thrust_of_hover=0.05 if "low_thrust" in on else 1.0))
        if heartbeats and "silence" not in on and k % 100 == 0:
            yield ("heartbeat",)
        if rng.random() < 0.05:
            yield ("setpoint", rng.random() < 0.5)
        u = rng.random()
        if u < 0.004:
            yield ("arm", rng.random() < 0.2)
        elif u < 0.005:
            yield ("disarm", rng.random() < 0.3)
        elif u < 0.007:
            yield ("takeoff",)
        elif u < 0.008:
            yield ("land",)
        elif u < 0.010:
            yield ("mode", rng.choice(MODES))
        elif u < 0.013:
            name = rng.choice(sorted(PARAM_CHOICES))
            yield ("param", name, float(rng.choice(PARAM_CHOICES[name])))


def play(evs, commander, clock, set_param: Callable[[str, float], None], observation=Observation) -> list[tuple]:
    """The commander's trace: after every event its state and what it said and decided."""
    trace = []
    for e in evs:
        kind = e[0]
        result = None
        if kind == "advance":
            clock.t_us += e[1]
            continue
        if kind == "observe":
            commander.observe(observation(**e[1]))
        elif kind == "heartbeat":
            commander.gcs_heartbeat()
        elif kind == "setpoint":
            commander.offboard_setpoint_received(e[1])
        elif kind == "arm":
            result = commander.arm(force=e[1])
        elif kind == "disarm":
            result = commander.disarm(force=e[1])
        elif kind == "takeoff":
            result = commander.takeoff(None)
        elif kind == "land":
            result = commander.land()
        elif kind == "mode":
            result = commander.set_mode(e[1])
        elif kind == "param":
            set_param(e[1], e[2])
        decision = None if result is None else (result.verdict.name, result.reason)
        trace.append((clock.t_us, kind, decision, commander.armed, commander.mode.name, commander.in_air,
                      sorted(f.name for f in commander.failsafes), commander.landed_state.name,
                      [(n.severity, n.text) for n in commander.drain_notices()]))
    return trace


class Clock:
    def __init__(self) -> None:
        self.t_us = 0

    def __call__(self) -> int:
        return self.t_us
