"""Vehicle time (pure: the wall clock is injected).

Lockstep: vehicle time is the plant's sensor time (`on_sensor`), rebased so it never runs
backwards (a restarted plant starts again at 0). While no sensor data arrives for longer than
the plant timeout, vehicle time runs on the wall clock from the last sensor time, so heartbeats,
streams and failsafes go on without a plant.
Real time: vehicle time is the monotonic clock since start (the deadline schedule itself is
`autopilot/timing/deadline.py`).
"""
from __future__ import annotations



class LockstepClock:
    def __init__(self, wall_us: int, plant_timeout_us: int) -> None:
        self._now_us = 0
        self._offset_us = 0
        self._last_sensor_wall_us: int | None = None
        self._anchor_wall_us = wall_us  # wall time at which _anchor_us was vehicle time
        self._anchor_us = 0
        self.plant_timeout_us = plant_timeout_us
        self.sensor_driven = False

    def on_sensor(self, sensor_time_us: int, wall_us: int) -> int:
        t = sensor_time_us + self._offset_us
        if t < self._now_us:
            # time would run backwards (plant restart, or free-running moved ahead): rebase
            self._offset_us += self._now_us - t
            t = self._now_us
        self._now_us = t
        self._last_sensor_wall_us = wall_us
        self._anchor_wall_us, self._anchor_us = wall_us, t
        self.sensor_driven = True
        return t

    def now(self, wall_us: int) -> int:
        if self._last_sensor_wall_us is not None and wall_us - self._last_sensor_wall_us <= self.plant_timeout_us:
            return self._now_us
        # free-running: no plant (yet, or any more)
        self.sensor_driven = False
        self._now_us = max(self._now_us, self._anchor_us + (wall_us - self._anchor_wall_us))
        return self._now_us


class RealtimeClock:
    def __init__(self, wall_us: int) -> None:
        self._t0 = wall_us

    def now(self, wall_us: int) -> int:
        return wall_us - self._t0
