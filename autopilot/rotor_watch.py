"""The rotors while armed: the rotor monitor fed once per IMU sample, and the allocation that makes
up for a degraded motor (docs/safety.md, "Motor failures").

    compensated command c_j' = min(1, c_j / sqrt(1 - k_j))     motor j keeps 1 - k_j of its thrust

A motor that keeps a fraction 1 - k of its thrust turns at sqrt(1 - k) of its command (thrust is
proportional to speed squared), so dividing its command by that gives the controller the vehicle
it was designed for, as long as the motor has the speed to spare; k is the rotor monitor's
estimate when it found the motor, and a motor that lost more than MAX_COMPENSATED_LOSS is left as
it is (nothing to make up with). Pure: commands, IMU samples and the armed flag in; commands and
the monitor's verdict out.
"""
from __future__ import annotations

import math

from autopilot.estimation.rotor_health import RotorHealth, RotorMonitor
from quadrotor.airframe import VehicleParams

MAX_COMPENSATED_LOSS = 0.8


class RotorWatch:
    def __init__(self, vehicle: VehicleParams) -> None:
        self._vehicle = vehicle
        self._omega_max = vehicle.omega_max_rad_s
        # thrust of hover per sum of squared normalised commands: (omega_max / omega_hover)^2 / 4
        self._thrust_per_sum_sq = (vehicle.omega_max_rad_s / vehicle.hover_omega_rad_s) ** 2 / 4.0
        self.monitor: RotorMonitor | None = None  # built at arming (the period may have changed)
        self.sent_controls = [0.0] * 4  # the normalised rotor commands last sent to the plant
        self.degraded_motor: tuple[int, float] | None = None  # (index 0..3, command gain) while compensated

    @property
    def health(self) -> RotorHealth | None:
        return self.monitor.health if self.monitor is not None else None

    def update(self, armed: bool, period_s: float, imu, flown_controls) -> None:
        """One sample while armed: `imu` (with gyro and accelerometer) measured at the end of the
        period that `flown_controls` (normalised, as sent) flew; None when no new sample came.
        Starts afresh at every arming, rotors stopped."""
        if not armed:
            self.monitor, self.degraded_motor = None, None
            return
        if self.monitor is None:
            self.monitor = RotorMonitor(self._vehicle, period_s)
            return
        if imu is None:
            return
        u0, u1, u2, u3 = flown_controls
        w0, w1, w2 = imu.gyro_frd_rad_s
        failed = self.monitor.step_scaled(u0, u1, u2, u3, self._omega_max, w0, w1, w2, imu.accel_frd_m_s2[2])
        if self.degraded_motor is None and failed is not None:
            loss = self.monitor.loss(failed)
            if loss < MAX_COMPENSATED_LOSS:
                self.degraded_motor = (failed - 1, 1.0 / math.sqrt(1.0 - loss))

    def failure(self) -> tuple[int | None, float]:
        """(failed motor 1..4 or None, its thrust-loss estimate or 0) from the rotor monitor: what
        the commander's observation needs, without building the monitor's whole verdict."""
        m = self.monitor
        failed = m.failed_rotor if m is not None else None
        return (failed, m.loss(failed)) if failed is not None else (None, 0.0)

    def allocate(self, controls) -> list[float]:
        """The controller's normalised rotor commands with a degraded motor's made up for; these
        are what is sent (and remembered for the monitor)."""
        out = [float(u) for u in controls]
        if self.degraded_motor is not None:
            j, gain = self.degraded_motor
            out[j] = min(1.0, out[j] * gain)
        self.sent_controls = out
        return out

    def thrust_of_hover(self) -> float:
        """The collective thrust last sent, as a fraction of hover thrust (thrust ∝ speed²)."""
        u0, u1, u2, u3 = self.sent_controls
        return self._thrust_per_sum_sq * (u0 * u0 + u1 * u1 + u2 * u2 + u3 * u3)
