"""The vehicle's flight log: when ULog files start and stop (SDLOG_MODE), what each control step
hands the logger (one `write_step`: references, no copies), the events it logs (parameter changes,
STATUSTEXT, offboard setpoints), and the LOG_* download service (docs/logs.md).

The encoding and the file writes happen in the logger's own thread (`autopilot.ulog.logger`); this
shell only decides and copies references. With no log directory it does nothing.
"""
from __future__ import annotations

import time
from pathlib import Path
from typing import Callable

from autopilot.estimation.interface import EstimatorHealth
from autopilot.estimation.samples import ImuSample
from autopilot.mavlink.log_transfer import LogDirectory, LogService
from autopilot.params.store import ParamStore
from autopilot.params.table import ParamSpec
from autopilot.ulog import vehicle_topics
from autopilot.ulog.logger import Logger
from autopilot.ulog.policy import LogAction, LoggingMode, LogSchedule
from autopilot.ulog.registry import TopicId
from autopilot.ulog.session import LogIdentity
from autopilot.ulog.step_plan import CONTROL_STEP_PLAN, StepContext
from px4.modes import FlightMode
from px4.wire import Severity
from quadrotor.frames import GeodeticOrigin


class NoLogs:
    """The log store of a vehicle that does not log: LOG_REQUEST_LIST is answered "no logs"."""

    def entries(self) -> list:
        return []

    def open(self, entry):  # pragma: no cover - no entries to open
        raise FileNotFoundError(entry)

    def erase_all(self) -> None:
        return None


class FlightLog:
    """Parameters
    ----------
    log_dir : where the `YYYY-MM-DD/HH_MM_SS.ulg` files go (None: no logging, no download)
    params : the parameter store (SDLOG_MODE, SDLOG_PROFILE; every value goes into the log)
    sysid, compid : MAVLink ids (logged in vehicle_status)
    omega_max_rad_s : rotor speed of command 1.0 (actuator_motors)
    notice : where the logger's warnings go (STATUSTEXT)
    box : the design's scheduling box (lower, upper), logged with the LPV topics
    threaded : encode and write in the logger's thread (real time: in the loop's slack); False: in
        `service()` on the caller (lockstep: no GIL contention inside the step, docs/timing.md)
    """

    def __init__(self, log_dir: Path | None, params: ParamStore, sysid: int, compid: int, omega_max_rad_s: float,
                 notice: Callable[[Severity, str], None], box: tuple | None = None, threaded: bool = True) -> None:
        self.params = params
        self.logger = Logger(log_dir, LogIdentity(sys_uuid=f"LPVQUAD{sysid:08d}"), on_notice=notice,
                             threaded=threaded)
        store = LogDirectory(log_dir, active=lambda: self.logger.current_path) if log_dir is not None else NoLogs()
        self.downloads = LogService(store)
        self._schedule = LogSchedule(LoggingMode(int(params["SDLOG_MODE"])))
        self._ids = (sysid, compid)
        self._omega_max = omega_max_rad_s
        self._box = box
        self._key: tuple | None = None
        self._ctx: StepContext | None = None
        self._armed = False
        self._mode_since_us = 0
        self._armed_since_us = 0
        self._mode: FlightMode | None = None
        self._scheme = int(params["LPV_SCHEME"])  # kept by `_param_changed` (ParamStore.set tells it)
        params.add_listener(self._param_changed)

    @property
    def armed(self) -> bool:
        """The arming state the log last acted on (`armed_changed`)."""
        return self._armed

    @property
    def enabled(self) -> bool:
        return self.logger.root is not None

    def boot(self, now_us: int) -> None:
        self._act(self._schedule.boot(), now_us, "boot")

    def _act(self, action: LogAction, now_us: int, reason: str) -> None:
        if action is LogAction.START:
            self.logger.start(now_us, time.time_ns() // 1000,
                              vehicle_topics.param_values(self.params.specs, self.params.__getitem__),
                              profile=int(self.params["SDLOG_PROFILE"]), reason=reason, box=self._box)
        elif action is LogAction.STOP:
            self.logger.stop(now_us)

    def armed_changed(self, armed: bool, now_us: int) -> None:
        """The commander armed or disarmed: start or stop a file as SDLOG_MODE says (call it before
        the arming STATUSTEXT goes out, so the file holds it; repeated calls are harmless)."""
        if armed != self._armed:
            self._armed = armed
            self._armed_since_us = now_us if armed else self._armed_since_us
            self._act(self._schedule.armed_changed(armed), now_us, "armed" if armed else "disarmed")

    def on_step(self, now_us: int, state, setpoint, output, imu: ImuSample | None, health: EstimatorHealth | None,
                compute_us: float, armed: bool, mode: FlightMode, origin: GeodeticOrigin | None, period_us: float,
                overruns: int, offboard: tuple[bool, bool]) -> None:
        """One control step's log (and the start/stop an arming change asks for)."""
        if armed != self._armed:
            self.armed_changed(armed, now_us)
        logger = self.logger
        if not logger._logging or state is None:  # `logger.logging`, without the property call
            return
        if mode is not self._mode:
            self._mode, self._mode_since_us = mode, now_us
        key = (armed, mode, origin, overruns, period_us, offboard, self._scheme)
        if key != self._key:
            self._key = key
            self._ctx = StepContext(armed, mode, mode_since_us=self._mode_since_us,
                                    armed_since_us=self._armed_since_us, scheme=self._scheme,
                                    omega_max_rad_s=self._omega_max, origin=origin, nominal_period_us=period_us,
                                    overruns=overruns, imu_period_us=int(round(period_us)),
                                    offboard_attitude=offboard[0], offboard_altitude=offboard[1],
                                    system_id=self._ids[0], component_id=self._ids[1])
        logger.write_step(now_us, CONTROL_STEP_PLAN, state, setpoint, output, imu, health, compute_us, period_us,
                          self._ctx)

    def _param_changed(self, spec: ParamSpec, value: float) -> None:
        if spec.name == "LPV_SCHEME":
            self._scheme = int(value)

    def on_position_target(self, now_us: int, z_ned_m: float, vz_ned_m_s: float, yaw_rad: float) -> None:
        if self.logger.logging:
            nan = float("nan")
            self.logger.write(TopicId.TRAJECTORY_SETPOINT, now_us, vehicle_topics.trajectory_setpoint(
                (nan, nan, z_ned_m), (nan, nan, vz_ned_m_s), yaw_rad=yaw_rad))

    def on_statustext(self, severity: int, text: str) -> None:
        self.logger.log_string(severity, text)

    def on_param_change(self, spec: ParamSpec, value: float) -> None:
        if spec.name == "SDLOG_MODE":
            self._schedule.mode = LoggingMode(int(value))
        self.logger.on_param_change(spec.name, vehicle_topics.param_value(spec, value))

    def service(self) -> None:
        self.logger.work()
        self.logger.service()
        self.downloads.service()

    def close(self, now_us: int) -> None:
        self._act(self._schedule.shutdown(), now_us, "shutdown")
        self.logger.close()
