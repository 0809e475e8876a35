"""One campaign run in process: the hooks it uses in thesis.run / thesis.sensor_flight, and its
row for a good flight, a diverged one, one over its budget and one that raises."""
import dataclasses
import math
import re

import pytest

from autopilot.lpv.options import DesignOptions
from quadrotor.airframe import BRESCIANI
from thesis.campaign.runner import RunOptions, execute_run, load_design
from thesis.campaign.spec import RunSpec
from thesis.campaign.table import COLUMN_NAMES, METRIC_NAMES, metric_values
from thesis.run import run_scenario
from thesis.scenario import thesis_scenario
from thesis.sensor_flight import SensorFlightOptions, fly_on_ekf

SHORT_S = 3.0


@pytest.fixture(scope="module")
def design():
    return load_design()  # the product's default design, what a campaign flies by default


def short(n, duration_s=SHORT_S):
    return dataclasses.replace(thesis_scenario(n), duration_s=duration_s)


def test_run_scenario_flies_in_the_given_wind(design):
    calm = run_scenario(short(1), 1, design)
    windy = run_scenario(short(1), 1, design, environment=RunSpec(1, 1, wind_ned_m_s=(6.0, 0.0, 0.0)).environment())
    drift_calm = calm.log.pos_ned_m[-1, 0] - calm.log.pos_ned_m[0, 0]
    drift_windy = windy.log.pos_ned_m[-1, 0] - windy.log.pos_ned_m[0, 0]
    assert drift_windy - drift_calm > 0.5  # blown north (attitude control only: nothing holds the position)


def test_a_watch_sees_every_control_period_and_its_exception_ends_the_flight(design):
    seen = []
    run_scenario(short(1, 1.0), 1, design, watch=lambda truth: seen.append(truth.time_us))
    assert seen == [round(k * 4000) for k in range(250)]

    class Stop(Exception):
        pass

    def stop_at_half_a_second(truth):
        if truth.time_us >= 500_000:
            raise Stop

    with pytest.raises(Stop):
        run_scenario(short(1), 1, design, watch=stop_at_half_a_second)


def test_the_ekf_flight_takes_a_watch_and_a_controller_model_apart_from_the_plant(design):
    options = SensorFlightOptions(warmup_s=3.0, noise="none")
    heavy = BRESCIANI.replace(mass_kg=1.3)
    seen = []
    same = fly_on_ekf(short(1, 1.0), 1, design, options, vehicle=heavy, watch=lambda t: seen.append(t.time_us))
    nominal = fly_on_ekf(short(1, 1.0), 1, design, options, vehicle=heavy, controller_vehicle=BRESCIANI)
    assert len(seen) == len(same.log) == 250
    # a controller that knows the plant is heavier commands more thrust from the first step on
    assert same.log.rotor_omega_cmd_rad_s[:5].mean() > nominal.log.rotor_omega_cmd_rad_s[:5].mean() + 5.0


def test_a_good_run_row_is_the_direct_run(design):
    spec = RunSpec(2, 3, mass_scale=1.2, tau_scale=1.5, gust_std_m_s=0.5, seed=2, duration_s=SHORT_S)
    row = execute_run(spec)
    assert list(row) == list(COLUMN_NAMES) and row["status"] == "ok" and not row["failed"]
    direct = run_scenario(short(2), 3, design, plant_vehicle=BRESCIANI.replace(mass_kg=1.2, motor_tau_s=0.03),
                          environment=spec.environment())
    expected = metric_values(direct.metrics.as_report())
    for name in METRIC_NAMES:
        assert row[name] == pytest.approx(expected[name], rel=1e-12, abs=1e-12), name
    assert row["wall_time_s"] > 0 and math.isnan(row["est_att_rms_deg"])


def test_the_thesis_design_row_is_the_direct_run_on_the_thesis_design(design):
    spec = RunSpec(1, 2, design="thesis", mass_scale=1.2, duration_s=SHORT_S)
    row = execute_run(spec)
    assert row["status"] == "ok" and (row["design"], row["box"]) == ("thesis", "thesis")
    thesis = load_design("thesis")
    assert thesis.box.name == "thesis" and thesis.options == DesignOptions.thesis()
    plant = BRESCIANI.replace(mass_kg=1.2)
    on_thesis = metric_values(run_scenario(short(1), 2, thesis, plant_vehicle=plant).metrics.as_report())
    on_default = metric_values(run_scenario(short(1), 2, design, plant_vehicle=plant).metrics.as_report())
    for name in METRIC_NAMES:
        assert row[name] == pytest.approx(on_thesis[name], rel=1e-12, abs=1e-12), name
    # the two designs fly differently, so the row above really is the thesis design's
    assert any(on_thesis[n] != pytest.approx(on_default[n], rel=1e-6) for n in METRIC_NAMES if math.isfinite(on_thesis[n]))
    default_row = execute_run(dataclasses.replace(spec, design="default"))
    assert (default_row["design"], default_row["box"]) == ("default", "flight")
    assert default_row["rms_err_worst_deg"] == pytest.approx(on_default["rms_err_worst_deg"], rel=1e-12)


@pytest.mark.parametrize("name", ["default", "thesis"])
def test_the_named_designs_load_from_the_package_without_a_solve(name, tmp_path, monkeypatch):
    from autopilot.lpv.design import DESIGN_PRESETS, PACKAGED_CACHE_DIR

    monkeypatch.setenv("LPV_CACHE_DIR", str(tmp_path / "empty-cache"))  # nothing in the user's cache
    d = load_design.__wrapped__(name)  # past the per-process memo
    box, options = DESIGN_PRESETS[name]
    assert d.box.name == box and d.options == options
    assert d.cache == "hit" and d.solve_s == 0.0 and d.iterations == 0
    assert d.cache_note.startswith(str(PACKAGED_CACHE_DIR)), d.cache_note


def test_an_ekf_run_row_carries_the_estimator_accuracy():
    row = execute_run(RunSpec(1, 1, estimator="ekf", duration_s=1.0, ekf_warmup_s=3.0, seed=1))
    assert row["status"] == "ok" and row["noise"] == "realistic"
    assert 0 < row["est_att_rms_deg"] < 10 and 0 < row["est_alt_rms_m"] < 1


def test_a_diverging_plant_is_a_diverged_row_not_an_exception():
    # 2.5 x the mass on half the thrust: hover needs 475 of the rotors' 500 rad/s, the manoeuvre saturates them
    row = execute_run(RunSpec(1, 1, mass_scale=2.5, b_scale=0.5, duration_s=6.0))
    assert row["status"] == "diverged" and row["failed"]
    assert re.search(r"(upside down|hit the ground) .*t = \d", row["reason"])
    assert all(math.isnan(row[m]) for m in METRIC_NAMES)


def test_a_run_over_its_budget_is_a_timeout_row():
    row = execute_run(RunSpec(1, 1), RunOptions(timeout_s=0.05))
    assert row["status"] == "timeout" and "0.05 s" in row["reason"] and row["wall_time_s"] < 5.0


def test_an_exception_in_a_run_is_an_error_row():
    # no time on the stand: the EKF has not aligned when the flight starts, and fly_on_ekf raises
    row = execute_run(RunSpec(1, 1, estimator="ekf", ekf_warmup_s=0.0, duration_s=0.5))
    assert row["status"] == "error" and row["failed"]
    assert row["reason"] == "RuntimeError: the EKF has no estimate after the warm-up"
