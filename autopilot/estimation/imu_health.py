"""IMU failure detection: a gyro or accelerometer that is off, stuck or producing garbage
(docs/safety.md, "Sensor failures").

The vehicle has one IMU, so a failed IMU cannot be voted out (PX4 votes between several); what can
be done is to see it and stop flying on it. Per sensor, on every HIL_SENSOR:

- **off**: the sample's `fields_updated` lacks the sensor's group for `OFF_SAMPLES` samples in a row;
- **stuck**: the same reading, bit for bit, for `STUCK_SAMPLES` samples in a row while the other
  sensor's readings change (accelerometer spread over those samples above `ACCEL_MOTION_M_S2` for
  the gyro, gyro spread above `GYRO_MOTION_RAD_S` for the accelerometer): a noiseless simulated
  IMU repeats itself at rest and in a converged hover, both sensors at once; a stuck sensor
  repeats itself while the other one still moves. A gyro reading below `GYRO_STILL_RAD_S` is not
  taken for stuck: a noiseless simulated gyro reads (nearly) zero, bit for bit the same, whenever
  the vehicle does not rotate, e.g. in a straight climb or descent while the accelerometer changes;
  no real gyro resolves such a rate (a stuck gyro holds its last reading, which has noise or
  motion in it). Nor is a sensor stuck while the other one's spread is
  a shock (a step above `ACCEL_SHOCK_M_S2` / `GYRO_SHOCK_RAD_S` between two samples in the
  window, as at touchdown): the shock says nothing about rotation;
- **garbage**: at least `GARBAGE_JUMPS` jumps between consecutive samples larger than a rigid
  quadrotor can produce (`GYRO_JUMP_RAD_S`, `ACCEL_JUMP_M_S2` per sample) within the last
  `GARBAGE_WINDOW` samples (a touchdown shock is two jumps, a bounce two more; garbage jumps at
  nearly every sample).

A sensor that has been good for `RECOVER_SAMPLES` samples is good again. A wrong (biased) sensor
is not detected here: the EKF estimates the bias. Pure: per-sample values in, `ImuHealth` out.

`ImuMonitor` keeps only the jumps and shocks still in their windows (their step numbers: one in,
the oldest out, per sample) instead of a flag per step summed at every sample, knows a window of
identical readings has no spread without searching it, and judges stillness only when the gyro
repeats itself; `ImuMonitorReference` is the readable form that sums and searches the windows. A
test runs both on random sample sequences and flights (tests/estimation/test_imu_health_fast.py).
"""
from __future__ import annotations

import enum
import math
from collections import deque
from dataclasses import dataclass

OFF_SAMPLES = 5
STUCK_SAMPLES = 25  # 0.1 s at 250 Hz
ACCEL_MOTION_M_S2 = 0.01  # a BMI088's noise alone spreads 25 samples over ~0.08 m/s^2
GYRO_MOTION_RAD_S = 0.001  # and ~0.01 rad/s
ACCEL_SHOCK_M_S2 = 20.0  # a step between two samples this large is an impact, not motion
GYRO_SHOCK_RAD_S = 2.0
GYRO_STILL_RAD_S = 1e-6  # far below a MEMS gyro's resolution (~1e-3 rad/s per LSB)
GARBAGE_JUMPS = 6  # a touchdown is two (into the shock and out of it); a hard one with a bounce four
GARBAGE_WINDOW = 25
GYRO_JUMP_RAD_S = 10.0  # 2500 rad/s^2 over a 4 ms sample: beyond any rotor torque
ACCEL_JUMP_M_S2 = 100.0  # ~10 g in one sample
RECOVER_SAMPLES = 250


class ImuFault(enum.Enum):
    OFF = "off"
    STUCK = "stuck"
    GARBAGE = "garbage"


@dataclass(frozen=True)
class ImuHealth:
    gyro: ImuFault | None = None
    accel: ImuFault | None = None

    @property
    def ok(self) -> bool:
        return self.gyro is None and self.accel is None

    def describe(self) -> str:
        parts = [f"{name} {fault.value}" for name, fault in (("gyro", self.gyro), ("accel", self.accel)) if fault]
        return ", ".join(parts) or "ok"


