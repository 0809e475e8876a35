"""The controller setpoint of the moment: the flight mode's guidance (`Commander.guidance()`) and,
in OFFBOARD, the offboard client's setpoint, turned into one `AttitudeAltitudeSetpoint`.

Pure: guidance, offboard setpoint and vehicle time in, setpoint out.
"""
from __future__ import annotations

from autopilot.commander.types import Guidance, GuidanceKind
from autopilot.control.interface import AttitudeAltitudeSetpoint
from autopilot.mavlink.setpoints import OffboardSetpoint
from autopilot.offboard_trajectory import OffboardTrajectory, finite_rows


def compose_setpoint(g: Guidance, offboard: OffboardSetpoint, now_us: int, offboard_timeout_us: int,
                     trajectory: OffboardTrajectory | None = None) -> AttitudeAltitudeSetpoint:
    """The controller setpoint for the mode's guidance. In offboard, an altitude target counts
    while it is fresh (within COM_OF_LOSS_T), otherwise the thrust field's climb command does.
    With a `trajectory` (LPV_OFB_TRAJ = 1) its reconstructed value and derivatives at `now_us`
    are handed on as the reference of each channel it has samples for."""
    if g.kind is GuidanceKind.OFFBOARD:
        o = offboard
        fresh_alt = (o.altitude_m is not None and o.altitude_time_us is not None
                     and now_us - o.altitude_time_us <= offboard_timeout_us)
        psi = g.psi_rad if o.psi_rad is None else o.psi_rad
        att_ref = alt_ref = None
        if trajectory is not None:
            att_ref = trajectory.attitude_rows(now_us)
            alt_ref = trajectory.altitude_row(now_us) if fresh_alt else None
            att_ref, alt_ref = (att_ref if finite_rows(att_ref) else None), (alt_ref if finite_rows([alt_ref]) else None)
        if fresh_alt:  # extrapolated along its feed-forward rate (vz with z, else 0) since it arrived
            rate = o.altitude_rate_ff_m_s
            alt = o.altitude_m + rate * (now_us - o.altitude_time_us) * 1e-6
            return AttitudeAltitudeSetpoint(o.phi_rad, o.theta_rad, psi, alt, rate, o.body_rate_ff_rad_s,
                                            att_ref, alt_ref)
        return AttitudeAltitudeSetpoint(o.phi_rad, o.theta_rad, psi, None, o.climb_rate_m_s, o.body_rate_ff_rad_s,
                                        att_ref)
    if g.kind is GuidanceKind.LAND:
        return AttitudeAltitudeSetpoint(0.0, 0.0, g.psi_rad, None, g.climb_rate_m_s)
    return AttitudeAltitudeSetpoint(0.0, 0.0, g.psi_rad, g.altitude_m, 0.0)
