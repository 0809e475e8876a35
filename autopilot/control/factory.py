"""Build one of the three LPV attitude/altitude controllers from a verified gain design."""
from __future__ import annotations

from autopilot.control.feedback_feedforward import FeedbackFeedforward
from autopilot.control.integral import IntegratorLimits
from autopilot.control.interface import AttitudeAltitudeController
from autopilot.control.limits import ReferenceLimits
from autopilot.control.lpv_controller import LpvController
from autopilot.control.model_matching import ModelMatching
from autopilot.control.model_reference import ModelReference
from autopilot.control.reference import Trajectory
from autopilot.lpv.model import LpvModel
from quadrotor.airframe import VehicleParams

SCHEMES: dict[int, type[LpvController]] = {1: FeedbackFeedforward, 2: ModelReference, 3: ModelMatching}


class UnknownScheme(ValueError):
    """The scheme number is not 1, 2 or 3."""


def make_controller(
    scheme: int,
    design,
    vehicle: VehicleParams,
    limits: ReferenceLimits,
    loop_hz: float,
    *,
    trajectory: Trajectory | None = None,
    feedforward: str = "rigid",
    integrator_limits: IntegratorLimits = IntegratorLimits(),
    fast: bool = True,
) -> AttitudeAltitudeController:
    """The controller of thesis scheme 1 (4.12), 2 (4.13–4.14) or 3 (4.15–4.16).

    Parameters
    ----------
    scheme : 1 feedback + feed-forward, 2 model reference, 3 model reference with model matching
    design : the verified LMI gain design (`autopilot.lpv.design.VerifiedDesign`); the controller
        gets its own schedule, `design.new_schedule()`, so two controllers never share buffers
    vehicle : the controller's vehicle parameters (the design model's)
    limits : reference generator limits
    loop_hz : control rate [Hz]
    trajectory : optional analytic reference r(t) (then setpoints are ignored)
    feedforward : "rigid" (exact rigid-body inversion, default) or "design" (the thesis' design
        model) for the feed-forward rotor speeds (`autopilot.control.feedforward`)
    integrator_limits : clamps of the integral action (used when the design has integrators)
    fast : the step compiled (`autopilot.control.fast_controller`, the default; all schemes but
        scheme 2 with the design-model reference); False gives the plain-float classes it is
        tested against

    The controller's model has the design's parameterisation and options (integrators, prefilter)
    with `vehicle`'s parameters.
    """
    try:
        cls = SCHEMES[int(scheme)]
    except (KeyError, TypeError, ValueError):
        raise UnknownScheme(f"scheme must be 1, 2 or 3, got {scheme!r}") from None
    if fast:
        from autopilot.control.fast_controller import compiled_class

        cls = compiled_class(int(scheme), feedforward) or cls
    schedule = design.new_schedule()
    model = LpvModel(vehicle, design.box.parameterisation, design.model.options)
    return cls(schedule, schedule.polytope, model, vehicle, limits, loop_hz,
               trajectory=trajectory, feedforward=feedforward, integrator_limits=integrator_limits)
