"""What the MAVSDK session scripts share (they run as subprocesses: `python tests/clients/X.py URL`,
so this is imported from their own folder): one `STEP name {json}` line per step, bounded waits,
the connection to the first autopilot."""
import json
import time

from mavsdk import ComponentType, Configuration, Mavsdk


def step(name, **values):
    print(f"STEP {name} " + json.dumps(values, default=str), flush=True)


def wait_for(what, predicate, timeout_s, poll_s=0.1):
    """`predicate()`'s first true value within `timeout_s` of wall time; else exit with `what`."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(poll_s)
    raise SystemExit(f"timed out waiting for {what}")


def connect(url: str):
    """MAVSDK as a ground station on `url`; the first autopilot it discovers (20 s)."""
    mavsdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    mavsdk.add_any_connection(url)
    system = mavsdk.first_autopilot(20.0)
    if system is None:
        raise SystemExit("no autopilot discovered")
    return mavsdk, system
