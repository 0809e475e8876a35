"""The flight modes this vehicle flies, out of PX4's (`px4.modes`, docs/mavlink.md).

Which modes the commander accepts is a property of this vehicle, not of the wire: a ground station
may ask for any PX4 mode (`px4.modes.FlightMode`); the others are refused with a STATUSTEXT.
"""
from __future__ import annotations

from px4.modes import FlightMode

SUPPORTED_MODES = frozenset({FlightMode.ALTCTL, FlightMode.POSCTL, FlightMode.OFFBOARD, FlightMode.AUTO_TAKEOFF,
                             FlightMode.AUTO_LOITER, FlightMode.AUTO_LAND, FlightMode.AUTO_MISSION,
                             FlightMode.AUTO_RTL})
