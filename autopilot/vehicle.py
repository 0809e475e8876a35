"""The vehicle shell: the composition of the autopilot's pieces (PX4's module layer around pure
cores) and the order in which they run.

    plant link (HIL in/out) -> estimator -> commander + guidance -> control step -> plant link
    GCS links -> router -> handlers (HandlerContext) -> commander / parameters / offboard intake
    service tick: designs, streams, parameter lists, lockstep keep-alive, notices

It owns no loop: the process (`autopilot.main`, `autopilot.timing.runner`) calls `poll_plant`,
`poll_gcs`, `control_step` (real time) and `service`. In lockstep the control step runs inside
`poll_plant`, once per HIL_SENSOR, answered by exactly one HIL_ACTUATOR_CONTROLS.
(About 350 lines: the composition of every service and the observation the commander gets, which
reads from all of them; the work itself lives in the modules it composes.)
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from autopilot.battery import BatteryMonitor
from autopilot.clock import LockstepClock, RealtimeClock, VehicleClock
from autopilot.commander.commander import COMMANDER_INTERVAL_US, Commander
from autopilot.commander.types import observation_from_fields
from autopilot.control_step import ControlStep
from autopilot.failure_injection import FailureRelay
from autopilot.estimation.interface import EstimatorHealth
from autopilot.flight_config import ControllerFactory, FlightConfiguration, default_controller_factory
from autopilot.flight_log import FlightLog
from autopilot.gains import DesignManager
from autopilot.gcs_services import GcsServices
from autopilot.guidance import HorizontalLoopParams, compose_setpoint
from autopilot.mavlink import router, telemetry
from autopilot.mavlink.context import HandlerContext
from autopilot.mavlink.faults import FaultCounter, InputFault
from autopilot.mavlink.link import Link, LinkMode
from autopilot.mavlink.signing import SigningControl
from autopilot.mavlink.signing_store import SigningStore
from autopilot.mavlink.mission_protocol import MissionService
from autopilot.mavlink.streams import StreamScheduler
from autopilot.navigation.mission import MissionStore
from autopilot.navigation.position_control import PositionController
from autopilot.offboard import OffboardIntake
from autopilot.params.derived import DerivedParams
from autopilot.params.store import ParamStore
from autopilot.plant_link import PlantLink
from autopilot.rotor_watch import RotorWatch
from autopilot.timing.meter import LoopMeter
from autopilot.timing.passes import PassSchedule
from px4.wire import Severity
from quadrotor.frames import GeodeticOrigin, euler_zyx_from_quat_wxyz, quat_from_euler_zyx
from quadrotor.state import VehicleState
from quadrotor.airframe import VehicleParams

# The service tick's housekeeping (design jobs, failure-injection and mission-protocol timeouts,
# the signing store's writes) waits for events of tens of milliseconds or more: it runs in passes
# 10 ms apart, as the commander does (docs/architecture.md, "Rates").
HOUSEKEEPING_INTERVAL_US = 10_000

# the messages a commander pass runs before (`Vehicle.poll_gcs`): the requests it judges on its observation
_COMMANDER_REQUESTS = frozenset({"COMMAND_LONG", "COMMAND_INT", "SET_MODE"})

# Default geodetic origin when the plant gives none (PX4 SITL's default home).
DEFAULT_ORIGIN = GeodeticOrigin(47.397742, 8.545594, 488.0)


def _observe_params(params) -> tuple[int, float]:
    """What the observation derives from parameters: (the plant data timeout LPV_PLANT_TO [µs],
    the LPV period [µs], which a lockstep plant's step must equal)."""
    return int(params["LPV_PLANT_TO"] * 1e6), 1e6 / params["LPV_RATE_HZ"]


@dataclass
class VehicleConfig:
    sysid: int = 1
    compid: int = 1
    lockstep: bool = True
    vehicle_params: VehicleParams = field(default_factory=VehicleParams)
    flight_log: Path | None = None  # one JSON line per armed control step (tests, replays)
    log_dir: Path | None = None  # ULog flight logs (docs/logs.md); None: no logging


class Vehicle:
    """The autopilot (module docstring).

    Parameters
    ----------
    config : identity, lockstep or real time, the controller's vehicle model, flight log
    params : the parameter store
    gcs_links : links to ground stations and offboard clients
    plant_link : the link to the plant (None: no plant)
    designs : the gain-design manager
    meter : the loop meter the process's scheduler reads and publishes into (default: a plain one)
    controller_factory : how the controller is built (tests inject their own)
    wall_us : the wall clock [µs] (monotonic; tests inject their own)
    signing : MAVLink 2 signing of the GCS links (default: off until a SETUP_SIGNING, not persisted)
    """

    def __init__(self, config: VehicleConfig, params: ParamStore, gcs_links: list[Link], plant_link: Link | None,
                 designs: DesignManager, meter: LoopMeter | None = None,
                 controller_factory: ControllerFactory = default_controller_factory,
                 wall_us: Callable[[], int] = lambda: time.monotonic_ns() // 1000,
                 signing: SigningControl | None = None) -> None:
        self.config = config
        self.params = params
        self._wall_us = wall_us
        timeout_us = int(params["LPV_PLANT_TO"] * 1e6)
        self.clock: VehicleClock = LockstepClock(wall_us(), timeout_us) if config.lockstep else RealtimeClock(wall_us())
        self.missions = MissionStore()
        self.commander = Commander(self.now_us, params, missions=self.missions)
        self._commander_pass = PassSchedule(COMMANDER_INTERVAL_US)  # PX4's rate (docs/architecture.md, "Rates")
        self._housekeeping_pass = PassSchedule(HOUSEKEEPING_INTERVAL_US)
        self.position = PositionController(config.vehicle_params.gravity_m_s2)
        self._loop_params = HorizontalLoopParams(params)
        self.faults = FaultCounter()
        self.meter = meter if meter is not None else LoopMeter(1e6 / params["LPV_RATE_HZ"])
        self.flight = FlightConfiguration(params, config.vehicle_params, designs, lambda: self.commander.armed,
                                          controller_factory)
        self.control = ControlStep(config.vehicle_params.omega_max_rad_s, config.flight_log)
        self.offboard = OffboardIntake(params, self.commander, self.faults, self.now_us, self.state,
                                       lambda: self.flight.estimator.origin,
                                       lambda: -self.commander.navigator.home_ned_m[2])
        self.gcs = GcsServices(gcs_links, params, config.sysid, self.telemetry_frame)
        self.plant = (PlantLink(plant_link, config.lockstep, self.clock, wall_us, self.flight.estimator, self.faults)
                      if plant_link is not None else None)
        self._plant_heartbeat = StreamScheduler(LinkMode.PLANT)
        self._step_time_us = 0
        self._compute_us = 0.0
        self._step_armed, self._step_mode = False, None
        self._health = EstimatorHealth()
        self._health_inputs: int | None = None  # plant samples seen when `_health` was computed
        # what the observation derives from parameters: (plant timeout [µs], LPV period [µs])
        self._observe_params = DerivedParams(params, _observe_params)
        self.log = FlightLog(config.log_dir, params, config.sysid, config.compid,
                             config.vehicle_params.omega_max_rad_s, self.gcs.statustext, threaded=not config.lockstep)
        self.gcs.on_statustext(self.log.on_statustext)
        self.offboard.on_position_target(self.log.on_position_target)
        params.add_listener(self.log.on_param_change)
        self.signing = signing if signing is not None else SigningControl(SigningStore(None))
        self.signing.attach(gcs_links, self.faults)  # the plant link stays unsigned
        self.battery = BatteryMonitor(params)
        self.rotors = RotorWatch(config.vehicle_params)  # the rotor monitor and the allocation
        self._controls_flown = [0.0] * 4  # the rotor commands sent before the last answer
        self._rotor_imu_steps = 0  # the plant link's sensor_steps the rotor monitor has seen
        self.failures = FailureRelay(self.plant.send if self.plant is not None else None, self.gcs.statustext)
        if self.plant is not None:
            self.plant.on_battery = lambda reading: self.battery.on_reading(reading, self.commander.armed)
            self.plant.on_command_ack = self.failures.on_plant_ack
        self.mission_service = MissionService(self.missions, self.commander, params, self.faults, self.gcs.statustext,
                                              self.gcs.broadcast, wall_us)
        self.handler_context = HandlerContext(config.sysid, config.compid, self.now_us, self.commander, params,
                                              self.faults, self.gcs, self.offboard, self.origin, self.log.downloads,
                                              self.signing, self.failures, self.mission_service)
        self.gcs.add_notice_source(self._commander_notices, self._commander_notices_pending)
        self.gcs.add_notice_source(lambda: ((Severity.WARNING, t) for t in self.faults.drain_reports()),
                                   self.faults.has_reports)
        self.gcs.add_notice_source(self.flight.drain_notices, self.flight.has_notices)
        self.flight.on_controller(self._set_controller)
        if self.plant is not None:
            self.flight.on_estimator(self.plant.set_estimator)
        self.flight.on_estimator(self._forget_health)
        self.flight.on_design_parameters(lambda: self.meter.set_period_us(1e6 / params["LPV_RATE_HZ"]))
        params.add_listener(self._on_runtime_param)

    def start(self) -> str | None:
        """Load or synthesise the gains (blocking) and build the controller. Returns an error text
        when the vehicle cannot fly yet (it still runs and says why)."""
        err = self.flight.start()
        self.gcs.flush_notices()
        self.log.boot(self.now_us())
        return err

    # ---- what the pieces share ------------------------------------------------------------------
    def now_us(self) -> int:
        return self.clock.now(self._wall_us())

    def state(self) -> VehicleState | None:
        return self.flight.estimator.state

    def origin(self) -> GeodeticOrigin:
        """Home: the estimator's origin, or PX4 SITL's default until it has one (for commands that
        give altitudes AMSL; telemetry reports no home and no global position until it is known)."""
        return self.flight.estimator.origin or DEFAULT_ORIGIN

    def _commander_notices(self):
        """The commander's operator notices; an arming change reaches the flight log first, so a
        new file holds the "Armed" text."""
        self.log.armed_changed(self.commander.armed, self.now_us())
        return [(n.severity, n.text) for n in self.commander.drain_notices()]

    def _commander_notices_pending(self) -> bool:
        """`_commander_notices` has something to do: a notice, or an arming change the flight log
        has not acted on yet."""
        return self.commander.has_notices() or self.commander.armed != self.log.armed

    def _set_controller(self, controller) -> None:
        self.control.controller = controller

    def _on_runtime_param(self, spec, value: float) -> None:
        if spec.name == "LPV_PLANT_TO":
            self.clock.set_plant_timeout_us(int(value * 1e6))

    # ---- the vehicle's condition ------------------------------------------------------------------
    def estimator_health(self) -> EstimatorHealth:
        """The estimator's health; recomputed only after a plant sample reached the estimator (it
        changes only then), so the step, the service tick and the telemetry share one."""
        inputs = self.plant.samples_in if self.plant is not None else 0
        if inputs != self._health_inputs:
            self._health = self.flight.estimator.health()
            self._health_inputs = inputs
        return self._health

    def _forget_health(self, _estimator=None) -> None:
        self._health_inputs = None

    def plant_alive(self, now_us: int, health: EstimatorHealth | None = None) -> bool:
        last = (health or self.estimator_health()).last_update_us
        return last is not None and now_us - last <= self._observe_params()[0]

    def plant_rate_ok(self) -> bool:
        """Lockstep: one control step per HIL_SENSOR, so the plant's step must be the LPV period
        (else the controller integrates with the wrong dt). Unknown until two samples arrived."""
        if not self.config.lockstep or self.plant is None or self.plant.plant_step_us is None:
            return True
        return abs(self.plant.plant_step_us - self._observe_params()[1]) <= 1.0

    def observe(self, now_us: int) -> None:
        """The commander's observation of the period (docs/architecture.md): the estimate, its
        health, the links, the monitors; the commander then runs its time-driven transitions. The
        observation is built by `observation_from_fields` (the dataclass's values without its
        `__init__`: per-step code)."""
        h = self.estimator_health()
        alive = self.plant_alive(now_us, h)
        estimator, commander, rotors = self.flight.estimator, self.commander, self.rotors
        s = estimator.state
        if s is None:
            alt = climb = phi = theta = psi = 0.0
            pos_ne = vel_ne = (0.0, 0.0)
            failing = valid = horizontal_ok = False
        else:
            n, e, d = s.pos_ned_m.tolist()
            vn, ve, vd = s.vel_ned_m_s.tolist()
            alt, climb, pos_ne, vel_ne = -d, -vd, (n, e), (vn, ve)
            phi, theta, psi = euler_zyx_from_quat_wxyz(*s.q_ned_frd.tolist())
            failing = not (h.attitude_ok and h.velocity_vert_ok and h.position_vert_ok) or h.pos_vert_ratio > 1.0
            valid = alive and h.converged
            horizontal_ok = alive and h.position_horiz_ok and h.velocity_horiz_ok
        imu = self.plant.imu_monitor.health if self.plant is not None else None
        failed_motor, motor_loss = rotors.failure() if commander.armed else (None, 0.0)
        commander.observe(observation_from_fields({
            "altitude_m": alt, "climb_rate_m_s": climb, "psi_rad": psi, "plant_alive": alive,
            "estimator_valid": valid, "gains_verified": self.flight.gains_verified(),
            "controller_ready": self.control.controller is not None, "plant_rate_ok": self.plant_rate_ok(),
            "estimator_failing": failing, "roll_rad": phi, "pitch_rad": theta, "pos_ne_m": pos_ne,
            "vel_ne_m_s": vel_ne, "horizontal_ok": horizontal_ok, "origin": estimator.origin,
            "battery": self.battery.current(now_us).state, "failed_motor": failed_motor, "motor_loss": motor_loss,
            "imu_fault": None if imu is None or imu.ok else imu.describe(),
            "thrust_of_hover": rotors.thrust_of_hover(),
        }))

    def watch_rotors(self) -> None:
        """The rotor monitor's sample (docs/safety.md, "Motor failures"): once per new IMU sample
        while armed, with the commands that flew over the period the sample closes (those sent
        before this period's answer: it runs after the send)."""
        plant = self.plant
        if plant is None:
            return
        new = plant.sensor_steps != self._rotor_imu_steps
        self._rotor_imu_steps = plant.sensor_steps
        self.rotors.update(self.commander.armed, 1.0 / self.params["LPV_RATE_HZ"], plant.last_imu if new else None,
                           self._controls_flown)

    # ---- the loop's entry points ----------------------------------------------------------------
    def poll_plant(self) -> int:
        """Read plant messages; in lockstep run one control step per HIL_SENSOR. Returns steps run."""
        return 0 if self.plant is None else self.plant.poll(self.control_step)

    def poll_gcs(self, max_chunks: int = 32) -> None:
        """Read and handle the ground stations' input. The first request to the commander
        (COMMAND_LONG, COMMAND_INT, SET_MODE) of the call is preceded by a commander pass, so it is
        judged on this moment's observation, not on one up to an interval old (PX4's commander
        handles commands in a pass after its checks; docs/architecture.md, "Rates")."""
        ctx = self.handler_context
        fresh = False
        for link in self.gcs.links:
            before = link.counters.bad_frames
            for msg in link.poll(max_chunks):
                if not fresh and msg.get_type() in _COMMANDER_REQUESTS:
                    fresh = True
                    now = self.now_us()
                    self._commander_pass.ran(now)
                    self.observe(now)
                router.route(ctx, link, msg)
            self.faults.record(InputFault.BAD_FRAME, n=link.counters.bad_frames - before)
        self.gcs.flush_notices()

    def control_step(self) -> None:
        """One control period: setpoint and controller, HIL_ACTUATOR_CONTROLS, then the period's
        bookkeeping (commander, meter, flight log) while the plant flies the commands."""
        self.compute_step()
        self.send_step()
        self.after_step()

    def compute_step(self) -> None:
        """The control period's work up to the rotor commands: the critical path between a sensor
        sample and the answer (the real-time loop sends at a fixed offset after the release,
        `send_step`). The commander's view is the one of the previous period's `after_step`, as a
        PX4 controller uses the last published vehicle_control_mode (one period, docs/timing.md)."""
        now = self.now_us()
        self._step_time_us = now
        t0 = time.perf_counter_ns()
        offboard = self.offboard
        offboard_timeout_us = offboard.timeout_us()  # int(COM_OF_LOSS_T * 1e6), derived once per change
        trajectory = offboard.step_trajectory()
        state, armed, mode = self.state(), self.commander.armed, self.commander.mode
        loop = self._loop_params.loop(self.position, state)
        self.control.run(now, state, armed,
                         lambda: compose_setpoint(self.commander.guidance(), offboard.setpoint, now,
                                                  offboard_timeout_us, trajectory, loop),
                         mode, landed=not self.commander.in_air)  # landed_state ON_GROUND
        if loop.command is None:  # no horizontal control this step: the next one starts afresh
            self.position.reset()
        self._compute_us = (time.perf_counter_ns() - t0) / 1000.0
        self._step_armed, self._step_mode = armed, mode

    def send_step(self) -> None:
        """HIL_ACTUATOR_CONTROLS with the commands of the last `compute_step`."""
        self._controls_flown = self.rotors.sent_controls  # what flew over the period that just ended
        controls = self.rotors.allocate(self.control.controls)
        if self.plant is not None:
            self.plant.send_actuators(controls, self.commander.armed, self._step_time_us)

    def after_step(self) -> None:
        """After the answer left: the rotor monitor gets the period's sample, the commander
        observes the period's estimate when its pass is due (PX4's 10 ms between passes; their
        decisions reach the next period: a degraded motor's compensation, a failsafe), the loop
        meter and the flight log get the period's figures."""
        now, armed = self._step_time_us, self._step_armed
        self.watch_rotors()
        if self._commander_pass.due(now):
            self.observe(now)
        self.meter.record(now, self._compute_us)
        if self.log.enabled:
            state = self.state()
            self.log.on_step(now, state, self.control.setpoint, self.control.output if armed else None,
                             self.plant.last_imu if self.plant is not None else None, self.estimator_health(),
                             self._compute_us,
                             armed, self._step_mode, self.flight.estimator.origin, self.meter.period_us,
                             self.meter.stats_overruns, self.offboard.kinds_in_use)

    def service(self) -> None:
        """Streams, queued parameters, notices, the flight log's writes on every call; the
        housekeeping (design jobs, failure-injection and mission-protocol timeouts, signing
        writes) in passes 10 ms apart; bounded work per call."""
        now = self.now_us()
        if (not self.config.lockstep or not self.plant_alive(now)) and self._commander_pass.due(now):
            self.observe(now)  # commander timeouts also run without control steps
        housekeeping = self._housekeeping_pass.due(now)
        if housekeeping:
            self.flight.poll_designs()
        self.gcs.flush_notices()  # the commander's account of a change goes out before the HEARTBEAT showing it
        frame = self.gcs.send_streams(now)
        if self.plant is not None:
            if self._plant_heartbeat.due(now):
                self.plant.send(telemetry.heartbeat(frame or self.telemetry_frame())[0])
            self.plant.keepalive()
        if housekeeping:
            self.failures.service(now)
        self.gcs.send_param_lists()
        if housekeeping:
            self.mission_service.service(now)
        self.log.service()
        self.gcs.flush_notices()
        if housekeeping:
            self.signing.service(may_write=not self.commander.armed)

    def close(self) -> None:
        self.log.close(self.now_us())
        self.signing.close()
        self.control.close()
        self.flight.close()
        self.gcs.close()
        if self.plant is not None:
            self.plant.close()

    # ---- telemetry -------------------------------------------------------------------------------
    def telemetry_frame(self) -> telemetry.TelemetryFrame:
        """A snapshot of everything the telemetry builders read."""
        now = self.now_us()
        s = self.state()
        health = self.estimator_health()
        c = self.control
        out = c.output if self.commander.armed else None
        if self.commander.mode.name == "OFFBOARD" and self.offboard.setpoint.horizontal is None:
            o = self.offboard.setpoint
            q_t, rates, thrust = o.q_ned_frd, o.body_rate_ff_rad_s or (0.0, 0.0, 0.0), o.thrust
        else:
            sp = c.setpoint
            q_t = tuple(float(v) for v in quat_from_euler_zyx(sp.phi_rad, sp.theta_rad, sp.psi_rad))
            rates, thrust = (0.0, 0.0, 0.0), 0.5
        omega_max = self.config.vehicle_params.omega_max_rad_s
        return telemetry.TelemetryFrame(
            time_us=now, unix_time_us=time.time_ns() // 1000, armed=self.commander.armed,
            mode=self.commander.mode, system_status=self.commander.system_status,
            landed_state=self.commander.landed_state, state=s, origin=self.flight.estimator.origin if s is not None else None,
            imu=self.plant.last_imu_fields if self.plant is not None else None,
            attitude_target_q=q_t, attitude_target_rates=tuple(rates), attitude_target_thrust=thrust,
            attitude_target_mask=self.offboard.attitude_mask,
            rotor_cmd_norm=tuple(float(u) for u in c.controls),
            rotor_cmd_rad_s=tuple(float(u) * omega_max for u in c.controls),
            rho=tuple(float(r) for r in out.rho) if out is not None else (0.0,) * 8,
            rho_outside_box=bool(out.rho_outside_box) if out is not None else False,
            rho_outside_fraction=c.rho_outside_fraction,
            x_ref=tuple(float(v) for v in out.x_ref) if out is not None else (0.0,) * 12,
            loop=self.meter.stats(), bad_frames=self.faults.counts[InputFault.BAD_FRAME],
            rejected_inputs=self.faults.total - self.faults.counts[InputFault.BAD_FRAME],
            sensors_healthy=self.plant_alive(now, health), estimator=health,
            gps=self.plant.last_gps if self.plant is not None else None,
            prearm_ok=not self.commander.prearm_failures(),
            battery=self.battery.current(now),
            control_healthy=self.control.controller is not None and self.flight.gains_verified(),
            home_ned_m=self.commander.navigator.home_ned_m)
