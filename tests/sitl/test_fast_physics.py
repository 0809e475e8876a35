"""The compiled plant (`sitl.fast_physics`, `Plant(fast=True)`) against the Python reference
(`Plant(fast=False)`): the same states and truths to the last bit on random initial states,
commands, vehicles and environments (rotor lag or none, drag, steady wind and gusts, ground or
none), for both models, and the same downward speed taken by ground impacts."""
import math

import numpy as np
import pytest

from quadrotor.airframe import BRESCIANI
from sitl.environment import Environment, Wind
from sitl.initial import InitialCondition
from sitl.plant import Plant

TRUTH_FIELDS = ("pos_ned_m", "vel_ned_m_s", "accel_ned_m_s2", "q_ned_frd", "omega_frd_rad_s",
                "specific_force_frd_m_s2", "rotor_omega_rad_s")


def _random_case(rng):
    vehicle = BRESCIANI.replace(mass_kg=float(rng.uniform(0.8, 1.6)), motor_tau_s=float(rng.choice([0.0, 0.02, 0.05])))
    wind = Wind(tuple(rng.normal(0.0, 3.0, 3)), float(rng.choice([0.0, 1.0])), seed=int(rng.integers(100)))
    environment = Environment(ground_down_m=None if rng.random() < 0.3 else float(rng.uniform(-1.0, 0.5)),
                              drag_n_s_m=float(rng.choice([0.0, 0.1, 0.3])), wind=wind)
    a = rng.uniform(-1.0, 1.0, 6)
    initial = InitialCondition(n_m=float(rng.normal(0, 5)), e_m=float(rng.normal(0, 5)), d_m=float(rng.uniform(-20, 0)),
                               vn_m_s=float(a[0]), ve_m_s=float(a[1]), vd_m_s=float(a[2]), phi_rad=float(a[3]),
                               theta_rad=float(a[4]) * 0.8, psi_rad=float(rng.uniform(-3, 3)),
                               p_rad_s=float(a[5]), q_rad_s=float(rng.normal(0, 0.5)), r_rad_s=float(rng.normal(0, 0.5)))
    return vehicle, environment, initial, float(rng.choice([250.0, 1000.0, 1234.5]))


@pytest.mark.parametrize("model", ["rigid", "thesis"])
def test_compiled_plant_equals_the_reference_to_the_bit(model):
    rng = np.random.default_rng(11 if model == "rigid" else 12)
    for case in range(12):
        vehicle, environment, initial, physics_hz = _random_case(rng)
        ref = Plant(model, vehicle, environment, initial, physics_hz, fast=False)
        fast = Plant(model, vehicle, environment, initial, physics_hz, fast=True)
        assert fast.fast and not ref.fast
        for k in range(60):
            cmd = rng.uniform(-50.0, 1.2 * vehicle.omega_max_rad_s, 4).tolist()  # saturates sometimes
            n = int(rng.integers(1, 6))
            ref.advance(cmd, n)
            fast.advance(cmd, n)
            assert fast.x == ref.x and fast.steps == ref.steps, (case, k)
            assert fast.take_impact_dv_down() == ref.take_impact_dv_down(), (case, k)  # what the ground took
            a, b = ref.truth(), fast.truth()
            assert a.time_us == b.time_us
            for name in TRUTH_FIELDS:
                assert np.array_equal(getattr(a, name), getattr(b, name)), (case, k, name)


def test_a_degenerate_attitude_raises_in_the_compiled_plant_too():
    for fast in (False, True):
        plant = Plant("rigid", fast=fast, initial=InitialCondition(d_m=-10.0))
        plant.x[6:10] = [math.nan] * 4
        with pytest.raises(FloatingPointError):
            plant.step(1)