class _SensorWatch:
    """One sensor's recent readings, its jumps and shocks, and its verdict.

    `jump`: a step between two readings beyond this is a jump (garbage); `shock`: a step beyond
    this is a shock (the readings' change says nothing about motion; `moving`). The steps are
    numbered; only the numbers of the jumps and shocks are kept, as long as they are in their
    window (the last GARBAGE_WINDOW steps; the last STUCK_SAMPLES steps since a missing sample)."""

    def __init__(self, jump: float, shock: float) -> None:
        self._jump, self._shock = jump, shock
        self.fault: ImuFault | None = None
        self._missing = 0
        self.window: deque[tuple[float, float, float]] = deque(maxlen=STUCK_SAMPLES)
        self._steps = 0  # steps between readings so far
        self._jumps: deque[int] = deque()  # the numbers of the steps that were jumps, in the window
        self._shocks: deque[int] = deque()  # and of those that were shocks
        self._good = 0
        self._run = 0  # consecutive readings equal to the previous one

    def add(self, present: bool, value: tuple[float, float, float]) -> None:
        if not present:
            self._missing += 1
            self.window.clear()
            self._shocks.clear()
            self._run = 0
            return
        self._missing = 0
        w = self.window
        if w:
            last = w[-1]
            n = self._steps = self._steps + 1
            if value == last:
                self._run += 1
            else:
                self._run = 0
            x0, x1, x2 = value
            y0, y1, y2 = last
            d = math.sqrt((x0 - y0) ** 2 + (x1 - y1) ** 2 + (x2 - y2) ** 2)
            if not d <= self._jump:  # NaN counts as a jump
                self._jumps.append(n)
            if not d <= self._shock:
                self._shocks.append(n)
            jumps, shocks = self._jumps, self._shocks
            if jumps and jumps[0] <= n - GARBAGE_WINDOW:
                jumps.popleft()
            if shocks and shocks[0] <= n - STUCK_SAMPLES:
                shocks.popleft()
        w.append(value)

    def identical(self) -> bool:
        return self._run >= STUCK_SAMPLES - 1

    def moving(self, spread: float) -> bool:
        """Whether the readings changed by more than `spread` in the window, smoothly (no step
        above the shock, and no NaN)."""
        if self._shocks:
            return False
        if self._run >= len(self.window) - 1:  # every reading in the window the same: no spread
            return False
        return self.spread() > spread

    def spread(self) -> float:
        w = self.window
        if len(w) < 2:
            return 0.0
        return max(max(v[i] for v in w) - min(v[i] for v in w) for i in range(3))

    def quiet(self) -> bool:
        """Good, present and without garbage: `judge(False)` would change nothing and say None."""
        return self.fault is None and self._missing < OFF_SAMPLES and len(self._jumps) < GARBAGE_JUMPS

    def judge(self, stuck: bool) -> ImuFault | None:
        fault = None
        if self._missing >= OFF_SAMPLES:
            fault = ImuFault.OFF
        elif stuck:
            fault = ImuFault.STUCK
        elif len(self._jumps) >= GARBAGE_JUMPS:
            fault = ImuFault.GARBAGE
        if fault is not None:
            self.fault, self._good = fault, 0
        elif self.fault is not None:
            self._good += 1
            if self._good >= RECOVER_SAMPLES:
                self.fault = None
        return self.fault


class ImuMonitor:
    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        self._gyro = _SensorWatch(GYRO_JUMP_RAD_S, GYRO_SHOCK_RAD_S)
        self._accel = _SensorWatch(ACCEL_JUMP_M_S2, ACCEL_SHOCK_M_S2)
        self.health = ImuHealth()

    def update(self, accel_present: bool, accel_frd_m_s2, gyro_present: bool, gyro_frd_rad_s) -> ImuHealth:
        gw, aw = self._gyro, self._accel
        x, y, z = gyro_frd_rad_s
        gw.add(gyro_present, (float(x), float(y), float(z)))
        x, y, z = accel_frd_m_s2
        aw.add(accel_present, (float(x), float(y), float(z)))
        gyro_stuck = False
        if gw.identical():  # a full window of one reading: stuck unless still or the vehicle is not moving
            x, y, z = gw.window[-1]
            still = math.sqrt(x * x + y * y + z * z) < GYRO_STILL_RAD_S
            gyro_stuck = not still and aw.moving(ACCEL_MOTION_M_S2)
        accel_stuck = aw.identical() and gw.moving(GYRO_MOTION_RAD_S)
        # judged only when there is something to judge (`quiet`: judge(False) would change nothing)
        g = gw.judge(gyro_stuck) if gyro_stuck or not gw.quiet() else None
        a = aw.judge(accel_stuck) if accel_stuck or not aw.quiet() else None
        h = self.health
        if g is not h.gyro or a is not h.accel:
            self.health = ImuHealth(g, a)
        return self.health


