"""Faster `__init__`s for frozen dataclasses built every control period.

The `__init__` dataclasses generates for a frozen class stores each field with
`object.__setattr__(self, name, value)`, which looks the name up through the class on every call
(about 100-150 ns a field). The replacements have the same signature, defaults and stored values;
the instances stay frozen (assigning still raises `FrozenInstanceError`), and equality, hashing,
`repr`, pickling and `dataclasses.replace` are the dataclass's own.

- `fast_frozen_init`: classes with an instance dict (`Observation`, `Guidance`): the dict filled
  in one `update`. Not for slots, default factories, init-less or keyword-only fields, or
  `__post_init__`.
- `fast_slots_init`: slotted classes (`AttitudeAltitudeSetpoint`, `ControlOutput`,
  `HorizontalTarget`, `HorizontalCommand`): each slot's own descriptor (`member.__set__`) called
  directly. Not for classes without slots, init-less or keyword-only fields, or `__post_init__`.
"""
from __future__ import annotations

import dataclasses


def _install(cls, src: str, namespace: dict):
    """Compile the generated `__init__` source and make it `cls`'s own."""
    exec(src, namespace)  # noqa: S102 - generated from the field names, as dataclasses does
    init = namespace["__init__"]
    init.__qualname__ = f"{cls.__qualname__}.__init__"
    init.__doc__ = cls.__init__.__doc__
    cls.__init__ = init
    return cls


def fast_frozen_init(cls):
    """Give the frozen dataclass `cls` an `__init__` that fills the instance's dict in one go.

    The generated one calls `object.__setattr__` once per field (frozen): about 2 µs for an
    `Observation`'s 20 fields, built every control step. The replacement has the same signature
    and defaults and stores the same values; the instances stay frozen (assigning still raises),
    and equality, hashing, `repr` and `dataclasses.replace` are the dataclass's own. Only for
    dataclasses without slots, default factories, keyword-only fields or `__post_init__`."""
    fields = dataclasses.fields(cls)
    if (hasattr(cls, "__slots__") or hasattr(cls, "__post_init__")
            or any(f.default_factory is not dataclasses.MISSING or not f.init or f.kw_only for f in fields)):
        raise TypeError(f"{cls.__name__}: fast_frozen_init needs plain fields")
    names = [f.name for f in fields]
    params = ", ".join(f.name if f.default is dataclasses.MISSING else f"{f.name}=_default_{f.name}" for f in fields)
    src = (f"def __init__(self, {params}):\n"
           f"    self.__dict__.update({{{', '.join(f'{n!r}: {n}' for n in names)}}})\n")
    namespace = {f"_default_{f.name}": f.default for f in fields if f.default is not dataclasses.MISSING}
    return _install(cls, src, namespace)


def fast_slots_init(cls):
    """Replace the `__init__` of the frozen slotted dataclass `cls` (module docstring)."""
    fields = dataclasses.fields(cls)
    if (not hasattr(cls, "__slots__") or hasattr(cls, "__post_init__")
            or any(not f.init or f.kw_only for f in fields)):
        raise TypeError(f"{cls.__name__}: fast_slots_init needs a slotted dataclass with plain fields")
    namespace: dict[str, object] = {"_MISSING": dataclasses.MISSING}
    params, body = [], []
    for f in fields:
        namespace[f"_set_{f.name}"] = cls.__dict__[f.name].__set__
        if f.default_factory is not dataclasses.MISSING:
            namespace[f"_factory_{f.name}"] = f.default_factory
            params.append(f"{f.name}=_MISSING")
            body.append(f"    _set_{f.name}(self, _factory_{f.name}() if {f.name} is _MISSING else {f.name})")
        elif f.default is not dataclasses.MISSING:
            namespace[f"_default_{f.name}"] = f.default
            params.append(f"{f.name}=_default_{f.name}")
            body.append(f"    _set_{f.name}(self, {f.name})")
        else:
            params.append(f.name)
            body.append(f"    _set_{f.name}(self, {f.name})")
    src = f"def __init__(self, {', '.join(params)}):\n" + "\n".join(body or ["    pass"]) + "\n"
    return _install(cls, src, namespace)
