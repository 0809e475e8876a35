"""The seam between the vehicle shell and a state estimator.

The shell decodes the plant's messages into `samples` and hands them over; it reads back the
estimate (`state`, the geodetic `origin` of the local frame, i.e. home) and the estimator's
`health`, which the commander (pre-arm check, estimator failsafe), the telemetry
(ESTIMATOR_STATUS, SYS_STATUS health bits) and the flight log use. No type switches on the
estimator in the shell: every source implements this protocol (`truth`, `ekf`).
"""
from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import Protocol

from autopilot.estimation.samples import GpsSample, ImuSample, SampleRejection, TruthSample
from quadrotor.frames import GeodeticOrigin
from quadrotor.state import VehicleState


class EstimatorKind(enum.IntEnum):
    """LPV_EST values: where the controllers' state comes from."""

    TRUTH = 0  # HIL_STATE_QUATERNION, the thesis' full-state measurement (reference, thesis study)
    EKF = 1  # the EKF on HIL_SENSOR and HIL_GPS (default; docs/estimation.md)


class StatusFlag(enum.IntFlag):
    """MAVLink ESTIMATOR_STATUS_FLAGS (PX4's meaning)."""

    ATTITUDE = 1
    VELOCITY_HORIZ = 2
    VELOCITY_VERT = 4
    POS_HORIZ_REL = 8
    POS_HORIZ_ABS = 16
    POS_VERT_ABS = 32
    POS_VERT_AGL = 64
    CONST_POS_MODE = 128
    PRED_POS_HORIZ_REL = 256
    PRED_POS_HORIZ_ABS = 512
    GPS_GLITCH = 1024
    ACCEL_ERROR = 2048


# EstimatorHealth's fields behind each ESTIMATOR_STATUS flag (the bits as plain ints)
_FLAG_FIELDS = (
    ("attitude_ok", int(StatusFlag.ATTITUDE)), ("velocity_horiz_ok", int(StatusFlag.VELOCITY_HORIZ)),
    ("velocity_vert_ok", int(StatusFlag.VELOCITY_VERT)),
    ("position_horiz_ok", int(StatusFlag.POS_HORIZ_REL | StatusFlag.PRED_POS_HORIZ_REL)),
    ("global_position_ok", int(StatusFlag.POS_HORIZ_ABS | StatusFlag.PRED_POS_HORIZ_ABS)),
    ("position_vert_ok", int(StatusFlag.POS_VERT_ABS)), ("gps_glitch", int(StatusFlag.GPS_GLITCH)),
    ("const_pos_mode", int(StatusFlag.CONST_POS_MODE)),
)


@dataclass(frozen=True)
class EstimatorHealth:
    """What the rest of the vehicle needs to know about the estimate.

    last_update_us : vehicle time of the last sample that advanced the estimate (None: none yet);
        the shell calls the plant data stale when it is older than LPV_PLANT_TO
    attitude_ok ... position_vert_ok : the parts of the state that may be flown on
    global_position_ok : horizontal position tied to the geodetic origin (GPS in use)
    converged : the filter has settled (the pre-arm check)
    *_ratio : innovation test ratios (innovation² / (gate² · innovation variance)); > 1 means the
        last measurement of that kind failed its gate (0 when not fused)
    pos_horiz_accuracy_m, pos_vert_accuracy_m : 1-sigma position uncertainty
    innovations : (name, value) of the latest innovation of every fused measurement component
    rejected_samples : samples refused so far (non-finite, implausible, gated)
    gps_glitch, const_pos_mode : PX4's flags of the same name
    """

    last_update_us: int | None = None
    attitude_ok: bool = False
    velocity_horiz_ok: bool = False
    velocity_vert_ok: bool = False
    position_horiz_ok: bool = False
    position_vert_ok: bool = False
    global_position_ok: bool = False
    converged: bool = False
    vel_ratio: float = 0.0
    pos_horiz_ratio: float = 0.0
    pos_vert_ratio: float = 0.0
    mag_ratio: float = 0.0
    pos_horiz_accuracy_m: float = float("inf")
    pos_vert_accuracy_m: float = float("inf")
    innovations: tuple[tuple[str, float], ...] = ()
    rejected_samples: int = 0
    gps_glitch: bool = False
    const_pos_mode: bool = False

    @property
    def max_ratio(self) -> float:
        return max(self.vel_ratio, self.pos_horiz_ratio, self.pos_vert_ratio, self.mag_ratio)

    @property
    def flags(self) -> StatusFlag:
        """ESTIMATOR_STATUS `flags`."""
        return StatusFlag(self.flag_bits)

    @property
    def flag_bits(self) -> int:
        """`flags` as a plain int, without `enum.IntFlag`'s arithmetic (the flight log's builder)."""
        bits = 0
        for name, bit in _FLAG_FIELDS:
            if getattr(self, name):
                bits |= bit
        return bits


class Estimator(Protocol):
    """A state source. Each `on_*` returns None when the sample was used, else why not (the shell
    counts and reports it; the estimate keeps its last good value)."""

    def on_imu(self, sample: ImuSample) -> SampleRejection | None: ...

    def on_gps(self, sample: GpsSample) -> SampleRejection | None: ...

    def on_truth(self, sample: TruthSample) -> SampleRejection | None: ...

    @property
    def state(self) -> VehicleState | None:
        """The estimate at the latest sample time (None until the estimator has one)."""

    @property
    def origin(self) -> GeodeticOrigin | None:
        """The geodetic origin of the local NED frame (home), None until known."""

    def health(self) -> EstimatorHealth: ...
