"""The MAVLink shell: links (UDP/serial), the message dispatch table, command and parameter
protocols, telemetry streams. Everything here is I/O or message mapping; no control law."""
