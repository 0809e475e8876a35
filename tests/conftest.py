"""The suite runs on two pytest-xdist workers (`-n 2 --dist loadgroup`, pyproject.toml). Tests whose
stacks run against the wall clock (real-time plants, MAVSDK and MAVProxy sessions, the rate-loop
timing script) share one group, so they run one after the other on one worker and never against
each other; lockstep and in-process tests, which do not depend on how fast the machine is, fill
the other worker.

Before the workers start, every compiled kernel is loaded (or compiled, on a fresh checkout) once
(`stack.compiled`), so that no process a test starts spends its start-up wait compiling."""
import pytest

WALL_CLOCK_FILES = {
    "tests/clients/test_mavsdk.py", "tests/clients/test_mavsdk_position.py", "tests/clients/test_mavproxy.py",
    "tests/timing/test_rate_loop_timing_script.py", "tests/stack/test_launcher.py",
    "tests/autopilot/test_process_links.py", "tests/autopilot/test_process_gcs.py",
}


def pytest_collection_modifyitems(config, items):
    root = config.rootpath
    for item in items:
        if str(item.path.relative_to(root)) in WALL_CLOCK_FILES:
            item.add_marker(pytest.mark.xdist_group("wall-clock"))


def pytest_configure(config):
    if not hasattr(config, "workerinput"):  # the controller (or a run without workers), once
        from stack.compiled import warm_all
        warm_all()
