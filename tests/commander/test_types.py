"""`fast_frozen_init`: the same constructor as the dataclass's own (signature, defaults, values),
instances still frozen, equal and hashable alike; refused where it cannot be the same."""
import dataclasses
import inspect
import random

import pytest

from autopilot.battery import ChargeState
from autopilot.commander.types import Guidance, GuidanceKind, Observation
from autopilot.frozen_init import fast_frozen_init


def plain(cls):
    """The same fields as a dataclass with its generated __init__."""
    return dataclasses.make_dataclass(cls.__name__, [(f.name, f.type, f) for f in dataclasses.fields(cls)],
                                      frozen=True)


@pytest.mark.parametrize("cls", [Observation, Guidance])
def test_same_signature_as_the_generated_init(cls):
    want = inspect.signature(plain(cls).__init__)
    got = inspect.signature(cls.__init__)
    assert [(p.name, p.default, p.kind) for p in got.parameters.values()] == \
           [(p.name, p.default, p.kind) for p in want.parameters.values()]


def test_same_values_equality_hash_and_frozen():
    rng = random.Random(3)
    ref = plain(Observation)
    names = [f.name for f in dataclasses.fields(Observation)]
    for _ in range(200):
        values = {n: rng.choice([0.5, True, None, (1.0, 2.0), ChargeState.LOW, "gyro stuck"]) for n in names}
        keep = rng.randrange(len(names) + 1)
        positional = [values[n] for n in names[:keep]]
        keywords = {n: values[n] for n in names[keep:] if rng.random() < 0.5}
        a, b = Observation(*positional, **keywords), ref(*positional, **keywords)
        assert dataclasses.astuple(a) == dataclasses.astuple(b)
        assert a == Observation(*positional, **keywords) and hash(a) == hash(Observation(*positional, **keywords))
        with pytest.raises(dataclasses.FrozenInstanceError):
            a.altitude_m = 1.0
    assert Guidance(GuidanceKind.HOLD, 2.0) == Guidance(kind=GuidanceKind.HOLD, altitude_m=2.0)
    assert dataclasses.replace(Observation(), altitude_m=3.0).altitude_m == 3.0
    with pytest.raises(TypeError):
        Guidance()  # kind has no default
    with pytest.raises(TypeError):
        Observation(unknown=1)


def test_refused_where_it_cannot_be_the_same():
    @dataclasses.dataclass(frozen=True)
    class WithFactory:
        x: list = dataclasses.field(default_factory=list)

    @dataclasses.dataclass(frozen=True)
    class WithPostInit:
        x: int = 0

        def __post_init__(self):
            pass

    for cls in (WithFactory, WithPostInit):
        with pytest.raises(TypeError):
            fast_frozen_init(cls)


def test_observation_from_fields_is_the_constructed_observation():
    from autopilot.commander.types import observation_from_fields
    rng = random.Random(5)
    names = [f.name for f in dataclasses.fields(Observation)]
    for _ in range(200):
        values = {n: rng.choice([0.5, -1.25, True, False, None, (1.0, 2.0), ChargeState.LOW, "gyro stuck"])
                  for n in names}
        a, b = observation_from_fields(dict(values)), Observation(**values)
        assert type(a) is Observation and a == b and hash(a) == hash(b) and repr(a) == repr(b)
        assert vars(a) == vars(b) and list(vars(a)) == list(vars(b))
        assert dataclasses.replace(a, altitude_m=3.0) == dataclasses.replace(b, altitude_m=3.0)
        with pytest.raises(dataclasses.FrozenInstanceError):
            a.altitude_m = 1.0
