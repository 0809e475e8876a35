"""The plant: a model, its coefficients, the RK4 integrator and the simulated clock.

The one place where the vector field is integrated; the in-process simulation and the
`lpv-sitl` process both drive this class. Each physics step:

1. the rotor command is held (zero-order hold) and saturated to [0, OMEGA_MAX];
2. one RK4 step of `f(t, x, u, params)` with `dt = 1 / physics_hz`;
3. the quaternion is renormalised, rotor speeds are clipped to [0, OMEGA_MAX], and the state is
   projected onto the ground (`d <= ground`, no downward speed on it: an inelastic contact). The
   downward speed the contact removes is accumulated (`take_impact_dv_down`): the impact's
   velocity change, which the accelerometer feels (`sitl.sensors.Sensors.imu`).

Time is kept as an integer step count, so `time_us` is exact and deterministic.

`fast=True` (default) runs the step and the truth read-out through the model's numba kernels
(`sitl.fast_physics`), bit-identical to the Python path (`fast=False`, the readable reference).
"""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from quadrotor import frames
from quadrotor.airframe import BRESCIANI, VehicleParams
from sitl import fast_lockstep, fast_physics
from sitl.coefficients import PlantCoefficients
from sitl.environment import CALM, Environment
from sitl.initial import InitialCondition
from sitl.integrator import rk4_step
from sitl.model import PlantModel, model_by_name
from sitl.truth import PlantTruth


