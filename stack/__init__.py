"""`lpv-fly`: the SITL stack as a user runs it (plant + autopilot processes, like PX4's `make px4_sitl`)."""
