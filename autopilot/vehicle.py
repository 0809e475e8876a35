"""The vehicle: the shell that joins links, parameters, commander, estimator, gains and the
controller (PX4's module layer around pure cores).

It owns no loop: `autopilot.main` calls `poll_plant`, `poll_gcs`, `control_step` (real time)
and `service` from its scheduler. In lockstep the control step runs inside `poll_plant`, once
per HIL_SENSOR, answered by exactly one HIL_ACTUATOR_CONTROLS.
"""
from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from autopilot.clock import LockstepClock, RealtimeClock
from autopilot.commander.commander import Commander, Observation, Decision, Verdict
from px4.wire import Severity
from autopilot.control.interface import AttitudeAltitudeSetpoint
from quadrotor.state import VehicleState
from autopilot.control_step import (ControllerFactory, ControlStep, LoopMeter, compose_setpoint,  # noqa: F401
                                    default_controller_factory, reference_limits_from_params)
from autopilot.estimator import (ComplementaryEstimator, EstimatorKind, FullStateEstimator, GeodeticOrigin,
                                 SampleRejection, SensorSample, StateSample, check_quaternion)
from autopilot.gains import DesignKey, DesignManager, region_problem
from autopilot.mavlink import params_protocol, router, telemetry
from autopilot.mavlink.faults import FaultCounter, InputFault
from autopilot.mavlink.link import Link, LinkMode
from autopilot.mavlink.setpoints import (OffboardLimits, OffboardSetpoint, parse_attitude_target,
                                         parse_position_target)
from autopilot.mavlink.streams import STREAMABLE, StreamScheduler
from autopilot.params.store import ParamStore
from autopilot.params.table import ParamGroup, ParamSpec
from quadrotor.frames import euler_zyx_from_quat, quat_from_euler_zyx
from quadrotor.vehicle import VehicleParams

log = logging.getLogger(__name__)

# Default geodetic origin when the plant gives none (PX4 SITL's default home).
DEFAULT_ORIGIN = GeodeticOrigin(47.397742, 8.545594, 488.0)
HIL_LOCKSTEP_FLAG = getattr(mavlink, "HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP", 1)
PARAM_BUDGET_PER_TICK = 10
LOCKSTEP_RESEND_US = 200_000  # lockstep: no sensor for this long -> resend the last actuator message


@dataclass
class VehicleConfig:
    sysid: int = 1
    compid: int = 1
    lockstep: bool = True
    vehicle_params: VehicleParams = field(default_factory=VehicleParams)
    flight_log: Path | None = None


