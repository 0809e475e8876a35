"""The robustness goals of the certified integral design on the in-process rigid-body plant (a
representative subset: each mismatch case once over schemes 1 and 3 in scenario 1, scheme 2 and
the box coverage in scenarios 2-3; the full matrix: benchmarks/robustness.py)."""
import math

import pytest

from autopilot.lpv.design import load_or_synthesize
from quadrotor.airframe import BRESCIANI
from thesis.robustness import CASES, check_goals, plant_vehicle
from thesis.run import run_scenario
from thesis.scenario import thesis_scenario


@pytest.fixture(scope="module")
def design():
    return load_or_synthesize(BRESCIANI)  # the default: box flight, z and psi integrators, the motor as prefilter


SUBSET = [(1, 1, "m x0.7"), (1, 3, "m x1.3"), (1, 1, "b x0.85"), (1, 3, "b x1.15"), (1, 1, "Ixx,Iyy x1.2"),
          (1, 3, "Izz x1.2"), (2, 2, "nominal"), (3, 2, "nominal"), (3, 1, "nominal")]


@pytest.mark.parametrize("scenario, scheme, case", SUBSET)
def test_the_goals_hold_under_model_mismatch(design, scenario, scheme, case):
    res = run_scenario(thesis_scenario(scenario), scheme, design, model="rigid", plant_vehicle=plant_vehicle(case))
    goals = check_goals(res.metrics, scenario, scheme, case)
    assert goals.applies and goals.met, (goals, res.metrics.as_report())
    assert res.metrics.saturation_frac == 0.0


def test_without_integrators_the_mass_mismatch_leaves_the_altitude_off():
    """The same flight with the thesis' design (no integral action) misses the altitude goal."""
    from autopilot.lpv.options import DesignOptions

    thesis = load_or_synthesize(BRESCIANI, "thesis", options=DesignOptions.thesis())
    res = run_scenario(thesis_scenario(1), 1, thesis, model="rigid", plant_vehicle=plant_vehicle("m x0.7"))
    assert res.metrics.channels["z"].rms_err > 0.02
    assert not check_goals(res.metrics, 1, 1, "m x0.7").met


def test_the_cases_change_one_parameter_each():
    for name, overrides in CASES.items():
        changed = {k for k, v in plant_vehicle(name).as_dict().items() if v != BRESCIANI.as_dict()[k]}
        assert changed == set(overrides) and len(changed) <= 2, name
    assert math.isclose(plant_vehicle("m x1.3").mass_kg, 1.3 * BRESCIANI.mass_kg)
