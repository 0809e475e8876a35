"""The parameter table: every parameter of the autopilot, declared once (docs/architecture.md).

The parameter protocol (`autopilot.mavlink.params_protocol`), validation and persistence
(`autopilot.params.store`) and the documentation (`autopilot.params.doc` -> docs/mavlink.md) all
read this table. Values are stored in the units given here; where a display unit is not SI
(degrees), the conversion to SI happens once, in `autopilot.settings`.
"""
from __future__ import annotations

import enum
import math
from dataclasses import dataclass

from autopilot.control.integral import IntegratorLimits
from autopilot.estimation.ekf_config import EKF2_PARAMS
from autopilot.lpv.box import PRESET_NAMES
from autopilot.lpv.options import CHANNELS, DesignOptions, PrefilterMode
from autopilot.lpv.regions import Region
from px4.wire import ParamType


class ParamGroup(enum.Enum):
    """What a change of the parameter affects (decides when it may change and what it triggers)."""

    DESIGN = "design"  # LMI design inputs: re-synthesise / load gains; refused while armed
    CONTROLLER = "controller"  # controller construction: rebuilt; refused while armed
    RUNTIME = "runtime"  # read every step; may change any time


@dataclass(frozen=True)
class ParamSpec:
    name: str
    type: ParamType
    default: float
    min: float
    max: float
    unit: str
    description: str
    group: ParamGroup = ParamGroup.RUNTIME
    values: tuple[tuple[int, str], ...] = ()  # enumerated INT32 values (value, meaning)

    def __post_init__(self) -> None:
        if not (1 <= len(self.name) <= 16) or not self.name.isascii():
            raise ValueError(f"parameter name {self.name!r} must be 1..16 ASCII characters")
        if not (self.min <= self.default <= self.max):
            raise ValueError(f"{self.name}: default {self.default} outside [{self.min}, {self.max}]")
        if self.type is ParamType.INT32:
            for v in (self.default, self.min, self.max):
                if v != int(v) or not (-(2**31) <= v < 2**31):
                    raise ValueError(f"{self.name}: INT32 bounds/default must be 32-bit integers")

    def accepts(self, value: float) -> bool:
        """True when `value` is a valid value (finite, in range, integral for INT32)."""
        if not math.isfinite(value) or not (self.min <= value <= self.max):
            return False
        if self.type is ParamType.INT32 and value != int(value):
            return False
        if self.values and int(value) not in {v for v, _ in self.values}:
            return False
        return True


BOX_PRESETS: tuple[str, ...] = PRESET_NAMES  # LPV_BOX index -> autopilot.lpv.box preset
# The design parameters default to the design's defaults (region, box "flight", integrators on z
# and psi, the motor as prefilter: the gains shipped in autopilot/lpv/data), so a fresh vehicle
# flies without a solve. LPV_BOX 0, LPV_INT 0, LPV_PREFILT 0 is the thesis' design (also shipped).
_REGION = Region()
_OPTIONS = DesignOptions()
_INT_LIMITS = IntegratorLimits()

_I, _F = ParamType.INT32, ParamType.REAL32
_D, _C, _R = ParamGroup.DESIGN, ParamGroup.CONTROLLER, ParamGroup.RUNTIME

