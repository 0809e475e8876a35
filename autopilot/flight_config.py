"""What the parameters build: the verified gain design, the controller and the estimator, and
how a parameter change reaches them.

- DESIGN parameters (the LMI region, the box, the integrators, the prefilter, the loop rate) are
  refused while armed; a change re-designs the gains in a background worker
  (`autopilot.gains.DesignManager`) and the controller is rebuilt once the new design is verified.
- CONTROLLER parameters (scheme, limits, the estimator's) are refused while armed; a change
  rebuilds the controller (and the estimator, for LPV_EST and the estimator's own parameters).
- RUNTIME parameters are read where they are used, at any time.

Operator notices (STATUSTEXT) are queued and drained by the GCS services.
"""
from __future__ import annotations

import logging
import math
from typing import Any, Callable, Mapping

from autopilot.estimation.ekf_config import EKF2_PARAMS
from autopilot.estimation.interface import Estimator, EstimatorKind
from autopilot.estimation.truth import TruthEstimator
from autopilot.gains import DesignKey, DesignManager, region_problem
from autopilot.params.store import ParamStore
from autopilot.params.table import ParamGroup, ParamSpec
from autopilot.params.derived import DerivedParams
from px4.wire import Severity
from quadrotor.airframe import VehicleParams

log = logging.getLogger(__name__)

ControllerFactory = Callable[..., Any]  # (scheme, design, vehicle, limits, loop_hz, [integrator_limits])
EstimatorFactory = Callable[[Mapping[str, float]], Estimator]


def reference_limits_from_params(p: Mapping[str, float]):
    from autopilot.control.limits import ReferenceLimits

    return ReferenceLimits().replace(max_tilt_rad=math.radians(p["LPV_TILT_MAX"]),
                                     max_climb_rate_m_s=max(p["MPC_Z_VEL_MAX_UP"], p["MPC_Z_VEL_MAX_DN"]))


def integrator_limits_from_params(p: Mapping[str, float]):
    from autopilot.control.integral import IntegratorLimits

    return IntegratorLimits(z_max_m_s=float(p["LPV_INT_ZMAX"]), angle_max_rad_s=float(p["LPV_INT_AMAX"]))


def default_controller_factory(scheme: int, design: Any, vehicle: VehicleParams, limits: Any, loop_hz: float,
                               integrator_limits: Any = None):
    from autopilot.control.factory import make_controller
    from autopilot.control.integral import IntegratorLimits

    return make_controller(scheme, design, vehicle, limits, loop_hz,
                           integrator_limits=integrator_limits or IntegratorLimits())


def default_estimator_factory(p: Mapping[str, float]) -> Estimator:
    """The state source LPV_EST selects: the plant's ground truth, or the EKF with the EKF2_*
    parameters of the moment."""
    if EstimatorKind(int(p["LPV_EST"])) is EstimatorKind.TRUTH:
        return TruthEstimator()
    from autopilot.estimation.ekf import Ekf
    from autopilot.estimation.ekf_config import EkfConfig

    return Ekf(EkfConfig.from_params({name: p[name] for name in EKF2_PARAMS}))


ESTIMATOR_PARAMS = frozenset({"LPV_EST", *EKF2_PARAMS})


