"""Campaign runs: stable ids, what is normalised away, grid and Monte Carlo expansion."""
import math
import subprocess
import sys

import pytest

from quadrotor.airframe import BRESCIANI
from thesis.campaign.spec import (
    MISMATCH_FIELDS,
    MISMATCHES,
    Backend,
    CampaignAxes,
    Estimator,
    RunSpec,
    SpecError,
    draw,
    grid,
    monte_carlo,
)


def test_the_run_id_is_the_same_in_another_process():
    spec = RunSpec(2, 3, mass_scale=1.3, b_scale=0.85, gust_std_m_s=0.5, seed=4, wind_ned_m_s=(3.0, -1.0, 0.0))
    code = ("from thesis.campaign.spec import RunSpec; print(RunSpec(2, 3, mass_scale=1.3, b_scale=0.85, "
            "gust_std_m_s=0.5, seed=4, wind_ned_m_s=(3.0, -1.0, 0.0)).run_id)")
    other = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    assert other == spec.run_id and len(spec.run_id) == 16


def test_every_parameter_changes_the_run_id():
    base = RunSpec(1, 1, estimator=Estimator.EKF, gust_std_m_s=1.0)
    changes = [dict(scenario=2), dict(scheme=2), dict(estimator=Estimator.TRUTH), dict(backend=Backend.SITL),
               dict(model="thesis"), *({m: 1.1} for m in MISMATCHES), dict(wind_ned_m_s=(1.0, 0.0, 0.0)),
               dict(gust_std_m_s=2.0), dict(noise="none"), dict(seed=1), dict(duration_s=5.0), dict(ekf_warmup_s=4.0),
               dict(design="thesis"), dict(alpha=2.0), dict(disk_r=200.0), dict(cone_deg=30.0)]
    ids = {base.run_id}
    for change in changes:
        ids.add(RunSpec(**{**base.canonical(), "estimator": base.estimator, "backend": base.backend,
                           "wind_ned_m_s": base.wind_ned_m_s, **change}).run_id)
    assert len(ids) == len(changes) + 1


def test_what_cannot_change_a_run_is_normalised_away():
    # on the truth the sensors are unused; without gusts nothing is random; -0.0 is 0.0
    assert RunSpec(1, 1, noise="realistic", ekf_warmup_s=3.0, seed=7).run_id == RunSpec(1, 1).run_id
    assert RunSpec(1, 1, wind_ned_m_s=(-0.0, 0.0, 0.0)).run_id == RunSpec(1, 1).run_id
    assert RunSpec(1, 1, estimator="ekf", noise="none", seed=3).seed == 0
    assert RunSpec(1, 1, estimator="ekf", seed=3).seed == 3  # realistic sensors: the seed matters
    assert RunSpec(1, 1, gust_std_m_s=0.5, seed=3).seed == 3


@pytest.mark.parametrize("bad", [dict(scenario=4), dict(scheme=0), dict(mass_scale=0.0), dict(b_scale=-1.0),
                                 dict(ixx_scale=math.nan), dict(gust_std_m_s=-0.1), dict(noise="loud"), dict(seed=-1),
                                 dict(duration_s=0.0), dict(model="toy"), dict(wind_ned_m_s=(1.0, 2.0)),
                                 dict(estimator="kalman"), dict(alpha=math.inf), dict(design="tiny"),
                                 dict(design="flight")])
def test_invalid_runs_are_refused(bad):
    with pytest.raises(ValueError):
        RunSpec(**{"scenario": 1, "scheme": 1, **bad})


def test_the_plant_is_the_nominal_vehicle_times_the_scales_and_the_controller_keeps_nominal():
    spec = RunSpec(1, 1, mass_scale=1.3, ixx_scale=0.8, izz_scale=1.2, b_scale=0.85, d_scale=1.1, tau_scale=2.0)
    plant = spec.plant_vehicle()
    for scale_name, fields in MISMATCH_FIELDS.items():
        for f in fields:
            assert getattr(plant, f) == pytest.approx(getattr(BRESCIANI, f) * getattr(spec, scale_name))
    assert plant.arm_length_m == BRESCIANI.arm_length_m and plant.j_tp_n_m_s2 == BRESCIANI.j_tp_n_m_s2
    assert RunSpec(1, 1, tau_scale=0.0).plant_vehicle().motor_tau_s == 0.0  # no rotor lag is a valid plant


def test_the_world_has_drag_only_with_wind_and_the_gusts_follow_the_seed():
    calm = RunSpec(1, 1).environment()
    assert calm.drag_n_s_m == 0.0 and calm.wind.is_calm
    gusty = [RunSpec(1, 1, gust_std_m_s=1.0, seed=s).environment() for s in (0, 0, 1)]
    assert gusty[0].drag_n_s_m > 0.0
    w = [g.wind.velocity_ned_m_s(3.0) for g in gusty]
    assert w[0] == w[1] and w[0] != w[2]


