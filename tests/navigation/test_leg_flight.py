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
    assert repr(f.guidance(obs, True).horizontal.pos_ne_m) == "(0.0, 0.0)" and repr(zero.horizontal.pos_ne_m) == "(-0.0, 0.0)"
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
