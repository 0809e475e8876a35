"""Synthesis, verification and cache of the LPV gains (solver tests: they solve real SDPs)."""
import shutil

import numpy as np
import pytest

from autopilot.lpv import cache
from autopilot.lpv.box import SchedulingBox
from autopilot.lpv.design import DESIGN_PRESETS, PACKAGED_CACHE_DIR, load_or_synthesize
from autopilot.lpv.model import N_AUG, LpvModel
from autopilot.lpv.options import DesignOptions, PrefilterMode
from autopilot.lpv.polytope import Polytope
from autopilot.lpv.regions import Region, RegionExcludesPole
from autopilot.lpv.symmetry import find_symmetries, orbits
from autopilot.lpv.synthesis import SynthesisInfeasible, synthesize
from autopilot.lpv.verify import verify
from quadrotor.airframe import BRESCIANI

pytestmark = pytest.mark.solver


@pytest.fixture(scope="module")
def default_design(tmp_path_factory):
    """The default design (box flight, z and psi integrators, the motor as prefilter; 512
    vertices) solved from scratch (no cache, no packaged copy)."""
    cdir = tmp_path_factory.mktemp("gains")
    return load_or_synthesize(BRESCIANI, cache_dir=cdir, use_packaged=False), cdir


def test_symmetries_with_integrators_in_the_thrust_gain_box():
    """The three maps hold with integrators (xi_z fixed, xi_psi as psi) and on the thrust-gain
    parameters; 512 vertices fall in 128 orbits of 4."""
    box = SchedulingBox.flight()
    model, poly = LpvModel(BRESCIANI, box.parameterisation, DesignOptions()), Polytope(box)
    syms = find_symmetries(model, poly)
    assert {s.name for s in syms} == {"rot180", "diag12", "diag14"}
    for s in syms:
        assert s.t_state[N_AUG, N_AUG] == 1.0  # xi_z -> xi_z
        assert s.t_state[N_AUG + 1, N_AUG + 1] == (1.0 if s.name == "rot180" else -1.0)  # xi_psi as psi
        for i in (0, 77, 300, 511):
            j = s.vertex_map[i]
            assert np.allclose(s.t_state @ model.a_aug(poly.vertices[i]) @ s.t_state.T, model.a_aug(poly.vertices[j]))
    assert len(orbits(poly.n_vertices, syms)[0]) == 128
    # an integrator on roll alone has no image under the reflections (roll <-> pitch): only the rotation
    roll_only = LpvModel(BRESCIANI, box.parameterisation, DesignOptions(integrators=("phi",)))
    assert [s.name for s in find_symmetries(roll_only, poly)] == ["rot180"]


def test_symmetries_are_exact_and_cut_vertices_by_four():
    model, poly = LpvModel(BRESCIANI), Polytope(SchedulingBox.thesis())
    syms = find_symmetries(model, poly)
    assert {s.name for s in syms} == {"rot180", "diag12", "diag14"}
    for s in syms:
        for i in (0, 77, 200):
            j = s.vertex_map[i]
            assert np.allclose(s.t_state @ model.a_aug(poly.vertices[i]) @ s.t_state.T, model.a_aug(poly.vertices[j]))
    reps, _, _ = orbits(poly.n_vertices, syms)
    assert len(reps) == 64
    # with Ixx != Iyy only the 180 degree rotation survives
    lopsided = LpvModel(BRESCIANI.replace(iyy_kg_m2=9.0e-3))
    assert [s.name for s in find_symmetries(lopsided, poly)] == ["rot180"]


def test_synthesised_design_verifies(default_design):
    design, cdir = default_design
    rep = design.report
    assert rep.verified and design.cache == "miss"
    assert design.polytope.n_vertices == 512 and design.model.n_aug == 14
    assert design.solver == "IPM" and not design.solver_note  # the fast path, no fallback
    assert rep.min_lmi_margin > 0 and rep.max_real_part < -design.region.alpha
    assert rep.discrete_ok and rep.interior_failures == 0 and rep.min_decay_rate >= design.region.alpha
    # an independent look: every vertex closed loop's poles inside the region
    for v, k in zip(design.polytope.vertices[::17], design.vertex_gains[::17]):
        eig = np.linalg.eigvals(design.model.a_aug(v) + design.model.b_aug @ k)
        assert all(design.region.contains(z) for z in eig)
    assert cache.path_for(cdir, cache.design_key(_spec(design))).exists()


def _spec(design):
    from autopilot.lpv.design import DEFAULT_MARGIN, design_spec

    return design_spec(design.model.vehicle, design.box, design.region, DEFAULT_MARGIN, design.options)


def test_tampered_gain_fails_verification(default_design):
    design, _ = default_design

    def check(gains):
        return verify(design.model, design.polytope, design.region, design.x_lyap, gains, design.state_scaling,
                      loop_hz=250.0, margin=5e-4)

    gains = design.vertex_gains.copy()
    gains[123] *= -1.0
    rep = check(gains)
    assert not rep.verified and rep.min_lmi_margin < 0 and rep.min_decay_rate < design.region.alpha
    gains = design.vertex_gains.copy()
    gains[7, 2, 3] += 50.0
    assert not check(gains).verified
    gains = design.vertex_gains.copy()
    gains[300, :, N_AUG:] *= -1.0  # an integrator gain of the wrong sign at one vertex
    assert not check(gains).verified