def test_the_scenario_is_cut_to_the_duration():
    assert RunSpec(1, 1, duration_s=3.0).scenario_to_fly().duration_s == 3.0
    assert RunSpec(1, 1, duration_s=300.0).scenario_to_fly().duration_s == RunSpec(1, 1).scenario_to_fly().duration_s


def test_the_grid_is_every_combination_and_seeds_only_where_something_is_random():
    axes = CampaignAxes(scenarios=(1, 2, 3), schemes=(1, 2), mass_scale=(0.7, 1.0, 1.3), gust_std_m_s=(0.0, 1.0),
                        seeds=3)
    specs = grid(axes)
    # 3 x 2 x 3 calm runs once each + the same with gusts, 3 seeds each
    assert len(specs) == 3 * 2 * 3 * (1 + 3)
    assert len({s.run_id for s in specs}) == len(specs)
    assert {s.seed for s in specs if s.gust_std_m_s == 0.0} == {0}
    assert {(s.scenario, s.scheme, s.mass_scale) for s in specs} == {
        (a, b, c) for a in (1, 2, 3) for b in (1, 2) for c in (0.7, 1.0, 1.3)}


def test_common_settings_reach_every_run_and_axes_cannot_be_overridden():
    specs = grid(CampaignAxes(schemes=(1, 2), common=dict(duration_s=4.0, backend=Backend.SITL)))
    assert all(s.duration_s == 4.0 and s.backend is Backend.SITL for s in specs)
    with pytest.raises(SpecError):
        CampaignAxes(common=dict(mass_scale=1.2))
    with pytest.raises(SpecError):
        CampaignAxes(schemes=())


def test_monte_carlo_draws_stay_in_their_ranges_and_are_reproducible():
    axes = CampaignAxes(scenarios=(1, 2), schemes=(1, 3), mass_scale=(0.7, 1.3), b_scale=(1.15, 0.85),
                        gust_std_m_s=(0.0, 2.0), winds_ned_m_s=((0.0, 0.0, 0.0), (4.0, 0.0, 0.0)))
    specs = monte_carlo(axes, 30, mc_seed=5)
    assert len(specs) == 30 * 2 * 2
    assert all(0.7 <= s.mass_scale <= 1.3 and 0.85 <= s.b_scale <= 1.15 and 0.0 <= s.gust_std_m_s <= 2.0
               and s.izz_scale == 1.0 for s in specs)
    assert {s.wind_ned_m_s for s in specs} == {(0.0, 0.0, 0.0), (4.0, 0.0, 0.0)}
    assert len({s.mass_scale for s in specs}) == 30  # one plant per draw, flown by every scenario x scheme
    assert [s.run_id for s in monte_carlo(axes, 30, mc_seed=5)] == [s.run_id for s in specs]
    assert monte_carlo(axes, 30, mc_seed=6)[0].run_id != specs[0].run_id


def test_a_longer_monte_carlo_keeps_the_first_draws():
    axes = CampaignAxes(mass_scale=(0.5, 1.5), tau_scale=(1.0, 3.0))
    short, long = monte_carlo(axes, 5), monte_carlo(axes, 12)
    assert [s.run_id for s in long[:5]] == [s.run_id for s in short]
    assert draw(axes, 3)["seed"] == 3


def test_a_run_flies_the_products_design_unless_told_otherwise():
    from autopilot.lpv.design import DESIGN_PRESETS
    from autopilot.lpv.options import DesignOptions

    default, thesis = RunSpec(1, 1), RunSpec(1, 1, design="thesis")
    assert default.design == "default" and default.box == "flight"
    assert thesis.box == "thesis" and default.run_id != thesis.run_id
    assert DESIGN_PRESETS["default"] == ("flight", DesignOptions())  # the product's default is what we fly
    assert DESIGN_PRESETS["thesis"] == ("thesis", DesignOptions.thesis())
    assert "thesis design" in thesis.label and "design" not in default.label


def test_the_cli_design_choice_reaches_every_run_and_box_is_gone(capsys):
    from thesis.campaign.cli import build_parser, build_specs

    parse = build_parser().parse_args
    assert {s.design for s in build_specs(parse(["--out", "x", "--schemes", "1,2"]))} == {"default"}
    specs = build_specs(parse(["--out", "x", "--schemes", "1,2", "--design", "thesis"]))
    assert {(s.design, s.box) for s in specs} == {("thesis", "thesis")} and len(specs) == 2
    for bad in (["--design", "flight"], ["--box", "wide"]):
        with pytest.raises(SystemExit):
            parse(["--out", "x", *bad])
    capsys.readouterr()
