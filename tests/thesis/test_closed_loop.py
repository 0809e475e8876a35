"""Every scheme tracks thesis scenario 1 on the nonlinear (rigid-body) plant; the CLI runs."""
import json
import math

import pytest

from quadrotor.airframe import BRESCIANI
from thesis.cli import main
from thesis.run import run_scenario
from thesis.scenario import thesis_scenario


@pytest.fixture(scope="module")
def design():
    from autopilot.lpv.design import load_or_synthesize

    return load_or_synthesize(BRESCIANI)  # the certified default design (shipped, re-verified on load)


@pytest.mark.parametrize("scheme", [1, 2, 3])
def test_every_scheme_tracks_scenario_1_on_the_rigid_plant(design, scheme):
    res = run_scenario(thesis_scenario(1), scheme, design, model="rigid")
    m = res.metrics
    for name in ("phi", "theta", "psi", "z"):
        assert m.channels[name].settling_s < 1.5, name
    assert m.worst("rms_err", ("phi", "theta", "psi")) < math.radians(0.5)
    assert m.channels["z"].rms_err < 0.02
    assert m.saturation_frac == 0.0


def test_cli_json_on_a_short_user_scenario(tmp_path, capsys):
    f = tmp_path / "short.toml"
    f.write_text('duration_s = 3.0\n[initial]\naltitude_m = 10.0\n[[phi]]\nkind = "step"\namplitude_deg = 10.0\n')
    assert main(["--scenario-file", str(f), "--scheme", "1", "--json", "--param", "m=1.1"]) == 0
    obj = json.loads(capsys.readouterr().out)
    assert obj["scenario"] == "short" and obj["scheme"] == 1
    assert set(obj["settling_s"]) == {"phi", "theta", "psi", "z", "worst"}
    assert obj["settling_s"]["phi"] is not None and obj["settling_s"]["phi"] < 2.0
    assert 0.0 <= obj["saturation_frac"] <= 1.0


def test_cli_rejects_bad_input(tmp_path, capsys):
    assert main(["--scenario", "1", "--param", "mass=oops"]) == 2
    bad = tmp_path / "bad.toml"
    bad.write_text("duration_s = 1\n[[yaw]]\n")
    assert main(["--scenario-file", str(bad)]) == 2
    assert "unknown key" in capsys.readouterr().err
    assert main(["--scenario", "1", "--disk-r", "50"]) == 2  # a region without the prefilter pole
    assert "prefilter pole" in capsys.readouterr().err


def test_cli_flies_the_thesis_design_too(capsys):
    """The thesis' design (box thesis, no integrators, 100 rad/s prefilter) stays selectable."""
    assert main(["--scenario", "1", "--scheme", "1", "--design", "thesis", "--json"]) == 0
    thesis = json.loads(capsys.readouterr().out)
    assert main(["--scenario", "1", "--scheme", "1", "--json"]) == 0
    default = json.loads(capsys.readouterr().out)
    assert thesis["settling_s"]["worst"] < 1.5 and default["settling_s"]["worst"] < 1.5
    assert thesis["rho_outside_frac"] > 0.0 == default["rho_outside_frac"]  # the thesis box is left at times
