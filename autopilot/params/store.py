"""Parameter values: validation against the table and atomic persistence (write temp + os.replace)."""
from __future__ import annotations

import enum
import json
import logging
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable, Mapping

from autopilot.atomic_file import replace_file
from autopilot.params.table import BY_NAME, PARAMS, ParamSpec
from px4.wire import ParamType

log = logging.getLogger(__name__)


class SetResult(enum.Enum):
    ACCEPTED = "accepted"
    UNCHANGED = "unchanged"  # same value again (idempotent)
    UNKNOWN_NAME = "unknown name"
    OUT_OF_RANGE = "out of range"
    REFUSED = "refused"  # a veto (e.g. design parameter while armed)


@dataclass(frozen=True)
class SetOutcome:
    result: SetResult
    spec: ParamSpec | None
    value: float  # the value now in force (unchanged on refusal; NaN for unknown names)
    reason: str = ""

    @property
    def ok(self) -> bool:
        return self.result in (SetResult.ACCEPTED, SetResult.UNCHANGED)


# A veto returns a reason to refuse the change, or None to allow it.
Veto = Callable[[ParamSpec, float], "str | None"]
Listener = Callable[[ParamSpec, float], None]


class ParamStore:
    """The values of all parameters in `PARAMS`, validated and optionally persisted to `path`.

    The file is JSON `{name: value}` with every parameter; it is rewritten atomically after each
    accepted change. Unknown names or invalid values in the file are ignored (logged) so that a
    hand-edited or old file cannot stop the vehicle from starting.
    """

    def __init__(self, path: str | os.PathLike | None = None, specs: Iterable[ParamSpec] = PARAMS) -> None:
        self._specs = tuple(specs)
        self._by_name = {p.name: p for p in self._specs}
        self._values: dict[str, float] = {p.name: float(p.default) for p in self._specs}
        self._path = Path(path) if path is not None else None
        self._vetoes: list[Veto] = []
        self._listeners: list[Listener] = []
        self.load_warnings: list[str] = []
        if self._path is not None and self._path.exists():
            self._load()

    # ---- reading ---------------------------------------------------------------------------
    @property
    def specs(self) -> tuple[ParamSpec, ...]:
        return self._specs

    def __getitem__(self, name: str) -> float:
        return self._values[name]

    def as_dict(self) -> dict[str, float]:
        return dict(self._values)

    def index_of(self, name: str) -> int:
        for i, p in enumerate(self._specs):
            if p.name == name:
                return i
        raise KeyError(name)

    # ---- hooks -------------------------------------------------------------------------------
    def add_veto(self, veto: Veto) -> None:
        self._vetoes.append(veto)

    def add_listener(self, listener: Listener) -> None:
        self._listeners.append(listener)

    # ---- writing -----------------------------------------------------------------------------
    def set(self, name: str, value: float) -> SetOutcome:
        spec = self._by_name.get(name)
        if spec is None:
            return SetOutcome(SetResult.UNKNOWN_NAME, None, math.nan, f"unknown parameter {name}")
        current = self._values[name]
        if spec.type is ParamType.INT32 and math.isfinite(value) and abs(value - round(value)) < 1e-6:
            value = float(round(value))
        if not spec.accepts(value):
            return SetOutcome(SetResult.OUT_OF_RANGE, spec, current,
                              f"{value:g} not in [{spec.min:g}, {spec.max:g}]")
        if value == current:
            return SetOutcome(SetResult.UNCHANGED, spec, current)
        for veto in self._vetoes:
            reason = veto(spec, value)
            if reason:
                return SetOutcome(SetResult.REFUSED, spec, current, reason)
        self._values[name] = float(value)
        try:
            self.save()
        finally:  # in force even when the file could not be written: whoever derives from it must know
            for listener in self._listeners:
                listener(spec, float(value))
        return SetOutcome(SetResult.ACCEPTED, spec, float(value))

    def save(self) -> None:
        """Write all values atomically: a temp file in the same folder, fsync, os.replace."""
        if self._path is None:
            return
        replace_file(self._path, json.dumps(self._values, indent=1, sort_keys=True).encode())

    def _load(self) -> None:
        assert self._path is not None
        try:
            data = json.loads(self._path.read_text())
            if not isinstance(data, Mapping):
                raise ValueError("not a JSON object")
        except (OSError, ValueError) as exc:
            self.load_warnings.append(f"params file {self._path} unreadable ({exc}); defaults used")
            log.warning(self.load_warnings[-1])
            return
        for name, raw in data.items():
            spec = self._by_name.get(name)
            if spec is None:
                self.load_warnings.append(f"params file: unknown parameter {name!r} ignored")
                continue
            try:
                value = float(raw)
            except (TypeError, ValueError):
                value = math.nan
            if not spec.accepts(value):
                self.load_warnings.append(f"params file: {name}={raw!r} invalid; default kept")
                continue
            self._values[name] = value
        for w in self.load_warnings:
            log.warning(w)


__all__ = ["ParamStore", "SetOutcome", "SetResult", "BY_NAME"]
