"""The plant models as values: a vector field plus its state layout helpers."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from sitl import fast_physics, rigid_body, thesis_model


@dataclass(frozen=True)
class PlantModel:
    """One plant model: `f(t, x, u, params)` and how to read and build its state.

    Both models keep NED position in x[0:3] and NED velocity in x[3:6].
    """

    name: str
    n_states: int
    f: Callable
    rotor: slice
    normalize_attitude: Callable  # in place, after every step
    from_kinematics: Callable  # (pos, vel, q, omega, rotor) -> state list
    kinematics: Callable  # state list -> (pos, vel, q, omega, rotor)
    fast_steps: Callable | None = None  # compiled `Plant.step` (sitl.fast_physics), None: Python only
    fast_truth: Callable | None = None  # compiled `Plant.truth` values


RIGID = PlantModel(
    "rigid",
    rigid_body.N_STATES,
    rigid_body.rigid_body_f,
    rigid_body.ROTOR,
    rigid_body.normalize_attitude,
    rigid_body.from_kinematics,
    rigid_body.kinematics,
    fast_physics.rigid_steps,
    fast_physics.rigid_truth,
)
THESIS = PlantModel(
    "thesis",
    thesis_model.N_STATES,
    thesis_model.thesis_f,
    thesis_model.ROTOR,
    thesis_model.normalize_attitude,
    thesis_model.from_kinematics,
    thesis_model.kinematics,
    fast_physics.thesis_steps,
    fast_physics.thesis_truth,
)
MODELS = {m.name: m for m in (RIGID, THESIS)}


def model_by_name(name: str) -> PlantModel:
    try:
        return MODELS[name]
    except KeyError:
        raise ValueError(f"unknown plant model {name!r}: choose one of {sorted(MODELS)}") from None
