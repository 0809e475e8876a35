"""The fast synthesis path (block-arrow IPM) against its references.

* the Kronecker form of the region LMIs equals the blocks written out (cvxpy reference, verify.py);
* the structured Schur complement equals the dense sum of <A_p, W A_q W> over explicit matrices;
* on random problems of other dimensions and on 16 vertices of the quadrotor, the fast path's
  answer satisfies the reference's constraints, and both paths deliver certificates;
* an infeasible region is declared by the reference path only.
"""
import math

import cvxpy as cp
import numpy as np
import pytest

from autopilot.lpv import cache
from autopilot.lpv.box import SchedulingBox
from autopilot.lpv.design import PACKAGED_CACHE_DIR, design_spec, find_warm_start
from autopilot.lpv.ipm import IpmFailed, IpmSettings, _nt_scaling, solve_fast
from autopilot.lpv.ipm_blocks import Operators, families
from autopilot.lpv.lmi import LmiProblem, certificate_margins, region_lmi_value, region_lmis, symmetric_basis
from autopilot.lpv.model import LpvModel
from autopilot.lpv.options import DesignOptions
from autopilot.lpv.polytope import Polytope
from autopilot.lpv.reference import reference_problem
from autopilot.lpv.regions import Region
from autopilot.lpv.symmetry import find_symmetries, quadrotor_candidates
from autopilot.lpv.synthesis import Method, PosedLmis, SynthesisInfeasible, pose, synthesize
from autopilot.lpv.verify import lmi_max_eigs
from quadrotor.airframe import BRESCIANI

THESIS = DesignOptions.thesis()
REGIONS = [Region(), Region(alpha=2.0, disk_r=250.0, disk_q=10.0, cone_deg=30.0), Region(alpha=0.5, disk_r=None, cone_deg=None)]


def _random_problem(rng, n, m, n_v, region, margin=1e-3):
    """Feasible by construction (any n, m): A_i = A_0 - B R_i with a random B and R_i, and A_0
    symmetric with eigenvalues in [-40, -1] (X = I, Y_i = R_i place every vertex in the regions
    used here), so only the solver is under test."""
    q, _ = np.linalg.qr(rng.normal(size=(n, n)))
    a0 = q @ np.diag(-rng.uniform(1.0, 40.0, n)) @ q.T
    b = rng.normal(size=(n, m))
    a = np.array([a0 - b @ rng.normal(scale=3.0, size=(m, n)) for _ in range(n_v)])
    return LmiProblem(a, b, region, margin, symmetric_basis(n))


