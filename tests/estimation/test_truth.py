"""The truth source (HIL_STATE_QUATERNION) through the Estimator seam."""
import math

import numpy as np
import pytest

from autopilot.estimation.samples import SampleRejection, TruthSample
from autopilot.estimation.truth import TruthEstimator


def truth(t, q, alt=488.0, lat=47.0, lon=8.0):
    return TruthSample(t, tuple(q), (0.0, 0.0, 0.0), lat, lon, alt, (0.0, 0.0, -0.5))


def test_truth_positions_are_relative_to_the_first_sample_and_bad_samples_rejected():
    est = TruthEstimator()
    assert est.state is None and not est.health().converged
    assert est.on_truth(truth(0, [1, 0, 0, 0])) is None
    assert est.on_truth(truth(4000, [1, 0, 0, 0], alt=490.5, lat=47.0 + 1e-5)) is None
    assert est.state.pos_ned_m[2] == pytest.approx(-2.5)
    assert est.state.pos_ned_m[0] == pytest.approx(1.112, abs=1e-3)  # 1e-5 deg of latitude
    assert est.origin.alt_amsl_m == 488.0
    assert est.on_truth(truth(8000, [math.nan, 0, 0, 0])) is SampleRejection.NON_FINITE
    assert est.on_truth(truth(8000, [0.1, 0, 0, 0])) is SampleRejection.BAD_QUATERNION
    assert est.state.time_us == 4000  # the last good sample stays
    assert est.health().last_update_us == 4000 and est.health().rejected_samples == 2
    assert est.on_truth(truth(12000, [1.2, 0, 0, 0])) is None
    assert np.linalg.norm(est.state.q_ned_frd) == pytest.approx(1.0)
