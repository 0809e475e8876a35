"""Shared description of the vehicle: physical parameters, mixer and frame conversions.

Both the plant (`sitl`) and the flight controller (`autopilot`) build their own instance of
`VehicleParams`, so that a controller model can differ from the plant truth (model mismatch).
"""
from quadrotor.airframe import VehicleParams, BRESCIANI

__all__ = ["VehicleParams", "BRESCIANI"]
