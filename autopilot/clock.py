"""Vehicle time (pure: the wall clock is injected).

Lockstep: vehicle time is the plant's sensor time (`on_sensor`), rebased so it never runs
backwards (a restarted plant starts again at 0). While no sensor data arrives for longer than
the plant timeout, vehicle time runs on the wall clock from the last sensor time, so heartbeats,
streams and failsafes go on without a plant.
Real time: vehicle time is the monotonic clock since start (the deadline schedule itself is
`autopilot/timing/deadline.py`); sample times are not used to set it.

Both implement `VehicleClock`, so the shell never asks which one it has.
"""
from __future__ import annotations

from typing import Callable, Protocol


class VehicleClock(Protocol):
    def now(self, wall_us: int) -> int:
        """Vehicle time [µs] at wall time `wall_us`."""

    def on_sensor(self, sensor_time_us: int, wall_us: int) -> int:
        """A plant sample stamped `sensor_time_us` arrived at `wall_us`: the vehicle time to give it."""

    def sample_time_us(self, sensor_time_us: int, wall_us: int) -> int:
        """The vehicle time of a plant timestamp, without moving the clock (for samples such as
        HIL_GPS that do not pace the loop)."""

    def set_plant_timeout_us(self, timeout_us: int) -> None:
        """How long without samples before the clock stops following them (lockstep)."""

    def reader(self, wall_us: Callable[[], int]) -> Callable[[], int]:
        """A zero-argument `now(wall_us())`: the current vehicle time [µs]."""


class LockstepClock:
    """`now` is called several times per control step: it compares the wall time with one stored
    bound (the last sample's wall time plus the plant timeout, kept current by `on_sensor` and
    `set_plant_timeout_us`) instead of recomputing it."""

    def __init__(self, wall_us: int, plant_timeout_us: int) -> None:
        self._now_us = 0
        self._offset_us = 0
        self._last_sensor_wall_us: int | None = None
        self._follow_until_wall_us: float = float("-inf")  # no sample yet: free-running
        self._anchor_wall_us = wall_us  # wall time at which _anchor_us was vehicle time
        self._anchor_us = 0
        self._plant_timeout_us = plant_timeout_us

    @property
    def plant_timeout_us(self) -> int:
        return self._plant_timeout_us

    @plant_timeout_us.setter
    def plant_timeout_us(self, timeout_us: int) -> None:
        self._plant_timeout_us = timeout_us
        if self._last_sensor_wall_us is not None:
            self._follow_until_wall_us = self._last_sensor_wall_us + timeout_us

    def set_plant_timeout_us(self, timeout_us: int) -> None:
        self.plant_timeout_us = int(timeout_us)

    def on_sensor(self, sensor_time_us: int, wall_us: int) -> int:
        t = sensor_time_us + self._offset_us
        if t < self._now_us:
            # time would run backwards (plant restart, or free-running moved ahead): rebase
            self._offset_us += self._now_us - t
            t = self._now_us
        self._now_us = t
        self._last_sensor_wall_us = wall_us
        self._follow_until_wall_us = wall_us + self._plant_timeout_us
        self._anchor_wall_us, self._anchor_us = wall_us, t
        return t

    def sample_time_us(self, sensor_time_us: int, wall_us: int) -> int:  # noqa: ARG002
        return int(sensor_time_us) + self._offset_us

    def now(self, wall_us: int) -> int:
        # following the plant: wall_us - last sample's wall time <= plant_timeout_us
        if wall_us <= self._follow_until_wall_us:
            return self._now_us
        # free-running: no plant (yet, or any more)
        t = self._anchor_us + (wall_us - self._anchor_wall_us)
        if t > self._now_us:
            self._now_us = t
        return self._now_us

    def reader(self, wall_us: Callable[[], int]) -> Callable[[], int]:
        """`lambda: self.now(wall_us())` in one frame (the vehicle asks for its time several times
        per control step)."""
        def now_us() -> int:
            w = wall_us()
            if w <= self._follow_until_wall_us:
                return self._now_us
            return self.now(w)
        return now_us

    def now_reference(self, wall_us: int) -> int:
        """The readable `now` (tests/autopilot/test_setpoints_streams_clock.py compares the two)."""
        if self._last_sensor_wall_us is not None and wall_us - self._last_sensor_wall_us <= self.plant_timeout_us:
            return self._now_us
        self._now_us = max(self._now_us, self._anchor_us + (wall_us - self._anchor_wall_us))
        return self._now_us


class RealtimeClock:
    def __init__(self, wall_us: int) -> None:
        self._t0 = wall_us

    def now(self, wall_us: int) -> int:
        return wall_us - self._t0

    def on_sensor(self, sensor_time_us: int, wall_us: int) -> int:  # noqa: ARG002 - real time ignores it
        return self.now(wall_us)

    def sample_time_us(self, sensor_time_us: int, wall_us: int) -> int:  # noqa: ARG002
        return self.now(wall_us)

    def reader(self, wall_us: Callable[[], int]) -> Callable[[], int]:
        """`lambda: self.now(wall_us())` in one frame."""
        t0 = self._t0
        return lambda: wall_us() - t0

    def set_plant_timeout_us(self, timeout_us: int) -> None:  # noqa: ARG002 - nothing to follow
        return None