def test_cache_hit_then_corrupt_entry_is_rebuilt(default_design, tmp_path):
    design, cdir = default_design
    again = load_or_synthesize(BRESCIANI, cache_dir=cdir, use_packaged=False)
    assert again.cache == "hit" and np.array_equal(again.vertex_gains, design.vertex_gains)
    own = tmp_path / "gains"
    shutil.copytree(cdir, own)
    path = cache.path_for(own, cache.design_key(_spec(design)))
    raw = bytearray(path.read_bytes())
    raw[len(raw) // 2 : len(raw) // 2 + 64] = b"\xff" * 64
    path.write_bytes(bytes(raw))
    with pytest.raises(cache.CacheMiss):
        cache.load(own, cache.design_key(_spec(design)), {"vertex_gains": design.vertex_gains.shape})
    rebuilt = load_or_synthesize(BRESCIANI, cache_dir=own)
    assert rebuilt.cache == "rebuilt" and rebuilt.report.verified
    assert cache.load(own, cache.design_key(_spec(design)), {"vertex_gains": design.vertex_gains.shape})


def test_tampered_cache_values_are_not_trusted(default_design, tmp_path):
    design, cdir = default_design
    key = cache.design_key(_spec(design))
    arrays, meta = cache.load(cdir, key, {"x_lyap": (14, 14), "vertex_gains": (512, 4, 14), "state_scaling": (14,)})
    bad = dict(arrays, vertex_gains=arrays["vertex_gains"] * 0.0)
    cache.save(tmp_path, key, bad, meta)  # a consistent file whose gains are wrong
    rebuilt = load_or_synthesize(BRESCIANI, cache_dir=tmp_path)
    assert rebuilt.cache == "rebuilt" and rebuilt.report.verified
    assert np.abs(rebuilt.vertex_gains).max() > 0


@pytest.mark.parametrize("name", sorted(DESIGN_PRESETS))
def test_packaged_designs_match_their_specs(name, tmp_path):
    """A fresh clone needs no solve: both named designs load from the package and verify."""
    box, options = DESIGN_PRESETS[name]
    design = load_or_synthesize(BRESCIANI, box, options=options, cache_dir=tmp_path)
    assert design.cache == "hit" and design.report.verified and design.solve_s == 0.0
    assert str(PACKAGED_CACHE_DIR) in design.cache_note


def test_the_cache_key_covers_every_option():
    from autopilot.lpv.design import DEFAULT_MARGIN, design_spec

    box, region = SchedulingBox.flight(), Region()
    variants = [DesignOptions(), DesignOptions(integrators=("z",)), DesignOptions(prefilter=PrefilterMode.FILTER),
                DesignOptions(integrator_scale_per_s=2.0), DesignOptions.thesis()]
    keys = {cache.design_key(design_spec(BRESCIANI, box, region, DEFAULT_MARGIN, o)) for o in variants}
    assert len(keys) == len(variants)
    # the motor's time constant is the pole of the motor prefilter: another motor, another key
    slow = BRESCIANI.replace(motor_tau_s=0.03)
    assert (cache.design_key(design_spec(slow, box, region, DEFAULT_MARGIN, DesignOptions()))
            != cache.design_key(design_spec(BRESCIANI, box, region, DEFAULT_MARGIN, DesignOptions())))
    wide = SchedulingBox.wide()
    assert (cache.design_key(design_spec(BRESCIANI, wide, region, DEFAULT_MARGIN, DesignOptions()))
            not in keys)


@pytest.mark.slow  # a full reference solve (~30 s); benchmarks/synthesis.py times the same case
def test_infeasible_region_raises_naming_region_and_box():
    model, poly = LpvModel(BRESCIANI), Polytope(SchedulingBox.thesis())
    region = Region(alpha=20.0, disk_r=60.0, disk_q=80.0, cone_deg=45.0)
    with pytest.raises(SynthesisInfeasible) as info:
        synthesize(model, poly, region)
    assert "Re z < -20" in str(info.value) and "thesis" in str(info.value)


def test_region_must_contain_the_prefilter_pole(tmp_path):
    """-50 (the 20 ms motor) for the default design, -100 for the thesis' filter."""
    with pytest.raises(RegionExcludesPole, match="prefilter pole -50"):
        load_or_synthesize(BRESCIANI, region=Region(alpha=2.0, disk_r=50.0), cache_dir=tmp_path)
    with pytest.raises(RegionExcludesPole, match="prefilter pole -100"):
        load_or_synthesize(BRESCIANI, "thesis", Region(alpha=1.0, disk_r=80.0), options=DesignOptions.thesis(),
                           cache_dir=tmp_path)
    assert issubclass(RegionExcludesPole, ValueError)
