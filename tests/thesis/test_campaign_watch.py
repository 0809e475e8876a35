"""The flight watch ends diverged flights and flights over their wall-time budget."""
import math

import numpy as np
import pytest

from quadrotor import frames
from sitl.truth import PlantTruth
from thesis.campaign.watch import FlightWatch, RunDiverged, RunTimedOut


def truth(altitude_m=10.0, phi_rad=0.0, theta_rad=0.0, vel=(0.0, 0.0, 0.0), t_s=1.0):
    return PlantTruth(time_us=int(t_s * 1e6), pos_ned_m=np.array([3.0, -2.0, -altitude_m]), vel_ned_m_s=np.array(vel),
                      accel_ned_m_s2=np.zeros(3), q_ned_frd=frames.quat_from_euler_zyx(phi_rad, theta_rad, 0.7),
                      omega_frd_rad_s=np.zeros(3), specific_force_frd_m_s2=np.zeros(3), rotor_omega_rad_s=np.zeros(4))


class FakeClock:
    def __init__(self):
        self.now = 100.0

    def __call__(self):
        return self.now


def test_a_flying_vehicle_passes_even_steeply_tilted():
    watch = FlightWatch(budget_s=10.0)
    rng = np.random.default_rng(1)
    for _ in range(200):  # any attitude with tilt < 90 deg: cos(tilt) = cos(phi) cos(theta) > 0
        phi, theta = rng.uniform(-math.pi / 2 + 0.01, math.pi / 2 - 0.01, 2)
        watch(truth(altitude_m=rng.uniform(0.6, 50.0), phi_rad=phi, theta_rad=theta))


@pytest.mark.parametrize("phi, theta", [(math.radians(100), 0.0), (0.0, math.radians(-95)), (math.pi, 0.0),
                                        (math.radians(70), math.radians(70 + 90))])
def test_upside_down_is_divergence(phi, theta):
    with pytest.raises(RunDiverged, match="upside down"):
        FlightWatch()(truth(phi_rad=phi, theta_rad=theta))


def test_the_ground_and_non_finite_states_are_divergence():
    with pytest.raises(RunDiverged, match="hit the ground at t = 2.500 s"):
        FlightWatch()(truth(altitude_m=0.3, t_s=2.5))
    with pytest.raises(RunDiverged, match="non-finite"):
        FlightWatch()(truth(vel=(0.0, math.nan, 0.0)))


def test_the_budget_is_wall_time():
    clock = FakeClock()
    watch = FlightWatch(budget_s=5.0, clock=clock)
    clock.now += 4.9
    watch(truth())
    clock.now += 0.2
    with pytest.raises(RunTimedOut, match="5 s"):
        watch(truth(t_s=7.0))
    with pytest.raises(ValueError):
        FlightWatch(budget_s=0.0)