class _SensorWatchReference:
    """One sensor's recent readings and its verdict (the readable form: the windows summed and
    searched at every sample)."""

    def __init__(self, jump: float) -> None:
        self._jump = jump
        self.fault: ImuFault | None = None
        self._missing = 0
        self.window: deque[tuple[float, float, float]] = deque(maxlen=STUCK_SAMPLES)
        self._jumps: deque[bool] = deque(maxlen=GARBAGE_WINDOW)
        self._steps: deque[float] = deque(maxlen=STUCK_SAMPLES)  # step sizes between the window's readings
        self._good = 0
        self._run = 0  # consecutive readings equal to the previous one

    def add(self, present: bool, value: tuple[float, float, float]) -> None:
        if not present:
            self._missing += 1
            self.window.clear()
            self._steps.clear()
            self._run = 0
            return
        self._missing = 0
        if self.window:
            last = self.window[-1]
            self._run = self._run + 1 if value == last else 0
            d = math.sqrt(sum((a - b) ** 2 for a, b in zip(value, last)))
            self._jumps.append(not d <= self._jump)  # NaN counts as a jump
            self._steps.append(d)
        self.window.append(value)

    def identical(self) -> bool:
        return self._run >= STUCK_SAMPLES - 1

    def moving(self, spread: float, shock: float) -> bool:
        """Whether the readings changed by more than `spread` in the window, smoothly (no step
        above `shock`, and no NaN)."""
        return self.spread() > spread and all(d <= shock for d in self._steps)

    def spread(self) -> float:
        w = self.window
        if len(w) < 2:
            return 0.0
        return max(max(v[i] for v in w) - min(v[i] for v in w) for i in range(3))

    def judge(self, stuck: bool) -> ImuFault | None:
        fault = None
        if self._missing >= OFF_SAMPLES:
            fault = ImuFault.OFF
        elif stuck:
            fault = ImuFault.STUCK
        elif sum(self._jumps) >= GARBAGE_JUMPS:
            fault = ImuFault.GARBAGE
        if fault is not None:
            self.fault, self._good = fault, 0
        elif self.fault is not None:
            self._good += 1
            if self._good >= RECOVER_SAMPLES:
                self.fault = None
        return self.fault


class ImuMonitorReference:
    """The readable form of `ImuMonitor` (same verdicts at the same samples)."""

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        self._gyro = _SensorWatchReference(GYRO_JUMP_RAD_S)
        self._accel = _SensorWatchReference(ACCEL_JUMP_M_S2)
        self.health = ImuHealth()

    def update(self, accel_present: bool, accel_frd_m_s2, gyro_present: bool, gyro_frd_rad_s) -> ImuHealth:
        gw, aw = self._gyro, self._accel
        gw.add(gyro_present, tuple(float(v) for v in gyro_frd_rad_s))
        aw.add(accel_present, tuple(float(v) for v in accel_frd_m_s2))
        still = math.sqrt(sum(v * v for v in gw.window[-1])) < GYRO_STILL_RAD_S if gw.window else True
        g = gw.judge(gw.identical() and not still and aw.moving(ACCEL_MOTION_M_S2, ACCEL_SHOCK_M_S2))
        a = aw.judge(aw.identical() and gw.moving(GYRO_MOTION_RAD_S, GYRO_SHOCK_RAD_S))
        if (g, a) != (self.health.gyro, self.health.accel):
            self.health = ImuHealth(g, a)
        return self.health
