import math

import numpy as np
import pytest

from thesis.scenario import ScenarioError, load_scenario, scenario_from_dict, thesis_scenario


def test_thesis_scenarios_match_design_section_7():
    s1, s2, s3 = (thesis_scenario(n) for n in (1, 2, 3))
    t = np.array([0.0, 1.3, 7.7])
    ref = s1.reference(t)
    assert np.allclose(ref[:, 0], math.pi / 4 * np.sin(math.pi * t / 5))
    assert np.allclose(ref[:, 3], 2 * np.sin(math.pi * t / 5))
    assert np.allclose(s2.reference(t)[:, 2], math.pi / 4 * np.sin(2 * math.pi * t / 5))
    r3 = s3.reference(t)
    assert np.allclose(r3[:, 1], math.pi / 3 * np.sin(math.pi * t / 4))
    assert np.allclose(r3[:, 2], math.pi / 2 * np.sin(math.pi * t / 4))
    assert np.allclose(r3[:, 3], 2 * np.sin(math.pi * t / 5))
    assert s1.initial.altitude_m >= 5.0 and s1.initial.phi_rad != 0.0


def test_derivatives_are_analytic_and_altitude_is_absolute():
    s = thesis_scenario(1)
    d = s.derivatives(1.0)
    w = math.pi / 5
    assert d[0, 0] == pytest.approx(s.initial.altitude_m + 2 * math.sin(w))
    assert d[1, 1] == pytest.approx(math.pi / 4 * w * math.cos(w))
    assert d[1, 4] == pytest.approx(math.pi / 4 * w ** 4 * math.sin(w))


def test_user_file_with_steps_ramps_and_sums(tmp_path):
    f = tmp_path / "mine.toml"
    f.write_text("""
duration_s = 5.0
[initial]
altitude_m = 8.0
psi_deg = 30.0
[[phi]]
kind = "step"
amplitude_deg = 10.0
t_s = 1.0
[[phi]]
kind = "sin"
amplitude_rad = 0.1
period_s = 2.0
[[z]]
kind = "ramp"
slope_m_s = 0.5
t_s = 1.0
t_end_s = 3.0
""")
    s = load_scenario(f)
    assert s.name == "mine" and s.initial.psi_rad == pytest.approx(math.radians(30))
    r = s.reference(np.array([0.5, 1.5, 4.0]))
    assert r[0, 0] == pytest.approx(0.1 * math.sin(math.pi * 0.5))
    assert r[1, 0] == pytest.approx(math.radians(10) + 0.1 * math.sin(math.pi * 1.5))
    assert r[:, 3] == pytest.approx([0.0, 0.25, 1.0])
    assert s.derivatives(2.0)[0, 1] == 0.5 and s.derivatives(3.5)[0, 1] == 0.0


@pytest.mark.parametrize("text, words", [
    ("duration_s = 1\n[[phi]]\nkind = 'sine'\namplitude_deg = 1\nfreq_hz = 1", "kind"),
    ("duration_s = 1\n[[phi]]\nkind = 'sin'\namplitude_m = 1\nfreq_hz = 1", "unknown key"),
    ("duration_s = 1\n[[z]]\nkind = 'sin'\namplitude_m = 1", "freq_hz"),
    ("[[z]]\nkind = 'step'\namplitude_m = 1", "duration_s"),
    ("duration_s = -1", "duration_s"),
    ("duration_s = 1\n[initial]\naltitude_m = -3", "above the ground"),
    ("duration_s = 1\nwind = 3", "unknown key"),
    ("duration_s = = 1", "not valid TOML"),
])
def test_bad_files_give_clear_errors(tmp_path, text, words):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(ScenarioError) as exc:
        load_scenario(f)
    assert words in str(exc.value) and "bad.toml" in str(exc.value)


def test_missing_file_and_bad_number():
    with pytest.raises(ScenarioError, match="cannot read"):
        load_scenario("/nonexistent/x.toml")
    with pytest.raises(ScenarioError):
        thesis_scenario(4)
    with pytest.raises(ScenarioError, match="finite number"):
        scenario_from_dict({"duration_s": "ten"})
