"""Horizontal flight: the position loop outside the LPV attitude/altitude loop, the setpoint
generator of the automatic modes, missions and the navigator (docs/control_schemes.md,
"Horizontal position loop"; docs/mavlink.md, "Modes" and "Missions")."""