class Plant:
    """A quadrotor plant integrated at a fixed physics rate.

    Parameters
    ----------
    model : "rigid" (quaternion Newton-Euler, the truth) or "thesis" (Euler-angle eq. 3.23), or a
        `PlantModel`
    vehicle : physical parameters of the plant (separate from the autopilot's, docs/conventions.md §2)
    environment : ground, drag, wind
    initial : initial condition; `reset()` returns to it
    physics_hz : integration rate [Hz]; 1e6 / physics_hz need not be an integer (time_us rounds down)
    fast : step and read the truth through the compiled kernels (same numbers as the Python path)
    """

    def __init__(
        self,
        model: str | PlantModel = "rigid",
        vehicle: VehicleParams = BRESCIANI,
        environment: Environment = CALM,
        initial: InitialCondition = InitialCondition(),
        physics_hz: float = 1000.0,
        fast: bool = True,
    ) -> None:
        if not (math.isfinite(physics_hz) and physics_hz > 0):
            raise ValueError(f"physics_hz must be positive, got {physics_hz!r}")
        self.model = model_by_name(model) if isinstance(model, str) else model
        self.vehicle = vehicle
        self.environment = environment
        self.coefficients = PlantCoefficients(vehicle, environment)
        self.initial = initial
        self.physics_hz = float(physics_hz)
        self.dt_s = 1.0 / self.physics_hz
        self._omega_max = vehicle.omega_max_rad_s
        self._ground = environment.ground_down_m
        self.fast = bool(fast and self.model.fast_steps is not None and self.model.fast_truth is not None)
        # the compiled lockstep period (`step_truth_frame`) knows the two built-in models
        truth_kernel = self.model.fast_truth
        self.frame_lane = self.fast and truth_kernel in (fast_physics.rigid_truth, fast_physics.thesis_truth)
        self._rigid = truth_kernel is fast_physics.rigid_truth
        self._no_sensor_frame = fast_lockstep.no_sensor_frame()
        if self.fast:
            fast_physics.warm_up()  # (fast_lockstep's kernel: compiled on first use, or by the lockstep server)
            self._c, self._windy, self._steady, self._gusts = fast_physics.coefficient_arrays(self.coefficients)
        self.reset()

    # -- state -----------------------------------------------------------------------------
    def reset(self, initial: InitialCondition | None = None) -> None:
        """Back to t = 0 at `initial` (default: the constructor's), rotor command = initial speed."""
        ic = initial or self.initial
        omega0 = min(max(ic.rotor_speed(self.vehicle, self._ground), 0.0), self._omega_max)
        q = frames.quat_from_euler_zyx(ic.phi_rad, ic.theta_rad, ic.psi_rad)
        self.x = self.model.from_kinematics(
            (ic.n_m, ic.e_m, ic.d_m), (ic.vn_m_s, ic.ve_m_s, ic.vd_m_s), q,
            (ic.p_rad_s, ic.q_rad_s, ic.r_rad_s), (omega0,) * 4,
        )
        self.steps = 0
        self.command = [omega0] * 4
        self._u = np.array(self.command)
        self._impact = np.zeros(1)  # downward speed removed by ground contact, for the accelerometer
        self._project_ground()

    @property
    def time_s(self) -> float:
        return self.steps / self.physics_hz

    @property
    def time_us(self) -> int:
        return int(self.steps * 1_000_000 // self.physics_hz)

    def set_command(self, rotor_omega_cmd_rad_s: Sequence[float]) -> None:
        """Hold a rotor speed command [rad/s], saturated to [0, OMEGA_MAX]; non-finite values raise."""
        if len(rotor_omega_cmd_rad_s) != 4:
            raise ValueError(f"rotor command needs 4 values, got {len(rotor_omega_cmd_rad_s)}")
        cmd = [float(c) for c in rotor_omega_cmd_rad_s]
        if not all(math.isfinite(c) for c in cmd):
            raise ValueError(f"rotor command must be finite, got {cmd!r}")
        omax = self._omega_max
        self.command = [0.0 if c < 0.0 else omax if c > omax else c for c in cmd]
        self._u = np.array(self.command)

    # -- integration -----------------------------------------------------------------------
    def step(self, n_steps: int = 1) -> None:
        """Advance `n_steps` physics steps with the held command."""
        if self.fast:
            self._step_fast(n_steps)
            return
        f, p, dt, u = self.model.f, self.coefficients, self.dt_s, self.command
        rotor = self.model.rotor
        lag = self.coefficients.rotor_lag
        normalize = self.model.normalize_attitude
        omax = self._omega_max
        ground = math.inf if self._ground is None else self._ground
        r0, r1 = rotor.start, rotor.stop
        x = self.x
        for _ in range(n_steps):
            if not lag:
                x[rotor] = u
            x = rk4_step(f, self.steps * dt, x, u, p, dt)
            normalize(x)
            rotors = x[rotor]
            if min(rotors) < 0.0 or max(rotors) > omax:
                x[r0:r1] = [0.0 if o < 0.0 else omax if o > omax else o for o in rotors]
            if x[2] >= ground:  # inelastic ground contact: no tunnelling, no bounce
                x[2] = ground
                if x[5] > 0.0:
                    self._impact[0] += x[5]
                    x[5] = 0.0
            self.steps += 1
        self.x = x

    def _step_fast(self, n_steps: int) -> None:
        x = np.array(self.x, dtype=np.float64)
        ground = math.inf if self._ground is None else self._ground
        status = self.model.fast_steps(x, self._u, self._c, self._windy, self._steady, self._gusts, self.steps,
                                       self.dt_s, n_steps, self.coefficients.rotor_lag, self._omega_max, ground,
                                       self._impact)
        if status != fast_physics.STEP_OK:  # x is the last good state
            self.steps += status
            self.x = x.tolist()
            raise FloatingPointError(f"{self.model.name} plant: attitude degenerated at step {self.steps}")
        self.steps += n_steps
        self.x = x.tolist()

    def step_truth(self, n_steps: int) -> np.ndarray:
        """`step(n_steps)`, then the truth of the new state as one array (`fast_physics.TRUTH_LAYOUT`):
        one lockstep period and the truth of the sample that closes it."""
        self.step(n_steps)
        if self.fast:
            return self.truth_values()
        t = self.truth()
        return np.concatenate([getattr(t, name) for name, _, _ in fast_physics.TRUTH_LAYOUT])

    def step_truth_frame(self, frame: bytes, omega_per_control: float, thrust_fraction, n_steps: int,
                         sensor_frame=None):
        """A lockstep period from a datagram (compiled plant only, `sitl.fast_lockstep`): if `frame`
        is exactly one valid HIL_ACTUATOR_CONTROLS frame, its rotor command (controls clipped to
        [0, 1] times `omega_per_control`, times sqrt(k) of each motor's `thrust_fraction` k) is held
        as `set_command` holds it and `step_truth(n_steps)` runs; returns (controls clipped, truth
        values). None: not such a frame, nothing changed. The same numbers as
        `HilCodec.rotor_command_from_frame` + `FailureInjector.rotor_command` + `set_command` +
        `step_truth`. `sensor_frame` = (sp, ip, io, buf) with ip[IP_BUILD] = 1: also the noiseless
        HIL_SENSOR frame of the new sample (`fast_lockstep.period`); then returns (clipped, truth
        values, its length, 0 if not built)."""
        x = np.array(self.x, dtype=np.float64)
        u = np.empty(4)
        out = np.empty(fast_physics.N_TRUTH)
        ground = math.inf if self._ground is None else self._ground
        if not self.frame_lane:
            raise RuntimeError(f"no compiled lockstep period for the {self.model.name} model")
        args = (self._rigid, frame, omega_per_control, thrust_fraction, self._omega_max, x, u, self._c, self._windy,
                self._steady, self._gusts, self.steps, self.dt_s, n_steps, self.coefficients.rotor_lag, ground,
                self._impact, (self.steps + n_steps) / self.physics_hz, self.vehicle.gravity_m_s2, out)
        r = fast_lockstep.period(*args, *(self._no_sensor_frame if sensor_frame is None else sensor_frame))
        if r >= 0:
            self._u = u
            self.command = u.tolist()
            self.steps += n_steps
            self.x = x.tolist()
            return (r & 15, out) if sensor_frame is None else (r & 15, out, r >> 4)
        if r == fast_lockstep.NOT_A_FRAME:
            return None
        if r == fast_lockstep.NOT_FINITE:  # as set_command: raise, nothing held
            raise ValueError("rotor command must be finite")
        self._u = u
        self.command = u.tolist()
        self.steps += fast_lockstep.DEGENERATE - r
        self.x = x.tolist()
        raise FloatingPointError(f"{self.model.name} plant: attitude degenerated at step {self.steps}")

    def take_impact_dv_down(self) -> float:
        """The downward speed [m/s] ground contacts removed since the last call (then zeroed)."""
        dv = float(self._impact[0])
        self._impact[0] = 0.0
        return dv

    def advance(self, rotor_omega_cmd_rad_s: Sequence[float], n_steps: int) -> None:
        """`set_command` then `step(n_steps)`: one control period of a zero-order-hold controller."""
        self.set_command(rotor_omega_cmd_rad_s)
        self.step(n_steps)

    def _project_ground(self) -> None:
        g = self._ground
        x = self.x
        if g is not None and x[2] >= g:
            x[2] = g
            if x[5] > 0.0:
                x[5] = 0.0

    # -- outputs ---------------------------------------------------------------------------
    def derivative(self) -> list[float]:
        """f(t, x, u) at the current state and held command."""
        u = self.command
        x = list(self.x)
        if not self.coefficients.rotor_lag:
            x[self.model.rotor] = u
        return self.model.f(self.time_s, x, u, self.coefficients)

    def truth(self) -> PlantTruth:
        """The true state now, with the acceleration of the current command."""
        if self.fast:
            v = self.truth_values()
            return PlantTruth(self.time_us, v[0:3], v[3:6], v[6:9], v[9:13], v[13:16], v[16:19], v[19:23])
        pos, vel, q, omega, rotor = self.model.kinematics(self.x)
        dx = self.derivative()
        acc = dx[3:6]
        g = self.vehicle.gravity_m_s2
        qw, qx, qy, qz = q
        # R^T (a - g e3), R = dcm_frd_to_ned(q)
        fn, fe, fd = acc[0], acc[1], acc[2] - g
        sf = (
            (1 - 2 * (qy * qy + qz * qz)) * fn + 2 * (qx * qy + qw * qz) * fe + 2 * (qx * qz - qw * qy) * fd,
            2 * (qx * qy - qw * qz) * fn + (1 - 2 * (qx * qx + qz * qz)) * fe + 2 * (qy * qz + qw * qx) * fd,
            2 * (qx * qz + qw * qy) * fn + 2 * (qy * qz - qw * qx) * fe + (1 - 2 * (qx * qx + qy * qy)) * fd,
        )
        return PlantTruth(
            time_us=self.time_us,
            pos_ned_m=np.array(pos),
            vel_ned_m_s=np.array(vel),
            accel_ned_m_s2=np.array(acc),
            q_ned_frd=np.array(q),
            omega_frd_rad_s=np.array(omega),
            specific_force_frd_m_s2=np.array(sf),
            rotor_omega_rad_s=np.array(rotor),
        )


    def truth_values(self) -> np.ndarray:
        """`truth()` as one float64 array in `fast_physics.TRUTH_LAYOUT` (compiled path only)."""
        out = np.empty(fast_physics.N_TRUTH)
        self.model.fast_truth(np.array(self.x, dtype=np.float64), self._u, self.time_s, self._c, self._windy,
                              self._steady, self._gusts, self.coefficients.rotor_lag, self.vehicle.gravity_m_s2, out)
        return out


def substeps_per_period(physics_hz: float, control_hz: float) -> int:
    """physics_hz / control_hz, which must be a positive integer."""
    if not (math.isfinite(control_hz) and control_hz > 0):
        raise ValueError(f"control_hz must be positive, got {control_hz!r}")
    ratio = physics_hz / control_hz
    n = int(round(ratio))
    if n < 1 or abs(ratio - n) > 1e-9 * ratio:
        raise ValueError(f"physics rate {physics_hz} Hz is not an integer multiple of the control rate {control_hz} Hz")
    return n
