"""PX4's conventions on the MAVLink wire, shared by the autopilot, the plant and the ground-station
scripts: flight modes and their HEARTBEAT encoding (`modes`), and the small constants and codecs
every side must agree on (`wire`: the force-arm code, MAV_SEVERITY, parameter encoding, HIL flags).
See docs/mavlink.md. No sockets, no state."""
