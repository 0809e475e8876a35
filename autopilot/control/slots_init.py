"""A faster `__init__` for the frozen, slotted value classes built every control period
(`AttitudeAltitudeSetpoint`, `ControlOutput`, `HorizontalTarget`, `HorizontalCommand`).

The `__init__` dataclasses generates for a frozen class stores each field with
`object.__setattr__(self, name, value)`, which looks the name up through the class on every call
(about 150 ns a field). The replacement calls each slot's own descriptor (`member.__set__`)
directly: the same signature, defaults and default factories, the same stored values, about
twice as fast. The instances stay frozen (assigning still raises `FrozenInstanceError`), and
equality, hashing, `repr`, pickling and `dataclasses.replace` are the dataclass's own. Only for
slotted dataclasses without `__post_init__`, init-less or keyword-only fields.
"""
from __future__ import annotations

import dataclasses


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
    exec(src, namespace)  # noqa: S102 - generated from the field names, as dataclasses does
    init = namespace["__init__"]
    init.__qualname__ = f"{cls.__qualname__}.__init__"
    init.__doc__ = cls.__init__.__doc__
    cls.__init__ = init
    return cls