class Vehicle:
    def __init__(self, config: VehicleConfig, params: ParamStore, gcs_links: list[Link], plant_link: Link | None,
                 designs: DesignManager, controller_factory: ControllerFactory = default_controller_factory,
                 wall_us: Callable[[], int] = lambda: time.monotonic_ns() // 1000) -> None:
        self.config = config
        self.sysid, self.compid = config.sysid, config.compid
        self.params = params
        self._gcs_links = gcs_links
        self.plant_link = plant_link
        self.designs = designs
        self._controller_factory = controller_factory
        self._wall_us = wall_us
        timeout_us = int(params["LPV_PLANT_TO"] * 1e6)
        self.clock: LockstepClock | RealtimeClock = (LockstepClock(wall_us(), timeout_us) if config.lockstep
                                                    else RealtimeClock(wall_us()))
        self.commander = Commander(self.now_us, params)
        self.faults = FaultCounter()
        self.streams: dict[int, StreamScheduler] = {id(l): StreamScheduler(l.mode) for l in gcs_links}
        self.plant_streams = StreamScheduler(LinkMode.PLANT)
        self.param_queues: dict[Link, list[int]] = {}
        self._after_ack: list[tuple[Link, Any]] = []
        self.estimator = self._make_estimator()
        self.sensor: SensorSample | None = None
        self.last_plant_us: int | None = None
        self.loop = ControlStep(config.vehicle_params.omega_max_rad_s, config.flight_log)
        self.controller_error = ""
        self.offboard = OffboardSetpoint()
        self.meter = LoopMeter(1e6 / params["LPV_RATE_HZ"])
        self.overruns = 0
        self.sensor_steps = 0
        self._last_actuator_msg = None
        self._sensor_time_raw_us = 0
        self.plant_step_us: int | None = None  # lockstep: time step between HIL_SENSOR samples
        self._last_sensor_wall_us: int | None = None
        self._last_resend_wall_us = 0
        self.lockstep_resends = 0
        params.add_veto(self._veto)
        params.add_listener(self._on_param_change)

    # ---- the control-step core's results (autopilot.control_step) ------------------------------
    @property
    def controller(self):
        return self.loop.controller

    @controller.setter
    def controller(self, value) -> None:
        self.loop.controller = value

    @property
    def output(self):
        return self.loop.output

    @property
    def controls(self) -> np.ndarray:
        return self.loop.controls

    @property
    def setpoint(self) -> AttitudeAltitudeSetpoint:
        return self.loop.setpoint

    # ---- construction ---------------------------------------------------------------------
    def _make_estimator(self):
        if int(self.params["LPV_EST"]) == EstimatorKind.COMPLEMENTARY:
            return ComplementaryEstimator(self.params["LPV_CF_TAU"])
        return FullStateEstimator()

    def start(self) -> str | None:
        """Start-up: load or synthesise the gains for the active parameters (blocking) and build
        the controller. Returns an error text when the vehicle cannot fly yet (it still runs)."""
        err = self.designs.load_blocking(DesignKey.from_params(self.params))
        if err is None:
            self._rebuild_controller()
        else:
            self.statustext(Severity.ERROR, "Gains unavailable: " + err[:30])
        for w in self.params.load_warnings:
            self.statustext(Severity.WARNING, w[:50])
        return err or (self.controller_error or None)

    def _rebuild_controller(self) -> None:
        design = self.designs.active_design
        if design is None:
            self.controller, self.controller_error = None, "no verified design"
            return
        try:
            self.controller = self._controller_factory(int(self.params["LPV_SCHEME"]), design,
                                                       self.config.vehicle_params,
                                                       reference_limits_from_params(self.params),
                                                       float(self.params["LPV_RATE_HZ"]))
            self.controller_error = ""
        except Exception as exc:  # the controller package missing or refusing the design
            self.controller, self.controller_error = None, f"{type(exc).__name__}: {exc}"
            log.warning("controller unavailable: %s", self.controller_error)

    # ---- parameters --------------------------------------------------------------------------
    def _veto(self, spec: ParamSpec, value: float) -> str | None:
        if spec.group is not ParamGroup.RUNTIME and self.commander.armed:
            return "refused while armed"
        if spec.group is ParamGroup.DESIGN:
            problem = region_problem({**self.params.as_dict(), spec.name: value})
            if problem is not None:  # STATUSTEXT is short: name the cause, log the details
                log.info("refused %s=%g: %s", spec.name, value, problem)
                return "region lacks pole -100" if "prefilter pole" in problem else "invalid LMI region"
        return None

    def _on_param_change(self, spec: ParamSpec, value: float) -> None:
        if spec.name == "LPV_PLANT_TO" and isinstance(self.clock, LockstepClock):
            self.clock.plant_timeout_us = int(value * 1e6)
        if spec.group is ParamGroup.DESIGN:
            key = DesignKey.from_params(self.params)
            self.meter.period_us = 1e6 / self.params["LPV_RATE_HZ"]
            self.designs.forget_failures()
            if self.designs.verified_for(key):
                self._rebuild_controller()
            elif self.designs.request(key):
                self.statustext(Severity.INFO, "Gains: designing for new parameters")
        elif spec.group is ParamGroup.CONTROLLER:
            if spec.name in ("LPV_EST", "LPV_CF_TAU"):
                self.estimator = self._make_estimator()
            self._rebuild_controller()

    def gains_verified(self) -> bool:
        return self.designs.verified_for(DesignKey.from_params(self.params))

    # ---- links ---------------------------------------------------------------------------------
    def gcs_links(self) -> list[Link]:
        return self._gcs_links

    def streams_for(self, link: Link) -> StreamScheduler:
        return self.streams[id(link)]

    def now_us(self) -> int:
        return self.clock.now(self._wall_us())

    def statustext(self, severity: Severity, text: str) -> None:
        msg = telemetry.statustext(severity, text)
        for link in self._gcs_links:
            link.send(msg)

    def queue_param_list(self, link: Link) -> None:
        self.param_queues[link] = list(range(len(self.params.specs)))

    def bad_command(self, req, reason: str) -> Decision:
        self.faults.record(InputFault.BAD_COMMAND, reason[:43])
        self.statustext(Severity.ERROR, reason)
        return Decision(Verdict.DENIED, reason)

    def home_alt_amsl_m(self) -> float:
        return self.origin().alt_amsl_m

    def origin(self) -> GeodeticOrigin:
        est = self.estimator.horizontal if isinstance(self.estimator, ComplementaryEstimator) else self.estimator
        return est.origin or DEFAULT_ORIGIN

    def send_requested_message(self, msg_id: int, link: Link, after_ack: bool = False) -> bool:
        if msg_id == mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            msgs = [telemetry.autopilot_version(self.sysid)]
        elif msg_id == mavlink.MAVLINK_MSG_ID_PARAM_VALUE:
            return False
        else:
            name = next((n for n, i in STREAMABLE.items() if i == msg_id), None)
            if name is None:
                return False
            msgs = telemetry.BUILDERS[name](self.frame())
            if not msgs:
                return False
        for m in msgs:
            if after_ack:
                self._after_ack.append((link, m))
            else:
                link.send(m)
        return True

    def flush_after_ack(self, link: Link) -> None:
        pending, self._after_ack = self._after_ack, []
        for target, msg in pending:
            target.send(msg)
        self._flush_notices()

    def _flush_notices(self) -> None:
        for notice in self.commander.drain_notices():
            self.statustext(notice.severity, notice.text)
        for text in self.faults.drain_reports():
            self.statustext(Severity.WARNING, text)

    # ---- input ---------------------------------------------------------------------------------
    def poll_gcs(self, max_chunks: int = 32) -> None:
        for link in self._gcs_links:
            before = link.counters.bad_frames
            for msg in link.poll(max_chunks):
                router.route(self, link, msg, router.GCS_HANDLERS)
            self.faults.record(InputFault.BAD_FRAME, n=link.counters.bad_frames - before)
        self._flush_notices()

    def poll_plant(self, max_chunks: int = 64) -> int:
        """Read plant messages; in lockstep run one control step per HIL_SENSOR. Returns steps run."""
        link = self.plant_link
        if link is None:
            return 0
        steps = 0
        before = link.counters.bad_frames
        for msg in link.poll(max_chunks):
            mtype = msg.get_type()
            if mtype == "HIL_STATE_QUATERNION":
                self._on_hil_state(msg)
            elif mtype == "HIL_SENSOR":
                if self._on_hil_sensor(msg) and self.config.lockstep:
                    self.control_step()
                    steps += 1
            elif mtype.startswith("UNKNOWN_"):
                self.faults.record(InputFault.UNKNOWN_MESSAGE)
        self.faults.record(InputFault.BAD_FRAME, n=link.counters.bad_frames - before)
        return steps

    def _plant_time_us(self, time_usec: int) -> int:
        if isinstance(self.clock, LockstepClock):
            return self.clock.on_sensor(int(time_usec), self._wall_us())
        return self.now_us()

    def _on_hil_state(self, msg) -> None:
        t = self._plant_time_us(msg.time_usec)
        q_raw = np.array(msg.attitude_quaternion, dtype=float)
        _, why, normalised = check_quaternion(q_raw)
        sample = StateSample(t, q_raw, np.array([msg.rollspeed, msg.pitchspeed, msg.yawspeed], float),
                             msg.lat * 1e-7, msg.lon * 1e-7, msg.alt * 1e-3,
                             np.array([float(msg.vx) * 0.01, float(msg.vy) * 0.01, float(msg.vz) * 0.01]))
        rejection = self.estimator.on_state(sample)
        if rejection is not None:
            self.faults.record(InputFault.BAD_PLANT_SAMPLE, rejection.value)
            return
        if normalised:
            self.faults.record(InputFault.SANITISED_PLANT_SAMPLE)
        if isinstance(self.estimator, FullStateEstimator):
            self.last_plant_us = t

    def _on_hil_sensor(self, msg) -> bool:
        raw = int(msg.time_usec)
        if raw > self._sensor_time_raw_us:  # the plant's lockstep step (a restart goes backwards)
            self.plant_step_us = raw - self._sensor_time_raw_us
        self._sensor_time_raw_us = raw  # echoed in the lockstep answer
        t = self._plant_time_us(msg.time_usec)
        sample = SensorSample(t, np.array([msg.xacc, msg.yacc, msg.zacc], float),
                              np.array([msg.xgyro, msg.ygyro, msg.zgyro], float),
                              np.array([msg.xmag, msg.ymag, msg.zmag], float), float(msg.pressure_alt))
        rejection = self.estimator.on_sensor(sample)
        if rejection is not None:
            self.faults.record(InputFault.BAD_PLANT_SAMPLE, rejection.value)
            if self.config.lockstep:
                self._last_sensor_wall_us = self._wall_us()
                self._send_actuators(self._sensor_time_raw_us)  # lockstep: every HIL_SENSOR is answered, even a bad one
            return False
        self.sensor = sample
        self._last_sensor_wall_us = self._wall_us()
        if isinstance(self.estimator, ComplementaryEstimator):
            self.last_plant_us = t
        self.sensor_steps += 1
        return True

    def on_attitude_target(self, msg) -> None:
        res = parse_attitude_target(self.offboard, tuple(msg.q), (msg.body_roll_rate, msg.body_pitch_rate,
                                    msg.body_yaw_rate), float(msg.thrust), int(msg.type_mask), self._limits())
        self._take_offboard(res, int(msg.type_mask))

    def on_position_target(self, msg) -> None:
        res = parse_position_target(self.offboard, self.now_us(), int(msg.coordinate_frame), int(msg.type_mask),
                                    float(msg.z), float(msg.vz), float(msg.yaw), self._limits())
        self._take_offboard(res, None)

    def _take_offboard(self, res, attitude_mask: int | None) -> None:
        if res.setpoint is None:
            assert res.rejection is not None
            self.faults.record(InputFault.BAD_SETPOINT, res.rejection.value)
            return
        for fix in res.sanitised:
            self.faults.record(InputFault.SANITISED_SETPOINT, fix.value)
        self.offboard = res.setpoint
        if attitude_mask is not None:
            self._attitude_mask = attitude_mask
        self.commander.offboard_setpoint_received()

    def _limits(self) -> OffboardLimits:
        p = self.params
        return OffboardLimits(math.radians(p["LPV_TILT_MAX"]), math.radians(p["LPV_YAWR_MAX"]),
                              p["MPC_Z_VEL_MAX_UP"], p["MPC_Z_VEL_MAX_DN"], p["LPV_ALT_MAX"])

    # ---- the control step -------------------------------------------------------------------------
    def state(self) -> VehicleState | None:
        return self.estimator.state

    def plant_alive(self, now_us: int) -> bool:
        return self.last_plant_us is not None and now_us - self.last_plant_us <= int(self.params["LPV_PLANT_TO"] * 1e6)

    def estimator_valid(self, now_us: int) -> bool:
        if self.state() is None or not self.plant_alive(now_us):
            return False
        if isinstance(self.estimator, ComplementaryEstimator):
            return self.estimator.converged
        return True

    def observe(self, now_us: int) -> None:
        s = self.state()
        alt = climb = psi = 0.0
        if s is not None:
            alt, climb = -float(s.pos_ned_m[2]), -float(s.vel_ned_m_s[2])
            psi = euler_zyx_from_quat(s.q_ned_frd)[2]
        self.commander.observe(Observation(alt, climb, psi, self.plant_alive(now_us), self.estimator_valid(now_us),
                                           self.gains_verified(), self.controller is not None, self.plant_rate_ok()))

    def plant_rate_ok(self) -> bool:
        """Lockstep: one control step per HIL_SENSOR, so the plant's step must be the LPV period
        (else the controller integrates with the wrong dt). Unknown until two samples arrived."""
        if not self.config.lockstep or self.plant_step_us is None:
            return True
        return abs(self.plant_step_us - 1e6 / self.params["LPV_RATE_HZ"]) <= 1.0

    def control_step(self) -> None:
        """One control period: commander, setpoint, controller, HIL_ACTUATOR_CONTROLS."""
        now = self.now_us()
        self.observe(now)
        t0 = time.perf_counter_ns()
        offboard_timeout_us = int(self.params["COM_OF_LOSS_T"] * 1e6)
        self.loop.run(now, self.state(), self.commander.armed,
                      lambda: compose_setpoint(self.commander.guidance(), self.offboard, now, offboard_timeout_us),
                      self.commander.mode.name)
        self.meter.record(now, (time.perf_counter_ns() - t0) / 1000.0)
        self._send_actuators(self._sensor_time_raw_us if self.config.lockstep else now)

    def _send_actuators(self, time_us: int) -> None:
        if self.plant_link is None:
            return
        mode = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (mavlink.MAV_MODE_FLAG_SAFETY_ARMED if self.commander.armed else 0)
        controls = np.asarray(self.controls, float).tolist() + [0.0] * 12
        flags = HIL_LOCKSTEP_FLAG if self.config.lockstep else 0
        msg = mavlink.MAVLink_hil_actuator_controls_message(int(time_us), controls, mode, flags)
        self._last_actuator_msg = msg
        self.plant_link.send(msg)

    def _lockstep_keepalive(self) -> None:
        """A lost datagram would stall lockstep for ever: after LOCKSTEP_RESEND_US without a sensor
        message, send the last HIL_ACTUATOR_CONTROLS again (the plant answers with the next step)."""
        if not self.config.lockstep or self._last_actuator_msg is None or self._last_sensor_wall_us is None:
            return
        wall = self._wall_us()
        if (wall - self._last_sensor_wall_us > LOCKSTEP_RESEND_US
                and wall - self._last_resend_wall_us > LOCKSTEP_RESEND_US):
            self._last_resend_wall_us = wall
            self.lockstep_resends += 1
            self.plant_link.send(self._last_actuator_msg)

    # ---- housekeeping ------------------------------------------------------------------------------
    def frame(self) -> telemetry.TelemetryFrame:
        now = self.now_us()
        s = self.state()
        out = self.output if self.commander.armed else None
        o = self.offboard
        if self.commander.mode.name == "OFFBOARD":
            q_t = o.q_ned_frd
            rates = o.body_rate_ff_rad_s or (0.0, 0.0, 0.0)
            thrust = o.thrust
        else:
            sp = self.setpoint
            q_t = tuple(float(v) for v in quat_from_euler_zyx(sp.phi_rad, sp.theta_rad, sp.psi_rad))
            rates, thrust = (0.0, 0.0, 0.0), 0.5
        plant_ok = self.plant_alive(now)
        return telemetry.TelemetryFrame(
            time_us=now, unix_time_us=time.time_ns() // 1000, armed=self.commander.armed,
            mode=self.commander.mode, system_status=self.commander.system_status,
            landed_state=self.commander.landed_state, state=s, origin=self.origin() if s is not None else None,
            sensor=self.sensor, attitude_target_q=q_t, attitude_target_rates=tuple(rates),
            attitude_target_thrust=thrust, attitude_target_mask=getattr(self, "_attitude_mask", 0),
            rotor_cmd_norm=tuple(float(c) for c in self.controls),
            rotor_cmd_rad_s=tuple(float(c) * self.config.vehicle_params.omega_max_rad_s for c in self.controls),
            rho=tuple(float(r) for r in out.rho) if out is not None else (0.0,) * 8,
            rho_outside_box=bool(out.rho_outside_box) if out is not None else False,
            rho_outside_fraction=self.loop.rho_outside_steps / self.loop.armed_steps if self.loop.armed_steps else 0.0,
            x_ref=tuple(float(v) for v in out.x_ref) if out is not None else (0.0,) * 12,
            loop=self.meter.stats(self.overruns), bad_frames=self.faults.counts[InputFault.BAD_FRAME],
            rejected_inputs=self.faults.total - self.faults.counts[InputFault.BAD_FRAME],
            sensors_healthy=plant_ok, control_healthy=self.controller is not None and self.gains_verified())

    def service(self) -> None:
        """Streams, queued parameters, design jobs, notices; bounded work per call."""
        now = self.now_us()
        if not self.config.lockstep or not self.plant_alive(now):
            self.observe(now)  # commander timeouts also run without control steps
        done = self.designs.poll()
        if done is not None:
            key, swapped, text = done
            if swapped and key == DesignKey.from_params(self.params):
                self._rebuild_controller()
            self.statustext(Severity.INFO if swapped else Severity.ERROR, text[:50])
            if not self.gains_verified():  # the parameters moved on while the job ran
                self.designs.request(DesignKey.from_params(self.params))
        frame = None
        for link in self._gcs_links:
            due = self.streams[id(link)].due(now)
            if not due:
                continue
            if frame is None:
                frame = self.frame()
            for name in due:
                for msg in telemetry.BUILDERS[name](frame):
                    link.send(msg)
        if self.plant_link is not None and self.plant_streams.due(now):
            self.plant_link.send(telemetry.heartbeat(frame or self.frame())[0])
        params_protocol.flush_param_lists(self, PARAM_BUDGET_PER_TICK)
        self._lockstep_keepalive()
        self._flush_notices()

    def close(self) -> None:
        self.loop.close()
        self.designs.close()
        for link in self._gcs_links:
            link.close()
        if self.plant_link is not None:
            self.plant_link.close()
