"""The flight battery on its own: charge drawn by the rotors' power, voltage sag, the empty end."""
import math

import pytest

from quadrotor.airframe import BRESCIANI
from sitl.battery import OCV_V, Battery, BatteryConfig, open_circuit_cell_v


def hover(battery, seconds, dt=0.1):
    o = BRESCIANI.hover_omega_rad_s
    for _ in range(int(round(seconds / dt))):
        battery.step(dt, (o,) * 4)


def test_hover_current_and_endurance_follow_the_rotor_power():
    b = Battery(BatteryConfig(), BRESCIANI.drag_coeff_n_m_s2)
    hover(b, 60.0)
    r = b.reading(60_000_000)
    p_mech = 4 * BRESCIANI.drag_coeff_n_m_s2 * BRESCIANI.hover_omega_rad_s ** 3
    assert r.current_a == pytest.approx(p_mech / (0.7 * r.voltage_v) + 0.5, rel=1e-3)
    assert r.consumed_mah == pytest.approx(r.current_a * 60.0 / 3.6, rel=0.01)  # nearly constant over a minute
    assert r.soc == pytest.approx(1.0 - r.consumed_mah / 2200.0, abs=1e-9)
    minutes = 2200.0 / (r.current_a * 1000.0 / 60.0)
    assert 15.0 < minutes < 30.0  # a 1 kg quad on a 3S 2200 mAh pack


def test_voltage_sags_under_load_and_falls_with_the_charge():
    cfg = BatteryConfig(capacity_mah=100.0, r_cell_ohm=0.02)
    b = Battery(cfg, BRESCIANI.drag_coeff_n_m_s2)
    b.step(0.01, (0.0,) * 4)
    idle = b.reading(0)
    b.step(0.01, (450.0,) * 4)
    loaded = b.reading(0)
    assert idle.voltage_v - loaded.voltage_v == pytest.approx(3 * 0.02 * (loaded.current_a - idle.current_a), rel=0.02)
    volts = []
    for _ in range(40):
        hover(b, 1.0)
        volts.append(b.reading(0).voltage_v)
    assert all(a >= b_ for a, b_ in zip(volts, volts[1:])) and b.soc < 0.4
    hover(b, 600.0)  # far past empty: the charge stops at zero and the voltage stays finite
    r = b.reading(0)
    assert r.soc == 0.0 and math.isfinite(r.voltage_v) and r.voltage_v < 3 * OCV_V[0]


def test_open_circuit_curve_and_bad_configs():
    assert open_circuit_cell_v(1.0) == 4.2 and open_circuit_cell_v(0.0) == 3.27
    assert open_circuit_cell_v(0.55) == pytest.approx(0.5 * (3.82 + 3.87))
    for bad in (dict(cells=0), dict(capacity_mah=0.0), dict(start_soc=0.0), dict(start_soc=1.5),
                dict(efficiency=1.5), dict(r_cell_ohm=-1.0), dict(capacity_mah=math.nan)):
        with pytest.raises(ValueError):
            BatteryConfig(**bad)


def test_fast_open_circuit_voltage_equals_np_interp_to_the_bit():
    import numpy as np
    from sitl.battery import OCV_SOC, open_circuit_cell_v_fast
    rng = np.random.default_rng(5)
    socs = list(OCV_SOC) + [-0.5, -0.0, 0.0, 1.0, 1.5, 1e-300, math.nextafter(1.0, 0.0), math.nextafter(0.05, 1.0),
                            math.nextafter(0.05, 0.0), math.inf, -math.inf] + rng.uniform(-0.1, 1.1, 3000).tolist()
    for soc in socs:
        assert open_circuit_cell_v_fast(soc) == open_circuit_cell_v(soc), soc
    assert math.isnan(open_circuit_cell_v_fast(math.nan)) and math.isnan(open_circuit_cell_v(math.nan))


def test_step4_drains_the_pack_like_step_to_the_bit():
    """The sampler's fast path (`Battery.step4`, floats) against `Battery.step` fed as the reference
    sampler feeds it (the truth's numpy slice), down to an empty pack."""
    import numpy as np
    rng = np.random.default_rng(6)
    for case in range(6):
        cfg = BatteryConfig(cells=int(rng.integers(1, 7)), capacity_mah=float(rng.uniform(20.0, 3000.0)),
                            start_soc=float(rng.uniform(0.05, 1.0)), r_cell_ohm=float(rng.uniform(0.0, 0.05)))
        ref, fast = Battery(cfg, BRESCIANI.drag_coeff_n_m_s2), Battery(cfg, BRESCIANI.drag_coeff_n_m_s2)
        for k in range(3000):
            rotors = np.concatenate([np.zeros(19), rng.uniform(0.0, BRESCIANI.omega_max_rad_s, 4)])[19:23]
            dt = float(rng.choice([0.0, 0.004, 0.005, 0.1]))
            ref.step(dt, rotors)
            fast.step4(dt, *rotors.tolist())
            assert (fast._charge_c, fast._consumed_c, fast._current_a, fast._voltage_v) == \
                (ref._charge_c, ref._consumed_c, ref._current_a, ref._voltage_v), (case, k)
        assert fast.reading(1) == ref.reading(1)
