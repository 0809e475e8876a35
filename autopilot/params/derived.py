"""Values derived from parameters (a time in µs from one in seconds, an angle in radians, an
action from its number, the horizontal loop's gains, the design key), computed once and again
only after a parameter changed, instead of on every control step or observation.

A `ParamStore` tells of every accepted change (`add_listener`, autopilot/params/store.py); any
other mapping (a plain dict, as tests pass) has no such hook, so for it the values are derived
afresh at every call: exactly what reading the parameters each time gives. The listener holds the
cache weakly, so a long-lived store does not keep every user it served alive.
"""
from __future__ import annotations

import weakref
from typing import Callable, Generic, Mapping, TypeVar

T = TypeVar("T")


class DerivedParams(Generic[T]):
    """`derive(params)` memoised until the next parameter change (module docstring)."""

    def __init__(self, params: Mapping[str, float], derive: Callable[[Mapping[str, float]], T]) -> None:
        self._params, self._derive = params, derive
        self._value: T | None = None
        add_listener = getattr(params, "add_listener", None)
        self._hooked = callable(add_listener)
        if self._hooked:
            ref = weakref.ref(self)

            def changed(_spec, _value) -> None:
                cache = ref()
                if cache is not None:
                    cache._value = None
            add_listener(changed)

    def __call__(self) -> T:
        value = self._value
        if value is None:
            value = self._derive(self._params)
            if self._hooked:
                self._value = value
        return value
