"""Synthesis, verification and cache of the LPV gains (solver tests: they solve real SDPs)."""
import shutil

import numpy as np
import pytest

from autopilot.lpv import cache
from autopilot.lpv.box import SchedulingBox
from autopilot.lpv.design import PACKAGED_CACHE_DIR, load_or_synthesize
from autopilot.lpv.model import B_AUG, LpvModel
from autopilot.lpv.polytope import Polytope
from autopilot.lpv.regions import Region
from autopilot.lpv.symmetry import find_symmetries, orbits
from autopilot.lpv.synthesis import SynthesisInfeasible, synthesize
from autopilot.lpv.verify import verify
from quadrotor.airframe import BRESCIANI

pytestmark = pytest.mark.solver


@pytest.fixture(scope="module")
def default_design(tmp_path_factory):
    """The default design solved from scratch (no cache, no packaged copy)."""
    cdir = tmp_path_factory.mktemp("gains")
    return load_or_synthesize(BRESCIANI, cache_dir=cdir, use_packaged=False), cdir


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
    assert rep.min_lmi_margin > 0 and rep.max_real_part < -design.region.alpha
    assert rep.discrete_ok and rep.interior_failures == 0
    # an independent look: every vertex closed loop's poles inside the region
    for v, k in zip(design.polytope.vertices[::17], design.vertex_gains[::17]):
        eig = np.linalg.eigvals(design.model.a_aug(v) + B_AUG @ k)
        assert all(design.region.contains(z) for z in eig)
    assert cache.path_for(cdir, cache.design_key(_spec(design))).exists()


def _spec(design):
    from autopilot.lpv.design import DEFAULT_MARGIN, design_spec

    return design_spec(design.model.vehicle, design.box, design.region, DEFAULT_MARGIN)


def test_tampered_gain_fails_verification(default_design):
    design, _ = default_design
    gains = design.vertex_gains.copy()
    gains[123] *= -1.0
    rep = verify(design.model, design.polytope, design.region, design.x_lyap, gains, design.state_scaling,
                 loop_hz=250.0, margin=5e-4)
    assert not rep.verified and rep.min_lmi_margin < 0
    gains = design.vertex_gains.copy()
    gains[7, 2, 3] += 50.0
    rep = verify(design.model, design.polytope, design.region, design.x_lyap, gains, design.state_scaling,
                 loop_hz=250.0, margin=5e-4)
    assert not rep.verified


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
    arrays, meta = cache.load(cdir, key, {"x_lyap": (12, 12), "vertex_gains": (256, 4, 12), "state_scaling": (12,)})
    bad = dict(arrays, vertex_gains=arrays["vertex_gains"] * 0.0)
    cache.save(tmp_path, key, bad, meta)  # a consistent file whose gains are wrong
    rebuilt = load_or_synthesize(BRESCIANI, cache_dir=tmp_path)
    assert rebuilt.cache == "rebuilt" and rebuilt.report.verified
    assert np.abs(rebuilt.vertex_gains).max() > 0


def test_packaged_design_matches_the_default_spec():
    design = load_or_synthesize(BRESCIANI, use_cache=True, cache_dir=PACKAGED_CACHE_DIR)
    assert design.cache == "hit" and design.report.verified


def test_infeasible_region_raises_naming_region_and_box():
    model, poly = LpvModel(BRESCIANI), Polytope(SchedulingBox.thesis())
    region = Region(alpha=20.0, disk_r=60.0, disk_q=80.0, cone_deg=45.0)
    with pytest.raises(SynthesisInfeasible) as info:
        synthesize(model, poly, region)
    assert "Re z < -20" in str(info.value) and "thesis" in str(info.value)


def test_region_must_contain_prefilter_pole():
    with pytest.raises(ValueError, match="prefilter"):
        Region(alpha=2.0, disk_r=50.0)
