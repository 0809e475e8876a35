"""The land detector on its own: near the ground and still, or on low thrust and still (the ground
carries the vehicle although the height estimate says otherwise), never while climbing or
descending."""
from autopilot.commander.land_detector import LandDetector
from autopilot.params.table import BY_NAME

P = {name: spec.default for name, spec in BY_NAME.items()}
MS = 1000


def flown(detector: LandDetector) -> None:
    assert detector.update(True, 2.0, 0.0, 0) == "liftoff"


def run(detector, altitude_m, climb_m_s, thrust, t0_ms, duration_ms):
    events = [detector.update(True, altitude_m, climb_m_s, (t0_ms + k) * MS, thrust) for k in range(0, duration_ms, 4)]
    return [e for e in events if e]


def test_near_the_ground_and_still_is_landed_after_the_trigger_time():
    d = LandDetector(P)
    flown(d)
    assert run(d, 0.05, 0.0, 0.9, 0, 900) == []  # LNDMC_TRIG_TIME 1 s
    assert run(d, 0.05, 0.0, 0.9, 900, 200) == ["landed"]


def test_low_thrust_and_still_is_landed_whatever_the_height_estimate_says():
    d = LandDetector(P)
    flown(d)
    assert run(d, 2.0, 0.0, 0.9, 0, 2000) == []  # a hover: not landed
    assert run(d, 2.0, -0.5, 0.1, 2000, 2000) == []  # low thrust while descending: not landed
    assert run(d, 2.0, 0.0, 0.1, 4000, 1200) == ["landed"]  # a stuck baro's 2 m, on the ground
