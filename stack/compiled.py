"""Every numba kernel of the stack compiled (or loaded from its on-disk cache) in one go.

    python -m stack.compiled

The kernels are compiled on first use and cached next to their modules (`cache=True`, in
`__pycache__`). On a fresh checkout the first `lpv-sitl` and `lpv-autopilot` would each compile
theirs while starting, tens of seconds of CPU on two cores that a test's or a script's start-up
wait would have to absorb; `make setup` runs this once instead, so every process after it loads
the cache (about a second). Kernels: the plant (`sitl.fast_physics`, `sitl.fast_lockstep`), the
EKF (`autopilot.estimation.ekf_fast`), the rotor and IMU monitors (`autopilot.estimation.
rotor_health`, `imu_health`), the controller and the position loop (`autopilot.control.fast_kernel`,
`autopilot.control.fast_position`), the flight log's per-step topics (`autopilot.ulog.step_kernel`).
"""
from __future__ import annotations

import importlib
import sys
import time

MODULES = ("sitl.fast_physics", "sitl.fast_lockstep", "autopilot.estimation.ekf_fast",
           "autopilot.estimation.rotor_health", "autopilot.estimation.imu_health",
           "autopilot.control.fast_kernel", "autopilot.control.fast_position", "autopilot.ulog.step_kernel")


def warm_all() -> dict[str, float]:
    """Import every kernel module and run its `warm_up()` (where it has one). Returns the seconds
    each took."""
    took = {}
    for name in MODULES:
        t0 = time.perf_counter()
        module = importlib.import_module(name)
        warm = getattr(module, "warm_up", None)
        if warm is not None:
            warm()
        took[name] = time.perf_counter() - t0
    return took


def main() -> int:
    took = warm_all()
    print("compiled kernels ready: " + ", ".join(f"{k} {v:.1f} s" for k, v in took.items()), file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
