"""The controller setpoint of the moment: the flight mode's guidance (`Commander.guidance()`) and,
in OFFBOARD, the offboard client's setpoint, turned into one `AttitudeAltitudeSetpoint`.

Pure: guidance, offboard setpoint and vehicle time in, setpoint out.
"""
from __future__ import annotations

from autopilot.commander.types import Guidance, GuidanceKind
from autopilot.control.interface import AttitudeAltitudeSetpoint
from autopilot.mavlink.setpoints import OffboardSetpoint


def compose_setpoint(g: Guidance, offboard: OffboardSetpoint, now_us: int,
                     offboard_timeout_us: int) -> AttitudeAltitudeSetpoint:
    """The controller setpoint for the mode's guidance. In offboard, an altitude target counts
    while it is fresh (within COM_OF_LOSS_T), otherwise the thrust field's climb command does."""
    if g.kind is GuidanceKind.OFFBOARD:
        o = offboard
        fresh_alt = (o.altitude_m is not None and o.altitude_time_us is not None
                     and now_us - o.altitude_time_us <= offboard_timeout_us)
        psi = g.psi_rad if o.psi_rad is None else o.psi_rad
        if fresh_alt:  # extrapolated along its feed-forward rate (vz with z, else 0) since it arrived
            rate = o.altitude_rate_ff_m_s
            alt = o.altitude_m + rate * (now_us - o.altitude_time_us) * 1e-6
            return AttitudeAltitudeSetpoint(o.phi_rad, o.theta_rad, psi, alt, rate, o.body_rate_ff_rad_s)
        return AttitudeAltitudeSetpoint(o.phi_rad, o.theta_rad, psi, None, o.climb_rate_m_s, o.body_rate_ff_rad_s)
    if g.kind is GuidanceKind.LAND:
        return AttitudeAltitudeSetpoint(0.0, 0.0, g.psi_rad, None, g.climb_rate_m_s)
    return AttitudeAltitudeSetpoint(0.0, 0.0, g.psi_rad, g.altitude_m, 0.0)