PARAMS: tuple[ParamSpec, ...] = (
    # --- the LPV loop -----------------------------------------------------------------------
    ParamSpec("LPV_SCHEME", _I, 1, 1, 3, "", "Control scheme (thesis ch. 4)", _C,
              ((1, "feedback + feedforward"), (2, "model reference"), (3, "model reference with model matching"))),
    ParamSpec("LPV_RATE_HZ", _I, 250, 50, 1000, "Hz",
              "Control loop rate; the gains are verified for this rate (discrete closed loop)", _D),
    ParamSpec("LPV_ALPHA", _F, _REGION.alpha, 0.05, 20.0, "1/s", "LMI region: half-plane Re z < -alpha (decay rate)", _D),
    ParamSpec("LPV_DISK_R", _F, _REGION.disk_r, 101.0, 10000.0, "1/s",
              "LMI region: disk radius r (|z + q| < r; the region must contain the prefilter pole: -100, "
              "or -1/motor tau with LPV_PREFILT 1)", _D),
    ParamSpec("LPV_DISK_Q", _F, _REGION.disk_q, 0.0, 10000.0, "1/s", "LMI region: disk centre -q", _D),
    ParamSpec("LPV_CONE_DEG", _F, _REGION.cone_deg, 1.0, 89.0, "deg",
              "LMI region: cone half-angle t (|Im z| < -Re z tan t)", _D),
    ParamSpec("LPV_BOX", _I, BOX_PRESETS.index("flight"), 0, len(BOX_PRESETS) - 1, "",
              "Scheduling box preset (docs/lpv_design.md §1)", _D,
              ((0, "thesis: rotors 100-500 rad/s, rates 0.5 rad/s, tilt 60 deg"),
               (1, "wide: rotors 50-500 rad/s, rates 2 rad/s, tilt 65 deg"),
               (2, "flight: thrust-gain form, mean rotor 100-500, differentials 10/10/40 rad/s, rates 2 rad/s, "
                   "tilt 65 deg"))),
    ParamSpec("LPV_INT", _I, _OPTIONS.integrator_bits, 0, (1 << len(CHANNELS)) - 1, "",
              "Integral action in the LMI design, bitmask: 1 altitude, 2 roll, 4 pitch, 8 yaw (0: none, the "
              "thesis' design)", _D),
    ParamSpec("LPV_PREFILT", _I, int(_OPTIONS.prefilter), 0, 1, "",
              "Apkarian prefilter of the LMI design (docs/lpv_design.md §1)", _D,
              ((int(PrefilterMode.FILTER), "the thesis' 100 rad/s filter"),
               (int(PrefilterMode.MOTOR), "the motor's own lag (pole 1/motor tau)"))),
    ParamSpec("LPV_EST", _I, 1, 0, 1, "", "State source (docs/estimation.md)", _C,
              ((0, "HIL_STATE_QUATERNION (ground truth: the thesis' full-state measurement)"),
               (1, "EKF on HIL_SENSOR and HIL_GPS"))),
    ParamSpec("LPV_PLANT_TO", _F, 0.5, 0.05, 10.0, "s",
              "Plant data timeout: no HIL_SENSOR/HIL_STATE_QUATERNION for this long = plant lost"),
    ParamSpec("LPV_INT_ZMAX", _F, _INT_LIMITS.z_max_m_s, 0.0, 20.0, "m s",
              "Integral action: largest |altitude integrator state| (anti-windup clamp)", _C),
    ParamSpec("LPV_INT_AMAX", _F, _INT_LIMITS.angle_max_rad_s, 0.0, 5.0, "rad s",
              "Integral action: largest |attitude integrator state| (anti-windup clamp)", _C),
    # --- reference limits ------------------------------------------------------------------
    ParamSpec("LPV_TILT_MAX", _F, 35.0, 1.0, 60.0, "deg", "Largest roll/pitch setpoint accepted (larger are clipped)", _C),
    ParamSpec("MC_ROLLRATE_MAX", _F, 220.0, 1.0, 1800.0, "deg/s", "Largest roll-rate feed-forward accepted (larger is clipped)"),
    ParamSpec("MC_PITCHRATE_MAX", _F, 220.0, 1.0, 1800.0, "deg/s", "Largest pitch-rate feed-forward accepted"),
    ParamSpec("MC_YAWRATE_MAX", _F, 200.0, 1.0, 1800.0, "deg/s", "Largest yaw-rate feed-forward accepted"),
    ParamSpec("MPC_Z_VEL_MAX_UP", _F, 3.0, 0.1, 8.0, "m/s", "Largest climb rate (offboard thrust 1.0 = this)", _C),
    ParamSpec("MPC_Z_VEL_MAX_DN", _F, 1.5, 0.1, 4.0, "m/s", "Largest descent rate (offboard thrust 0.0 = this)", _C),
    ParamSpec("MPC_TKO_SPEED", _F, 1.5, 0.1, 5.0, "m/s", "Takeoff climb rate"),
    ParamSpec("MPC_LAND_SPEED", _F, 0.7, 0.1, 3.0, "m/s", "Landing descent rate"),
    ParamSpec("LPV_ALT_MAX", _F, 50.0, 1.0, 500.0, "m", "Largest altitude setpoint above home accepted"),
    # --- the horizontal position loop (docs/control_schemes.md, "Horizontal position loop") -------
    ParamSpec("MPC_XY_P", _F, 0.7, 0.05, 2.0, "1/s",
              "Horizontal position gain: velocity demand per metre of position error (PX4 0.95)"),
    ParamSpec("MPC_XY_VEL_P_ACC", _F, 2.4, 0.1, 5.0, "1/s",
              "Horizontal velocity gain: acceleration demand per m/s of velocity error (PX4 1.8)"),
    ParamSpec("MPC_XY_VEL_I_ACC", _F, 0.4, 0.0, 5.0, "1/s^2", "Horizontal velocity integral gain (PX4 0.4)"),
    ParamSpec("MPC_XY_VEL_D_ACC", _F, 0.5, 0.0, 2.0, "s",
              "Horizontal velocity derivative gain, on the filtered derivative of the velocity estimate (PX4 0.2)"),
    ParamSpec("MPC_VELD_LP", _F, 5.0, 0.5, 25.0, "Hz", "Cut-off of the velocity derivative's low-pass filter"),
    ParamSpec("MPC_XY_VEL_MAX", _F, 12.0, 0.5, 20.0, "m/s", "Largest horizontal velocity demand (all modes)"),
    ParamSpec("MPC_TILTMAX_AIR", _F, 35.0, 1.0, 60.0, "deg",
              "Largest tilt the position loop asks for; the smaller of this and LPV_TILT_MAX is used (PX4 45)"),
    ParamSpec("MPC_XY_CRUISE", _F, 5.0, 0.5, 20.0, "m/s",
              "Horizontal speed of the automatic modes (goto, return, missions) unless a command or item sets one"),
    ParamSpec("MPC_ACC_HOR", _F, 3.0, 0.5, 10.0, "m/s^2", "Horizontal acceleration of the automatic modes' setpoint"),
    ParamSpec("MPC_ACC_UP_MAX", _F, 4.0, 0.5, 10.0, "m/s^2", "Upward acceleration of the automatic modes' setpoint"),
    ParamSpec("MPC_ACC_DOWN_MAX", _F, 3.0, 0.5, 10.0, "m/s^2",
              "Downward acceleration of the automatic modes' setpoint"),
    ParamSpec("MPC_YAWRAUTO_MAX", _F, 45.0, 1.0, 360.0, "deg/s", "Yaw rate of the automatic modes' heading changes"),
    # --- navigation: goto, return, missions ----------------------------------------------------
    ParamSpec("NAV_ACC_RAD", _F, 2.0, 0.05, 200.0, "m",
              "Waypoint acceptance radius when the item gives none; also where a landing starts its descent "
              "(PX4 10)"),
    ParamSpec("NAV_MC_ALT_RAD", _F, 0.8, 0.05, 10.0, "m", "Waypoint altitude acceptance"),
    ParamSpec("RTL_RETURN_ALT", _F, 10.0, 0.5, 150.0, "m",
              "Return altitude above home: a return below it climbs first (PX4 60)"),
    # --- missions, land detection, failsafes ---------------------------------------------------
    ParamSpec("MIS_TAKEOFF_ALT", _F, 2.5, 0.3, 100.0, "m", "Takeoff altitude above home"),
    ParamSpec("COM_OF_LOSS_T", _F, 1.0, 0.1, 60.0, "s", "Offboard setpoint timeout (entry and loss)"),
    ParamSpec("COM_OBL_ACT", _I, 0, 0, 1, "", "Action on offboard loss", _R, ((0, "land"), (1, "hold"))),
    ParamSpec("LPV_OFB_TRAJ", _I, 0, 0, 1, "",
              "Offboard setpoints are samples of a smooth trajectory: time_boot_ms is the vehicle time each "
              "is for; the vehicle interpolates value, rate and their derivatives (docs/mavlink.md)", _R,
              ((0, "hold each setpoint (PX4)"), (1, "trajectory samples"))),
    ParamSpec("COM_DISARM_LAND", _F, 2.0, 0.0, 20.0, "s", "Disarm this long after touchdown (0: at once)"),
    ParamSpec("COM_DISARM_PRFLT", _F, 10.0, 0.0, 60.0, "s",
              "Disarm when armed this long without taking off (0: never)"),
    ParamSpec("LNDMC_TRIG_TIME", _F, 1.0, 0.1, 10.0, "s", "Land detector: time near ground and still"),
    ParamSpec("LNDMC_ALT_MAX", _F, 0.3, 0.05, 5.0, "m", "Land detector: altitude above home counted as ground"),
    ParamSpec("LNDMC_LOW_T_THR", _F, 0.3, 0.05, 0.9, "",
              "Land detector: collective thrust below this fraction of hover's counts as ground contact"),
    ParamSpec("LNDMC_Z_VEL_MAX", _F, 0.15, 0.01, 2.0, "m/s", "Land detector: vertical speed counted as still"),
    ParamSpec("MIS_TKO_ACC_RAD", _F, 0.15, 0.01, 2.0, "m", "Takeoff done when this close to the takeoff altitude"),
    ParamSpec("COM_EKF_FAIL_T", _F, 1.0, 0.1, 30.0, "s",
              "Estimator failsafe: attitude or height estimate unusable (or its height test ratio above 1) this "
              "long in the air -> land"),
    ParamSpec("FD_FAIL_R", _I, 80, 20, 180, "deg",
              "Failure detector: roll beyond this (for FD_FAIL_R_TTRI) in the air -> motors off "
              "(PX4's default is 60; the thesis' scenario 3 flies +-60)"),
    ParamSpec("FD_FAIL_P", _I, 80, 20, 180, "deg", "Failure detector: pitch beyond this (for FD_FAIL_P_TTRI) -> motors off"),
    ParamSpec("FD_FAIL_R_TTRI", _F, 0.3, 0.02, 5.0, "s", "Failure detector: time above FD_FAIL_R before it triggers"),
    ParamSpec("FD_FAIL_P_TTRI", _F, 0.3, 0.02, 5.0, "s", "Failure detector: time above FD_FAIL_P before it triggers"),
    # --- the EKF (LPV_EST = 1): PX4 EKF2 names, read when the estimator is (re)built ------------
    *(ParamSpec(name, _I if name == "EKF2_REQ_NSATS" else _F, default, lo, hi, unit, description, _C)
      for name, (_, default, _, description, unit, lo, hi) in EKF2_PARAMS.items()),
    # --- flight log (ULog, docs/logs.md; PX4's SD logging parameters, read at each log start) ---
    ParamSpec("SDLOG_MODE", _I, 0, -1, 4, "", "When a log file starts and stops", _R,
              ((-1, "disabled"), (0, "from arming until disarm"), (1, "from boot until disarm"),
               (2, "from boot until shutdown"), (4, "from the first arming until shutdown"))),
    ParamSpec("SDLOG_PROFILE", _I, 1, 0, 4095, "",
              "Logged topic groups, bitmask: 1 default set, 2 estimator replay, 8 system identification, "
              "16 high rate, 32 debug (0: the default set)"),
    # --- safety: battery, data link, geofence, failure injection and detection (docs/safety.md) ---
    ParamSpec("BAT1_N_CELLS", _I, 3, 1, 14, "", "Battery: cells in series"),
    ParamSpec("BAT1_V_EMPTY", _F, 3.6, 2.5, 4.0, "V", "Battery: cell voltage counted as empty (load-compensated)"),
    ParamSpec("BAT1_V_CHARGED", _F, 4.05, 3.8, 4.4, "V", "Battery: cell voltage counted as full"),
    ParamSpec("BAT1_R_INTERNAL", _F, 0.005, 0.0, 0.2, "Ohm", "Battery: internal resistance per cell (load compensation)"),
    ParamSpec("BAT1_CAPACITY", _F, -1.0, -1.0, 100000.0, "mAh",
              "Battery: capacity for coulomb counting (-1: charge from the voltage alone)"),
    ParamSpec("BAT_LOW_THR", _F, 0.15, 0.12, 0.5, "", "Battery: low level (warning)"),
    ParamSpec("BAT_CRIT_THR", _F, 0.07, 0.05, 0.25, "", "Battery: critical level (COM_LOW_BAT_ACT)"),
    ParamSpec("BAT_EMERGEN_THR", _F, 0.05, 0.03, 0.1, "", "Battery: emergency level (land)"),
    ParamSpec("COM_LOW_BAT_ACT", _I, 0, 0, 3, "", "Action at the critical battery level", _R,
              ((0, "warning"), (2, "land"), (3, "return at critical, land at emergency"))),
    ParamSpec("COM_BAT_ACT_T", _F, 5.0, 0.0, 25.0, "s", "Delay between a battery level and its action"),
    ParamSpec("COM_DL_LOSS_T", _I, 10, 5, 300, "s", "Data link loss: no ground-station HEARTBEAT for this long"),
    ParamSpec("NAV_DLL_ACT", _I, 0, 0, 6, "", "Action on data link loss (in the air)", _R,
              ((0, "disabled"), (1, "hold"), (2, "return"), (3, "land"), (5, "terminate"), (6, "disarm"))),
    ParamSpec("GF_ACTION", _I, 2, 0, 5, "", "Action on a geofence breach", _R,
              ((0, "none"), (1, "warning"), (2, "hold"), (3, "return"), (4, "terminate"), (5, "land"))),
    ParamSpec("GF_MAX_HOR_DIST", _F, 0.0, 0.0, 10000.0, "m", "Geofence: largest horizontal distance from home (0: off)"),
    ParamSpec("GF_MAX_VER_DIST", _F, 0.0, 0.0, 10000.0, "m", "Geofence: largest height above home (0: off)"),
    ParamSpec("SYS_FAILURE_EN", _I, 0, 0, 1, "", "Accept MAV_CMD_INJECT_FAILURE (simulation only)", _R,
              ((0, "disabled"), (1, "enabled"))),
    ParamSpec("COM_ACT_FAIL_ACT", _I, 2, 0, 4, "",
              "Action when the rotor monitor finds a failed motor (PX4's default is 0)", _R,
              ((0, "disabled"), (1, "hold"), (2, "land"), (3, "return"), (4, "terminate"))),
)

BY_NAME: dict[str, ParamSpec] = {p.name: p for p in PARAMS}
if len(BY_NAME) != len(PARAMS):  # pragma: no cover - a table error, caught at import
    raise ValueError("duplicate parameter names in PARAMS")
