"""The leg flight's guidance: a hold or goto built from the same objects is the last one again,
and equal to the one built afresh in every other case (plans changed, the setpoint moved, its
height set in place, the heading ramping, position lost, on the ground)."""
import math

import numpy as np

from autopilot.commander.types import GuidanceKind, Observation
from autopilot.navigation.approach import ApproachLimits
from autopilot.navigation.leg_flight import LegFlight
from autopilot.navigation.legs import Leg, LegKind
from autopilot.params.store import ParamStore

DT = 0.004
LIM = ApproachLimits()


class Clock:
    def __init__(self):
        self.t_us = 0

    def __call__(self):
        return self.t_us


def _obs(rng, horizontal_ok=True):
    return Observation(float(rng.uniform(0, 10)), 0.0, 0.0, True, True, True, True,
                       pos_ne_m=tuple(float(x) for x in rng.normal(size=2)),
                       vel_ne_m_s=tuple(float(x) for x in rng.normal(scale=0.2, size=2)), horizontal_ok=horizontal_ok)


def _afresh(f, obs, in_air):
    saved, f._hold_guidance = f._hold_guidance, None
    try:
        return f.guidance(obs, in_air)
    finally:
        f._hold_guidance = saved


def test_the_guidance_is_the_one_built_afresh_on_a_random_flight():
    rng = np.random.default_rng(23)
    clock = Clock()
    f = LegFlight(clock, ParamStore(None).as_dict())
    obs = _obs(rng)
    f.hold((0.1, 0.2, -3.0), obs)
    hits = 0
    for k in range(12000):
        clock.t_us += 4000
        if k % 2000 == 0:  # a new plan near the setpoint: goto (sometimes with a heading), hold, land, takeoff
            target = tuple(float(x) for x in np.array(f.approach.p) + rng.normal(scale=0.05, size=3))
            kind = (LegKind.GOTO, LegKind.HOLD, LegKind.LAND, LegKind.TAKEOFF)[(k // 2000) % 4]
            psi = float(rng.uniform(-3, 3)) if k % 8000 == 0 else None
            f.set_plan([Leg(kind, target, hold_s=None, psi_rad=psi)], obs, fresh=k % 6000 == 0)
        if k % 97 == 0:
            obs = _obs(rng, horizontal_ok=bool(k % 5))
        in_air = k % 1100 > 50
        f.step(obs, in_air, DT, LIM)
        if k % 331 == 0:
            f.approach.p[2] += 5e-4  # set in place
        if k % 1419 == 0:
            f.end_takeoff(Leg(LegKind.TAKEOFF, (0.0, 0.0, f.approach.p[2] - 1e-4)))  # in place too
        if k % 233 == 0:
            f.approach.v[k % 3] = 0.0 if k % 2 else -0.0
        previous = f._hold_guidance
        first = f.guidance(obs, in_air)
        hits += previous is not None and first is previous[-1]
        assert repr(first) == repr(_afresh(f, obs, in_air)) == repr(f.guidance(obs, in_air)), k
    assert hits > 1500  # the holds at rest come from the cache


def test_a_hold_at_rest_builds_no_new_guidance_and_a_moved_setpoint_does():
    rng = np.random.default_rng(2)
    f = LegFlight(Clock(), ParamStore(None).as_dict())
    obs = _obs(rng)
    f.hold((0.5, 0.5, -2.0), obs)
    for _ in range(3000):
        f.step(obs, True, DT, LIM)
    g = f.guidance(obs, True)
    f.step(obs, True, DT, LIM)
    assert f.guidance(obs, True) is g and g.kind is GuidanceKind.HOLD and g.horizontal.pos_ne_m == (0.5, 0.5)
    f.approach.p[0] = math.nextafter(0.5, 1.0)  # one ulp
    moved = f.guidance(obs, True)
    assert moved is not g and moved.horizontal.pos_ne_m == (math.nextafter(0.5, 1.0), 0.5)
    f.approach.p[0] = -0.0
    f.approach.p[1] = 0.0
    zero = f.guidance(obs, True)
    f.approach.p[0] = 0.0  # equal to -0.0 but another float: built again, with its sign
    assert repr(f.guidance(obs, True).horizontal.pos_ne_m) == "(0.0, 0.0)"
    assert repr(zero.horizontal.pos_ne_m) == "(-0.0, 0.0)"
    assert f.guidance(obs, False).horizontal is None


def test_each_input_of_a_cached_guidance_set_in_place_builds_it_again():
    rng = np.random.default_rng(4)
    f = LegFlight(Clock(), ParamStore(None).as_dict())
    obs = _obs(rng)
    f.hold((0.5, 0.5, -2.0), obs)
    for _ in range(3000):
        f.step(obs, True, DT, LIM)
    a = f.approach
    for vec, i in [(a.p, 0), (a.p, 1), (a.p, 2), (a.v, 0), (a.v, 1), (a.v, 2), (a.a, 0), (a.a, 1), (None, 0)]:
        cached = f.guidance(obs, True)
        assert f.guidance(obs, True) is cached
        if vec is None:
            f.psi_rad = f.psi_rad + 0.25
        else:
            vec[i] = vec[i] + 0.25
        assert repr(f.guidance(obs, True)) == repr(_afresh(f, obs, True)) != repr(cached), (i, vec)
    cached = f.guidance(obs, True)
    f.set_plan([Leg(LegKind.GOTO, f.legs[0].target_ned_m, hold_s=None)], obs)  # the setpoint goes on, at rest
    assert f.guidance(obs, True).kind is GuidanceKind.NAVIGATE and cached.kind is GuidanceKind.HOLD


def test_the_acceptance_check_equals_within_acceptance_of_here_ned():
    from autopilot.navigation.leg_flight import here_ned
    from autopilot.navigation.legs import within_acceptance

    rng = np.random.default_rng(6)
    for k in range(3000):
        obs = Observation(float(rng.normal(scale=2.0)), pos_ne_m=tuple(rng.normal(scale=2.0, size=2)))  # numpy floats
        target = tuple(float(x) for x in rng.normal(scale=2.0, size=3))
        accept = [None if rng.random() < 0.5 else float(rng.uniform(0.1, 3.0)) for _ in range(2)]
        leg = Leg(LegKind.GOTO, target, accept_xy_m=accept[0], accept_z_m=accept[1])
        xy, z = float(rng.uniform(0.1, 3.0)), float(rng.uniform(0.1, 3.0))
        assert LegFlight._within_acceptance(leg, obs, xy, z) == within_acceptance(leg, here_ned(obs), xy, z), k


def test_the_heading_ramp_is_wrap_pi_of_the_clipped_turn():
    from quadrotor.frames import wrap_pi

    rng = np.random.default_rng(12)
    params = ParamStore(None).as_dict()
    f = LegFlight(Clock(), params)
    obs = _obs(rng)
    for k in range(3000):
        leg_psi = float(rng.uniform(-7.0, 7.0)) if k % 50 else f.psi_rad + 1e-9
        f.hold((0.0, 0.0, -2.0), obs)
        f.legs = [Leg(LegKind.HOLD, (0.0, 0.0, -2.0), hold_s=None, psi_rad=leg_psi)]
        f.psi_rad = float(rng.uniform(-4.0, 4.0)) if k % 3 else f.psi_rad
        dt = float(rng.uniform(0.0, 0.5))
        turn = math.radians(float(params["MPC_YAWRAUTO_MAX"])) * dt
        want = wrap_pi(f.psi_rad + max(-turn, min(turn, wrap_pi(leg_psi - f.psi_rad))))
        f.step(obs, True, dt, LIM)
        assert repr(f.psi_rad) == repr(want), k
