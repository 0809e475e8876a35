"""EKF2 parameters -> EkfConfig, the parameter table, and the measurement models."""
import math

import numpy as np
import pytest

from autopilot.estimation import ekf_core
from autopilot.estimation.ekf_config import EKF2_PARAMS, EkfConfig, EkfConfigError
from autopilot.estimation.ekf_models import (
    heading_model,
    quat_from_euler,
    tilt_from_accel,
    yaw_from_mag,
)
from autopilot.params.table import BY_NAME, ParamGroup
from tests.estimation import synth


def test_from_params_converts_display_units_and_keeps_defaults():
    c = EkfConfig.from_params({"EKF2_GPS_DELAY": 150.0, "EKF2_MAG_DECL": 3.0, "LPV_SCHEME": 2})
    assert c.gps_delay_s == pytest.approx(0.150)
    assert c.mag_declination_rad == pytest.approx(math.radians(3.0))
    assert c.baro_noise_m == EkfConfig().baro_noise_m


@pytest.mark.parametrize("params", [{"EKF2_GPS_DELAY": -1.0}, {"EKF2_GPS_P_GATE": math.nan}, {"EKF2_NOPE": 1.0}])
def test_from_params_refuses_bad_values(params):
    with pytest.raises(EkfConfigError):
        EkfConfig.from_params(params)


def test_every_ekf2_parameter_is_in_the_table_with_the_same_default_and_range():
    for name, (_, default, _, _, unit, lo, hi) in EKF2_PARAMS.items():
        spec = BY_NAME[name]
        assert (spec.default, spec.min, spec.max, spec.unit) == (default, lo, hi, unit)
        assert spec.group is ParamGroup.CONTROLLER


def test_alignment_recovers_roll_pitch_and_heading():
    q = synth.quat_from_euler_zyx(0.3, -0.2, 2.0)
    r = ekf_core.dcm(q)
    phi, theta = tilt_from_accel(*(r.T @ np.array([0.0, 0.0, -9.81])))
    assert (phi, theta) == pytest.approx((0.3, -0.2), abs=1e-12)
    psi = yaw_from_mag(quat_from_euler(phi, theta, 0.0), r.T @ np.array(synth.MAG_NED), math.radians(2.5))
    assert psi == pytest.approx(2.0, abs=1e-9)


def test_heading_innovation_is_the_heading_error_and_tilt_uncertainty_widens_it():
    q_true = synth.quat_from_euler_zyx(0.2, 0.1, 1.0)
    m = ekf_core.dcm(q_true).T @ np.array(synth.MAG_NED)
    q_est = ekf_core.quat_mul(ekf_core.quat_from_rotvec(np.array([0.0, 0.0, -0.05])), q_true)  # yaw 0.05 short
    innov, idx, h, var = heading_model(q_est.tolist(), m, math.radians(2.5), 0.05)
    assert innov == pytest.approx(0.05, abs=1e-9) and h == (0.0, 0.0, 1.0) and idx == (0, 1, 2)
    _, _, _, var_tilted = heading_model(q_est.tolist(), m, math.radians(2.5), 0.05, ((1e-4, 0.0), (0.0, 1e-4)))
    assert var_tilted > var
    assert heading_model(q_est.tolist(), (0.0, 0.0, 0.01), 0.0, 0.05) is None  # no horizontal field


def test_the_health_flags_are_the_or_of_the_status_flags_of_the_true_fields():
    """`EstimatorHealth.flag_bits` (plain ints, the flight log's builder) and `flags` are the
    IntFlag OR of each true field's ESTIMATOR_STATUS flags, for every combination."""
    from autopilot.estimation.interface import EstimatorHealth, StatusFlag
    meaning = (("attitude_ok", StatusFlag.ATTITUDE), ("velocity_horiz_ok", StatusFlag.VELOCITY_HORIZ),
               ("velocity_vert_ok", StatusFlag.VELOCITY_VERT),
               ("position_horiz_ok", StatusFlag.POS_HORIZ_REL | StatusFlag.PRED_POS_HORIZ_REL),
               ("global_position_ok", StatusFlag.POS_HORIZ_ABS | StatusFlag.PRED_POS_HORIZ_ABS),
               ("position_vert_ok", StatusFlag.POS_VERT_ABS), ("gps_glitch", StatusFlag.GPS_GLITCH),
               ("const_pos_mode", StatusFlag.CONST_POS_MODE))
    for bits in range(256):
        values = {name: bool(bits >> i & 1) for i, (name, _) in enumerate(meaning)}
        expected = StatusFlag(0)
        for name, flag in meaning:
            if values[name]:
                expected |= flag
        health = EstimatorHealth(**values)
        assert health.flags == expected and type(health.flags) is StatusFlag, bits
        assert health.flag_bits == int(expected) and type(health.flag_bits) is int, bits
