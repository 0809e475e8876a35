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

`ImuMonitor` is the per-sample form, compiled with numba (`_imu_step`, the state of both sensors
in one float64 array): a running count of the jumps among the last GARBAGE_WINDOW steps (a ring of
their flags: one in, the oldest out, per sample) instead of the flags summed at every sample, the
number of the last shock instead of the steps searched, a window of identical readings known to
have no spread without searching it, and stillness judged only when the gyro repeats itself; the
equality of a reading with the previous one stays Python's (decided in the shell).
`ImuMonitorReference` is the readable form that sums and searches the windows. A test runs both on
random sample sequences and flights (tests/estimation/test_imu_health_fast.py).
"""
from __future__ import annotations

import enum
import math
from collections import deque
from dataclasses import dataclass

import numpy as np
from numba import njit

from autopilot.estimation.kernel_entry import entry_point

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


# the per-sample form's state: one float64 array, a block per sensor (gyro at 0, accelerometer at
# _SENSOR), the counters as floats (exact far beyond any flight's sample count)
_FAULT = 0  # 0 good, else _FAULT_CODES
_MISSING = 1  # samples in a row without the sensor
_COUNT = 2  # readings in the window (0.._W)
_HEAD = 3  # the window slot the next reading goes to
_STEP = 4  # steps between readings so far (their numbers)
_JUMPS = 5  # jumps among the last GARBAGE_WINDOW steps
_SHOCK_AT = 6  # the number of the last step that was a shock since the window was cleared (_NO_SHOCK: none)
_GOOD = 7  # good judgements in a row while faulty
_RUN = 8  # consecutive readings equal to the previous one
_JUMP_RING = 9  # GARBAGE_WINDOW slots: whether step n was a jump, at slot n % GARBAGE_WINDOW
_WINDOW = _JUMP_RING + GARBAGE_WINDOW  # STUCK_SAMPLES readings x 3, a ring
_JUMP_LIMIT = _WINDOW + 3 * STUCK_SAMPLES  # a step beyond this is a jump
_SHOCK_LIMIT = _JUMP_LIMIT + 1  # a step beyond this is a shock
_TWO = _JUMP_LIMIT + 2  # 2.0 (the squares' exponent, known only at run time: see _step_size)
_SENSOR = _JUMP_LIMIT + 3
_NO_SHOCK = -1e300
_FAULT_CODES = (None, ImuFault.OFF, ImuFault.STUCK, ImuFault.GARBAGE)


@njit(cache=True)
def _sensor_add(s, b, present, x0, x1, x2, same):
    """One reading (or its absence) into sensor block `b`; `same`: equal to the previous reading
    (Python's tuple equality, decided by the caller)."""
    if not present:
        s[b + _MISSING] += 1.0
        s[b + _COUNT] = 0.0  # the window cleared, and the shocks in it
        s[b + _SHOCK_AT] = _NO_SHOCK
        s[b + _RUN] = 0.0
        return
    s[b + _MISSING] = 0.0
    head = int(s[b + _HEAD])
    if s[b + _COUNT] > 0.0:
        last = b + _WINDOW + 3 * ((head - 1) % STUCK_SAMPLES)
        n = s[b + _STEP] + 1.0
        s[b + _STEP] = n
        s[b + _RUN] = s[b + _RUN] + 1.0 if same else 0.0
        # the reading's step as the Python form computes it: the squares through the C library's
        # pow with a run-time exponent (x ** 2 and x * x differ in the last bit for some x)
        two = s[b + _TWO]
        d = math.sqrt((x0 - s[last]) ** two + (x1 - s[last + 1]) ** two + (x2 - s[last + 2]) ** two)
        slot = b + _JUMP_RING + int(n) % GARBAGE_WINDOW  # held step n - GARBAGE_WINDOW's flag
        jump = 0.0 if d <= s[b + _JUMP_LIMIT] else 1.0  # NaN counts as a jump
        s[b + _JUMPS] += jump - s[slot]
        s[slot] = jump
        if not d <= s[b + _SHOCK_LIMIT]:
            s[b + _SHOCK_AT] = n
    w = b + _WINDOW + 3 * head
    s[w], s[w + 1], s[w + 2] = x0, x1, x2
    s[b + _HEAD] = (head + 1) % STUCK_SAMPLES
    if s[b + _COUNT] < STUCK_SAMPLES:
        s[b + _COUNT] += 1.0


@njit(cache=True)
def _sensor_moving(s, b, spread):
    """`_SensorWatch.moving`: the readings changed by more than `spread` in the window, smoothly
    (no shock among its steps; then every reading in it is finite and max - min is exact)."""
    if s[b + _SHOCK_AT] > s[b + _STEP] - STUCK_SAMPLES:
        return False
    count = int(s[b + _COUNT])
    if s[b + _RUN] >= count - 1:  # every reading in the window the same: no spread
        return False
    widest = -math.inf
    for i in range(3):
        lo = hi = s[b + _WINDOW + i]
        for j in range(1, count):
            x = s[b + _WINDOW + 3 * j + i]
            lo = min(lo, x)
            hi = max(hi, x)
        widest = max(widest, hi - lo)
    return widest > spread


@njit(cache=True)
def _sensor_judge(s, b, stuck):
    """`_SensorWatch.judge` where there is something to judge (`quiet`: it would change nothing
    and say good). Returns the fault code."""
    quiet = s[b + _FAULT] == 0.0 and s[b + _MISSING] < OFF_SAMPLES and s[b + _JUMPS] < GARBAGE_JUMPS
    if quiet and not stuck:
        return 0
    fault = 0.0
    if s[b + _MISSING] >= OFF_SAMPLES:
        fault = 1.0
    elif stuck:
        fault = 2.0
    elif s[b + _JUMPS] >= GARBAGE_JUMPS:
        fault = 3.0
    if fault != 0.0:
        s[b + _FAULT], s[b + _GOOD] = fault, 0.0
    elif s[b + _FAULT] != 0.0:
        s[b + _GOOD] += 1.0
        if s[b + _GOOD] >= RECOVER_SAMPLES:
            s[b + _FAULT] = 0.0
    return int(s[b + _FAULT])


@njit("int64(float64[::1], boolean, float64, float64, float64, boolean, boolean, float64, float64, float64, boolean)",
      cache=True)
def _imu_step(s, accel_present, a0, a1, a2, accel_same, gyro_present, g0, g1, g2, gyro_same):
    """One HIL_SENSOR into the state `s`: the verdict as 4 * gyro fault code + accel fault code."""
    g, a = 0, _SENSOR
    _sensor_add(s, g, gyro_present, g0, g1, g2, gyro_same)
    _sensor_add(s, a, accel_present, a0, a1, a2, accel_same)
    gyro_stuck = False
    if s[g + _RUN] >= STUCK_SAMPLES - 1:  # a full window of one reading: stuck unless still or not moving
        last = g + _WINDOW + 3 * ((int(s[g + _HEAD]) - 1) % STUCK_SAMPLES)
        x, y, z = s[last], s[last + 1], s[last + 2]
        still = math.sqrt(x * x + y * y + z * z) < GYRO_STILL_RAD_S
        gyro_stuck = not still and _sensor_moving(s, a, ACCEL_MOTION_M_S2)
    accel_stuck = s[a + _RUN] >= STUCK_SAMPLES - 1 and _sensor_moving(s, g, GYRO_MOTION_RAD_S)
    return 4 * _sensor_judge(s, g, gyro_stuck) + _sensor_judge(s, a, accel_stuck)


_imu_step_entry = entry_point(_imu_step)


def warm_up() -> None:
    """Compile (or load from the cache) the per-sample kernel (stack/compiled.py)."""
    ImuMonitor().update(True, (0.0, 0.0, -9.8), True, (0.0, 0.0, 0.0))


class ImuMonitor:
    """The per-sample form (module docstring), compiled (`_imu_step`). Equality of a reading with
    the previous one stays Python's (tuple equality: a NaN held in the same object equals itself)."""

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        s = np.zeros(2 * _SENSOR)
        for b, jump, shock in ((0, GYRO_JUMP_RAD_S, GYRO_SHOCK_RAD_S), (_SENSOR, ACCEL_JUMP_M_S2, ACCEL_SHOCK_M_S2)):
            s[b + _SHOCK_AT] = _NO_SHOCK
            s[b + _JUMP_LIMIT], s[b + _SHOCK_LIMIT], s[b + _TWO] = jump, shock, 2.0
        self._s = s
        self._gyro_last: tuple | None = None  # the last reading of each (None: the window is empty)
        self._accel_last: tuple | None = None
        self._code = 0
        self.health = ImuHealth()

    def update(self, accel_present: bool, accel_frd_m_s2, gyro_present: bool, gyro_frd_rad_s) -> ImuHealth:
        gx, gy, gz = gyro_frd_rad_s
        gx, gy, gz = g = (float(gx), float(gy), float(gz))
        ax, ay, az = accel_frd_m_s2
        ax, ay, az = a = (float(ax), float(ay), float(az))
        gyro_same, accel_same = g == self._gyro_last, a == self._accel_last
        self._gyro_last = g if gyro_present else None
        self._accel_last = a if accel_present else None
        # the flags as their truth values (the entry point takes any object for a boolean, as `if` does)
        code = _imu_step_entry(self._s, accel_present, ax, ay, az, accel_same, gyro_present, gx, gy, gz, gyro_same)
        if code != self._code:
            self._code = code
            self.health = ImuHealth(_FAULT_CODES[code >> 2], _FAULT_CODES[code & 3])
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
