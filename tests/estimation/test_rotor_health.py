"""The rotor monitor on in-process flights: every single-rotor loss found (the right rotor, within
a fraction of a second, before the vehicle tips over), and no alarm from noise, wind, gusts or a
model that is wrong in mass, inertia or thrust coefficient."""
import math

import pytest

from autopilot.estimation.rotor_health import RotorMonitor
from px4.failure import FailureRequest, FailureType, FailureUnit
from quadrotor.airframe import BRESCIANI
from tests.estimation.failure_flight import RATE_HZ, fly

pytestmark = pytest.mark.solver  # the packaged design (cached; synthesised if missing)


def run(monitor_after_s=None, **kw):
    monitor = RotorMonitor(BRESCIANI, 1.0 / RATE_HZ)
    monitor.reset((BRESCIANI.hover_omega_rad_s,) * 4)
    worst_residual, found = 0.0, None
    for step in fly(**kw):
        h = monitor.update(step.command_rad_s, step.imu.gyro_frd_rad_s, step.imu.accel_frd_m_s2)
        worst_residual = max(worst_residual, h.residual)
        if h.failed_rotor is not None and found is None:
            found = (step.t_s, h.failed_rotor, h.loss[h.failed_rotor - 1], step.tilt_deg)
            if monitor_after_s is None:
                break
    return found, worst_residual


@pytest.mark.parametrize("rotor", [1, 2, 3, 4])
def test_a_rotor_that_stops_is_found_before_the_vehicle_tips(rotor):
    found, _ = run(duration_s=4.0, failure=FailureRequest(FailureUnit.SYSTEM_MOTOR, FailureType.OFF, rotor))
    assert found is not None
    t, which, loss, tilt = found
    assert which == rotor and loss > 0.8 and t - 3.0 < 0.3 and tilt < 45.0


def test_half_thrust_is_found_and_estimated():
    found, _ = run(duration_s=4.0, failure=FailureRequest(FailureUnit.SYSTEM_MOTOR, FailureType.WRONG, 3, 0.5))
    assert found is not None
    t, which, loss, _ = found
    assert which == 3 and loss == pytest.approx(0.5, abs=0.15) and t - 3.0 < 0.4


@pytest.mark.parametrize("mismatch", [dict(mass_kg=1.2), dict(ixx_kg_m2=0.0081 * 1.3, iyy_kg_m2=0.0081 * 1.3),
                                      dict(thrust_coeff_n_s2=5.42e-5 * 0.85)], ids=["mass+20%", "inertia+30%", "b-15%"])
def test_no_alarm_from_noise_wind_and_a_wrong_model(mismatch):
    found, worst = run(monitor_after_s=0, duration_s=12.0, plant_vehicle=BRESCIANI.replace(**mismatch))
    assert found is None
    assert worst < 0.5  # a stopped rotor gives a residual of about 1 and more


def test_non_finite_inputs_leave_the_verdict():
    m = RotorMonitor(BRESCIANI, 1.0 / RATE_HZ)
    before = m.update((400.0,) * 4, (0.0, 0.0, 0.0), (0.0, 0.0, -9.81))
    assert m.update((math.nan,) * 4, (0.0, 0.0, 0.0), (0.0, 0.0, -9.81)) is before
    assert m.update((400.0,) * 4, (math.inf, 0.0, 0.0), (0.0, 0.0, -9.81)) is before
    with pytest.raises(ValueError):
        RotorMonitor(BRESCIANI, 0.0)
