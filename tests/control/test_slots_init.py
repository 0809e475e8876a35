"""`fast_slots_init`: the per-period value classes built through their slots store what the
dataclass's own `__init__` stores, stay frozen and keep their defaults and factories."""
import dataclasses
import math

import numpy as np
import pytest

from autopilot.control.interface import AttitudeAltitudeSetpoint, ControlOutput
from autopilot.frozen_init import fast_slots_init
from autopilot.navigation.position_control import HorizontalCommand
from autopilot.navigation.types import HorizontalTarget


def _twin(cls):
    """The same dataclass with the generated `__init__`."""
    spec = []
    for f in dataclasses.fields(cls):
        if f.default_factory is not dataclasses.MISSING:
            spec.append((f.name, f.type, dataclasses.field(default_factory=f.default_factory)))
        elif f.default is not dataclasses.MISSING:
            spec.append((f.name, f.type, dataclasses.field(default=f.default)))
        else:
            spec.append((f.name, f.type))
    return dataclasses.make_dataclass(cls.__name__ + "Twin", spec, frozen=True, slots=True)


def _values(obj):
    return [getattr(obj, f.name) for f in dataclasses.fields(obj)]


@pytest.mark.parametrize("cls", [AttitudeAltitudeSetpoint, ControlOutput, HorizontalTarget, HorizontalCommand])
def test_the_fields_are_stored_as_the_generated_init_stores_them(cls):
    twin = _twin(cls)
    rng = np.random.default_rng(1)
    fields = dataclasses.fields(cls)
    required = [f for f in fields if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING]
    for k in range(200):
        n = len(required) + int(rng.integers(0, len(fields) - len(required) + 1))
        args = [object() if k % 3 else float(rng.normal()) for _ in range(n)]
        a, b = cls(*args), twin(*args)
        assert all(x is y for x, y in zip(_values(a)[:n], _values(b)[:n]))
        for x, y in zip(_values(a)[n:], _values(b)[n:]):  # defaults and fresh factory values
            assert repr(x) == repr(y) and (type(x) is not np.ndarray or x is not y)
        kwargs = {f.name: float(k) for f in fields[:n]}
        assert _values(cls(**kwargs))[:n] == _values(twin(**kwargs))[:n]
    with pytest.raises(TypeError):
        cls(*range(len(fields) + 1))
    with pytest.raises(TypeError):
        cls(**{f.name: 0.0 for f in fields}, unknown=1)
    obj = cls(*[0.0] * len(required))
    with pytest.raises(dataclasses.FrozenInstanceError):
        setattr(obj, fields[0].name, 1.0)
    assert dataclasses.replace(obj) == obj or any(isinstance(v, np.ndarray) for v in _values(obj))


def test_equality_hash_and_replace_are_the_dataclass_ones():
    a = AttitudeAltitudeSetpoint(0.1, -0.2, math.pi, None, 0.5)
    assert a == AttitudeAltitudeSetpoint(0.1, -0.2, math.pi, None, 0.5) and hash(a) == hash(dataclasses.replace(a))
    assert dataclasses.replace(a, altitude_m=3.0).altitude_m == 3.0 and a.altitude_m is None
    assert HorizontalTarget((1.0, 2.0)).finite() and ControlOutput(1, 2, 3, False).x_ref.shape == (12,)


def test_classes_it_cannot_serve_are_refused():
    @dataclasses.dataclass(frozen=True)
    class NoSlots:
        x: float = 0.0

    @dataclasses.dataclass(frozen=True, slots=True)
    class Checked:
        x: float = 0.0

        def __post_init__(self):
            pass

    for cls in (NoSlots, Checked):
        with pytest.raises(TypeError):
            fast_slots_init(cls)