@pytest.mark.parametrize("region", REGIONS)
def test_kronecker_form_equals_the_written_out_blocks(region):
    rng = np.random.default_rng(1)
    n, m = 5, 2
    a, b = rng.normal(size=(1, n, n)), rng.normal(size=(n, m))
    x = rng.normal(size=(n, n))
    x = x @ x.T + np.eye(n)
    y = rng.normal(size=(1, m, n))
    kron = [float(np.linalg.eigvalsh(region_lmi_value(lmi, a, b, x, y)[0])[-1]) for lmi in region_lmis(region)]
    assert np.allclose(kron, lmi_max_eigs(region, a[0], b, x, y[0]), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("gain", [True, False])
@pytest.mark.parametrize("region", REGIONS)
def test_structured_schur_complement_equals_dense_assembly(region, gain):
    """M_pq = sum over blocks of <A_p, W A_q W> with every A_p built as an explicit matrix."""
    rng = np.random.default_rng(2)
    n, m, n_v = 3, 2, 3
    prob = _random_problem(rng, n, m, n_v, region)
    ops = Operators(prob, families(prob, gain_objective=gain, upper_bound=10.0))
    # random positive definite slacks and duals per family
    scal = []
    for size, count in zip(ops.sizes, ops.counts):
        s = np.array([(lambda r: r @ r.T + size * np.eye(size))(rng.normal(size=(size, size))) for _ in range(count)])
        z = np.array([(lambda r: r @ r.T + size * np.eye(size))(rng.normal(size=(size, size))) for _ in range(count)])
        scal.append(_nt_scaling(s, z))
    m_gg, m_gi, m_ii = ops.schur([sc.g for sc in scal], [sc.w for sc in scal])
    # dense: variables (t, x coordinates, Y_1 .. Y_N unit entries)
    nx = ops.nx
    n_var = 1 + nx + n_v * m * n
    dense = np.zeros((n_var, n_var))

    def unit(p):
        g = np.zeros(1 + nx)
        yv = np.zeros((n_v, m * n))
        if p < 1 + nx:
            g[p] = 1.0
        else:
            yv.ravel()[p - 1 - nx] = 1.0
        return g, yv

    a_mats = [ops.apply_v(*unit(p)) for p in range(n_var)]
    for fi, sc in enumerate(scal):
        for p in range(n_var):
            wap = sc.w @ a_mats[p][fi] @ sc.w
            for q in range(n_var):
                dense[p, q] += float(np.sum(a_mats[q][fi] * wap))
    ng = 1 + nx
    assert np.allclose(dense[:ng, :ng], m_gg, rtol=1e-10, atol=1e-10)
    for i in range(n_v):
        sl = slice(ng + i * m * n, ng + (i + 1) * m * n)
        assert np.allclose(dense[:ng, sl], m_gi[i], rtol=1e-10, atol=1e-10)
        assert np.allclose(dense[sl, sl], m_ii[i], rtol=1e-10, atol=1e-10)
        for j in range(n_v):  # the block-arrow structure: vertices do not couple
            if j != i:
                assert np.abs(dense[sl, ng + j * m * n: ng + (j + 1) * m * n]).max() == 0.0


def _satisfies_reference_constraints(posed: PosedLmis, x_s, y_s, tol=1e-7) -> bool:
    problem, x, ys = reference_problem(posed)
    x.value = x_s
    for k, i in enumerate(posed.posed):
        ys[int(i)].value = y_s[k]
    return all(c.violation() <= tol * max(1.0, float(np.abs(x_s).max())) for c in problem.constraints if isinstance(c, cp.constraints.PSD))


@pytest.mark.solver
@pytest.mark.parametrize("objective", ["gain", "condition"])
@pytest.mark.parametrize("n, m", [(4, 1), (6, 3)])
def test_fast_path_on_other_dimensions_gives_a_reference_certificate(n, m, objective):
    rng = np.random.default_rng(n * 10 + m)
    prob = _random_problem(rng, n, m, 4, Region(alpha=0.5, disk_r=150.0, cone_deg=60.0))
    res = solve_fast(prob, settings=IpmSettings(objective=objective))
    x_min, lmi_margin = certificate_margins(prob, res.x_s, res.y_s)
    assert x_min >= 1.0 and lmi_margin >= prob.margin
    posed = PosedLmis(prob, np.arange(4), np.arange(4), np.full(4, -1), (), ((),) * 4, np.ones(n), False)
    assert _satisfies_reference_constraints(posed, res.x_s, res.y_s)


@pytest.mark.solver
def test_fast_and_reference_agree_on_16_vertices():
    model, poly = LpvModel(BRESCIANI), Polytope(SchedulingBox.thesis())
    subset = np.arange(0, 256, 16)
    fast = synthesize(model, poly, Region(), vertex_subset=subset)
    ref = synthesize(model, poly, Region(), vertex_subset=subset, method=Method.REFERENCE)
    assert fast.solver == "IPM" and ref.solver == "CLARABEL"
    posed = pose(model, poly, Region(), 1e-3, vertex_subset=subset)
    s = np.diag(fast.state_scaling)
    for res in (fast, ref):  # both certificates hold the posed normalisation and margin
        x_min, lmi_margin = certificate_margins(posed.problem, s @ res.x_lyap @ s, res.vertex_y[subset] @ s)
        assert x_min >= 1.0 - 1e-6 and lmi_margin >= 1e-3 * (1.0 - 1e-6)
        # every vertex closed loop of the subset in the region
        for v, k in zip(poly.vertices[subset], res.vertex_gains[subset]):
            assert Region().distance_inside(np.linalg.eigvals(model.a_aug(v) + model.b_aug @ k)) > 0.0
    assert _satisfies_reference_constraints(posed, s @ fast.x_lyap @ s, fast.vertex_y[subset] @ s)


@pytest.mark.solver
def test_infeasible_region_is_declared_by_the_reference_path_only():
    model, poly = LpvModel(BRESCIANI), Polytope(SchedulingBox.thesis())
    region = Region(alpha=20.0, disk_r=60.0, disk_q=80.0, cone_deg=45.0)
    subset = np.arange(4)  # infeasible on 4 vertices already, so on all 256
    with pytest.raises(IpmFailed):
        solve_fast(pose(model, poly, region, 1e-3, vertex_subset=subset).problem)
    with pytest.raises(SynthesisInfeasible) as info:
        synthesize(model, poly, region, vertex_subset=subset)
    assert "reference path used" in str(info.value) and "CLARABEL" in str(info.value)


@pytest.mark.solver
def test_warm_start_from_the_packaged_design_gives_a_certificate():
    model, poly = LpvModel(BRESCIANI), Polytope(SchedulingBox.thesis())
    shapes = {"x_lyap": (12, 12), "vertex_gains": (256, 4, 12), "state_scaling": (12,)}
    found = find_warm_start(BRESCIANI, SchedulingBox.thesis(), Region(alpha=1.5), 1e-3, (PACKAGED_CACHE_DIR,), shapes,
                            THESIS)
    assert found is not None
    warm, path = found
    subset = np.arange(0, 256, 16)
    res = synthesize(model, poly, Region(alpha=1.5), vertex_subset=subset, warm_start=warm)
    posed = pose(model, poly, Region(alpha=1.5), 1e-3, vertex_subset=subset)
    s = np.diag(res.state_scaling)
    x_min, lmi_margin = certificate_margins(posed.problem, s @ res.x_lyap @ s, res.vertex_y[subset] @ s)
    assert res.solver == "IPM" and x_min >= 1.0 and lmi_margin >= 1e-3


def test_warm_start_picks_the_nearest_region_of_the_same_box_and_options(tmp_path):
    box = SchedulingBox.thesis()
    shapes = {"x_lyap": (12, 12), "vertex_gains": (256, 4, 12), "state_scaling": (12,)}
    for alpha, fill in ((3.0, 3.0), (1.2, 1.2)):
        region = Region(alpha=alpha)
        spec = design_spec(BRESCIANI, box, region, 1e-3, THESIS)
        arrays = {"x_lyap": fill * np.eye(12), "vertex_gains": np.zeros((256, 4, 12)), "state_scaling": np.ones(12)}
        cache.save(tmp_path, cache.design_key(spec), arrays, {"spec": spec})
    for other in (design_spec(BRESCIANI, SchedulingBox.wide(), Region(alpha=1.4), 1e-3, THESIS),  # another box
                  design_spec(BRESCIANI, box, Region(alpha=1.4), 1e-3, DesignOptions(integrators=(), prefilter=1))):
        cache.save(tmp_path, cache.design_key(other), {"x_lyap": 9.0 * np.eye(12), "vertex_gains": np.zeros((256, 4, 12)),
                                                       "state_scaling": np.ones(12)}, {"spec": other})  # never used
    warm, path = find_warm_start(BRESCIANI, box, Region(alpha=1.4), 1e-3, (tmp_path,), shapes, THESIS)
    assert warm.x_lyap[0, 0] == 1.2
    assert find_warm_start(BRESCIANI.replace(mass_kg=2.0), box, Region(alpha=1.4), 1e-3, (tmp_path,), shapes,
                           THESIS) is None


def test_candidates_of_another_dimension_are_skipped():
    model, poly = LpvModel(BRESCIANI), Polytope(SchedulingBox.thesis())
    cands = quadrotor_candidates()
    bigger = [type(c)(c.name, np.eye(14), c.p_input, c.r_rho) for c in cands]
    assert find_symmetries(model, poly, bigger) == []
    assert len(find_symmetries(model, poly, cands)) == 3
    assert math.isclose(np.abs(cands[0].t_state).sum(), 12.0)