class FlightConfiguration:
    """The design, controller and estimator the parameters ask for (module docstring).

    Parameters
    ----------
    params : the parameter store (this object registers its veto and listener)
    vehicle : the controller's model of the vehicle
    designs : the gain-design manager
    armed : whether the vehicle is armed now (design and controller parameters are refused then)
    controller_factory, estimator_factory : how to build them (injectable for tests)
    """

    def __init__(self, params: ParamStore, vehicle: VehicleParams, designs: DesignManager,
                 armed: Callable[[], bool], controller_factory: ControllerFactory = default_controller_factory,
                 estimator_factory: EstimatorFactory = default_estimator_factory) -> None:
        self.params = params
        self._design_key = DerivedParams(params, DesignKey.from_params)  # the design the parameters ask for
        self._gains_verified_for: tuple | None = None  # (key, manager, active key, active design, verified)
        self.vehicle = vehicle
        self.designs = designs
        self._armed = armed
        self._controller_factory = controller_factory
        self._estimator_factory = estimator_factory
        self.controller: Any = None
        self.controller_error = ""
        self.estimator: Estimator = estimator_factory(params)
        self._notices: list[tuple[Severity, str]] = []
        self._controller_listeners: list[Callable[[Any], None]] = []
        self._estimator_listeners: list[Callable[[Estimator], None]] = []
        self._design_listeners: list[Callable[[], None]] = []
        params.add_veto(self._veto)
        params.add_listener(self._on_param_change)

    # ---- wiring ---------------------------------------------------------------------------------
    def on_controller(self, listener: Callable[[Any], None]) -> None:
        """Call `listener(controller)` whenever the controller is rebuilt (None: unavailable)."""
        self._controller_listeners.append(listener)

    def on_estimator(self, listener: Callable[[Estimator], None]) -> None:
        self._estimator_listeners.append(listener)

    def on_design_parameters(self, listener: Callable[[], None]) -> None:
        """Call `listener()` after any DESIGN parameter changed (e.g. the loop rate)."""
        self._design_listeners.append(listener)

    def has_notices(self) -> bool:
        """A notice is waiting for `drain_notices` (the service tick's cheap check)."""
        return bool(self._notices)

    def drain_notices(self) -> list[tuple[Severity, str]]:
        out, self._notices = self._notices, []
        return out

    # ---- life cycle -----------------------------------------------------------------------------
    def start(self) -> str | None:
        """Load or synthesise the gains for the active parameters (blocking) and build the
        controller. Returns an error text when the vehicle cannot fly yet (it still runs)."""
        err = self.designs.load_blocking(DesignKey.from_params(self.params))
        if err is None:
            self._rebuild_controller()
        else:
            self._notices.append((Severity.ERROR, "Gains unavailable: " + err[:30]))
        for w in self.params.load_warnings:
            self._notices.append((Severity.WARNING, w[:50]))
        return err or (self.controller_error or None)

    def gains_verified(self) -> bool:
        """`designs.verified_for(the parameters' design key)`, asked every observation: the answer
        is kept until the key (a new object after a parameter change) or the manager's active
        design (replaced, never mutated) is another object."""
        key, d = self._design_key(), self.designs
        cached = self._gains_verified_for
        if (cached is not None and cached[0] is key and cached[1] is d and cached[2] is d.active_key
                and cached[3] is d.active_design):
            return cached[4]
        verified = d.verified_for(key)
        self._gains_verified_for = (key, d, d.active_key, d.active_design, verified)
        return verified

    def poll_designs(self) -> None:
        """A background design finished: swap it in (if it is still the one asked for) and say so."""
        done = self.designs.poll()
        if done is None:
            return
        key, swapped, text = done
        if swapped and key == DesignKey.from_params(self.params):
            self._rebuild_controller()
        self._notices.append((Severity.INFO if swapped else Severity.ERROR, text[:50]))
        if not self.gains_verified():  # the parameters moved on while the job ran
            self.designs.request(DesignKey.from_params(self.params))

    def close(self) -> None:
        self.designs.close()

    # ---- parameters -------------------------------------------------------------------------------
    def _veto(self, spec: ParamSpec, value: float) -> str | None:
        if spec.group is not ParamGroup.RUNTIME and self._armed():
            return "refused while armed"
        if spec.group is ParamGroup.DESIGN:
            candidate = {**self.params.as_dict(), spec.name: value}
            problem = region_problem(candidate, self.vehicle)
            if problem is not None:  # STATUSTEXT is short: name the cause, log the details
                log.info("refused %s=%g: %s", spec.name, value, problem)
                if "prefilter pole" in problem:
                    return f"region lacks pole -{DesignKey.from_params(candidate).options().prefilter_pole_rad_s(self.vehicle):g}"
                return "invalid LMI design"
        return None

    def _on_param_change(self, spec: ParamSpec, value: float) -> None:
        if spec.group is ParamGroup.DESIGN:
            for listener in self._design_listeners:
                listener()
            key = DesignKey.from_params(self.params)
            self.designs.forget_failures()
            if self.designs.verified_for(key):
                self._rebuild_controller()
            elif self.designs.request(key):
                self._notices.append((Severity.INFO, "Gains: designing for new parameters"))
        elif spec.group is ParamGroup.CONTROLLER:
            if spec.name in ESTIMATOR_PARAMS:
                self.estimator = self._estimator_factory(self.params)
                for listener in self._estimator_listeners:
                    listener(self.estimator)
            self._rebuild_controller()

    def _rebuild_controller(self) -> None:
        design = self.designs.active_design
        if design is None:
            self.controller, self.controller_error = None, "no verified design"
        else:
            try:
                self.controller = self._controller_factory(int(self.params["LPV_SCHEME"]), design, self.vehicle,
                                                           reference_limits_from_params(self.params),
                                                           float(self.params["LPV_RATE_HZ"]),
                                                           integrator_limits_from_params(self.params))
                self.controller_error = ""
            except Exception as exc:  # the controller package missing or refusing the design
                self.controller, self.controller_error = None, f"{type(exc).__name__}: {exc}"
                log.warning("controller unavailable: %s", self.controller_error)
        for listener in self._controller_listeners:
            listener(self.controller)
