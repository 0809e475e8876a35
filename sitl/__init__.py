"""The SITL plant: quadrotor physics, sensors, and the `lpv-sitl` MAVLink HIL process.

Layers (docs/sitl.md): physics (`rigid_body`, `thesis_model`, `integrator`, `plant`,
`environment`) and `sensors` never import pymavlink; `hil_bridge` packs and parses MAVLink;
`sampler`, `server` and `cli` are the process shell; `simulate` couples the same plant to a
controller object in process.
"""
