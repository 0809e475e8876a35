"""A logged topic: its fields, PX4's wire layout of them, and how one sample becomes a 'D' payload.

The caller hands a sample as a flat sequence of the topic's *live* values (arrays flattened, in the
order the fields are declared); the topic adds its timestamp, the *fixed* fields (constants PX4
has but this vehicle does not produce) and the *derived* ones (computed off the hot path) and packs
them in wire order.

Wire order is PX4's uORB layout (`Tools/msg/px_generate_uorb_topic_helper.py`): fields sorted by
the size of their element type, largest first (a stable sort, so equal sizes keep the .msg order),
then `uint8_t[n] _padding0` to a multiple of 8 bytes. The padding field is in the format but, as PX4
does (`o_size_no_padding`), not in the data: the ULog spec allows a trailing padding field to be
left out of every 'D' message.

`Topic.data_packer(msg_id)` is the per-step fast path: a function generated for one topic and one
subscription that takes the sample as positional arguments and returns the complete 'D' message
in one `struct.pack` call (header, msg_id, wire order, the fixed fields as pre-packed bytes runs).
`pack` and `pack_reference` are what it is tested against.
"""
from __future__ import annotations

import enum
import math
import operator
import struct
from dataclasses import dataclass, field
from typing import Any, Callable, NamedTuple, Sequence

from autopilot.ulog.format import C_TYPES, MAX_PAYLOAD, MessageType, UlogEncodeError

TIMESTAMP = "timestamp"
NAN = math.nan
DATA_TYPE = MessageType.DATA.value[0]  # the 'D' type byte


class FieldKind(enum.Enum):
    LIVE = "live"  # supplied by the caller in every sample
    FIXED = "fixed"  # a constant (PX4 has the field, this vehicle has no value for it)
    SAME_TIME = "same_time"  # a copy of the sample's timestamp (PX4's timestamp_sample)
    DERIVED = "derived"  # computed from the live values by the topic's `derive` (off the hot path)
    PADDING = "padding"


@dataclass(frozen=True)
class Field:
    name: str
    ctype: str
    count: int = 0  # array length, 0 for a scalar
    kind: FieldKind = FieldKind.LIVE
    value: Any = None  # the constant of a FIXED field (every element of an array)
    doc: str = ""

    def __post_init__(self) -> None:
        if self.ctype not in C_TYPES or self.ctype == "char":
            raise ValueError(f"field {self.name}: unsupported type {self.ctype!r}")
        if self.kind is FieldKind.FIXED and self.value is None:
            raise ValueError(f"fixed field {self.name} needs a value")

    @property
    def width(self) -> int:
        """Number of values (1 for a scalar)."""
        return self.count or 1

    @property
    def element_size(self) -> int:
        return C_TYPES[self.ctype][1]

    @property
    def size(self) -> int:
        return self.element_size * self.width

    def names(self) -> list[str]:
        """Flattened names as pyulog shows them: `q[0]`..`q[3]`, or `x`."""
        return [f"{self.name}[{i}]" for i in range(self.count)] if self.count else [self.name]


def live(name: str, ctype: str = "float", count: int = 0, doc: str = "") -> Field:
    return Field(name, ctype, count, FieldKind.LIVE, None, doc)


def fixed(name: str, ctype: str, value: Any, count: int = 0, doc: str = "") -> Field:
    return Field(name, ctype, count, FieldKind.FIXED, value, doc)


def same_time(name: str = "timestamp_sample") -> Field:
    return Field(name, "uint64_t", 0, FieldKind.SAME_TIME, None, "= timestamp")


def derived(name: str, ctype: str, count: int = 0, doc: str = "") -> Field:
    return Field(name, ctype, count, FieldKind.DERIVED, None, doc)


def px4_wire_layout(fields: Sequence[Field]) -> tuple[Field, ...]:
    """PX4's struct order: stable sort by element size, largest first, plus trailing padding to a
    multiple of 8 bytes (the 64-bit timestamp's alignment)."""
    ordered = sorted(fields, key=lambda f: f.element_size, reverse=True)
    size = sum(f.size for f in ordered)
    pad = (-size) % 8
    if pad:
        ordered.append(Field("_padding0", "uint8_t", pad, FieldKind.PADDING))
    return tuple(ordered)


Derive = Callable[[Sequence[Any], Any], Sequence[Any]]


class WireStruct(NamedTuple):
    """A topic's 'D' message for one subscription as one struct: `pack(size, DATA_TYPE, msg_id,
    *wire values)` returns the whole message. The wire values are the fields in wire order
    (`signature`: their names, the timestamp copies included, padding left out), each run of
    consecutive fixed fields being one bytes item: `fixed`, in order, is what to pass for each `*`.
    For a fast builder that packs in wire order itself; `Topic.data_packer` is built on it."""

    pack: Callable[..., bytes]
    size: int  # payload size: msg_id + the fields
    msg_id: int
    signature: str  # e.g. "timestamp timestamp_sample q *"
    fixed: tuple[bytes, ...]


@dataclass(frozen=True)
class Topic:
    """One ULog message format, with everything needed to pack a sample of it.

    fields : in the .msg declaration order, `uint64_t timestamp` first
    intervals_ms : logging interval per profile group (0: every sample); a group absent here
        does not log the topic (docs/logs.md, SDLOG_PROFILE)
    derive : (live values, session context) -> the DERIVED fields' flattened values
    """

    name: str
    fields: tuple[Field, ...]
    intervals_ms: dict[int, int]
    doc: str = ""
    derive: Derive | None = None
    wire: tuple[Field, ...] = field(init=False)
    live_names: tuple[str, ...] = field(init=False)
    n_live: int = field(init=False)
    n_derived: int = field(init=False)
    payload_size: int = field(init=False)
    _struct: struct.Struct = field(init=False, repr=False)
    _order: Callable = field(init=False, repr=False)
    _tail: tuple = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if not self.fields or self.fields[0].name != TIMESTAMP or self.fields[0].ctype != "uint64_t":
            raise ValueError(f"{self.name}: the first field must be uint64_t timestamp")
        names = [f.name for f in self.fields]
        if len(set(names)) != len(names):
            raise ValueError(f"{self.name}: duplicate field names")
        has_derived = any(f.kind is FieldKind.DERIVED for f in self.fields)
        if has_derived != (self.derive is not None):
            raise ValueError(f"{self.name}: derived fields and a derive function go together")
        set_ = object.__setattr__
        wire = px4_wire_layout(self.fields)
        set_(self, "wire", wire)
        body = [f for f in self.fields[1:]]
        live_fields = [f for f in body if f.kind is FieldKind.LIVE]
        derived_fields = [f for f in body if f.kind is FieldKind.DERIVED]
        set_(self, "live_names", tuple(n for f in live_fields for n in f.names()))
        set_(self, "n_live", sum(f.width for f in live_fields))
        set_(self, "n_derived", sum(f.width for f in derived_fields))
        # combined = (timestamp, *live, *derived) + tail, tail = fixed values; _order picks the
        # wire order out of it.
        position: dict[str, list[int]] = {TIMESTAMP: [0]}
        k = 1
        for f in live_fields + derived_fields:
            position[f.name] = list(range(k, k + f.width))
            k += f.width
        tail: list[Any] = []
        for f in body:
            if f.kind is FieldKind.FIXED:
                position[f.name] = list(range(k, k + f.width))
                tail += [f.value] * f.width
                k += f.width
        order: list[int] = []
        codes = "<"
        for f in wire:
            if f.kind is FieldKind.PADDING:
                continue  # left out of the data, as PX4 does
            order += position[TIMESTAMP] if f.kind is FieldKind.SAME_TIME else position[f.name]
            codes += (str(f.count) if f.count else "") + C_TYPES[f.ctype][0]
        st = struct.Struct(codes)
        set_(self, "_struct", st)
        set_(self, "payload_size", st.size)
        set_(self, "_order", operator.itemgetter(*order))
        set_(self, "_tail", tuple(tail))

    def format_fields(self) -> list[tuple[str, int, str]]:
        """(C type, array length, name) in wire order, padding included, for the 'F' message."""
        return [(f.ctype, f.count, f.name) for f in self.wire]

    def interval_ms(self, profile: int) -> int | None:
        """Smallest interval over the profile's groups that log this topic; None: not logged."""
        chosen = [ms for bit, ms in self.intervals_ms.items() if profile & bit]
        return min(chosen) if chosen else None

    def pack(self, timestamp_us: int, values: Sequence[Any], context: Any = None) -> bytes:
        """The data payload (without 'D' header and msg_id) of one sample.

        Raises UlogEncodeError when `values` has the wrong length or a value does not fit its
        type (the writer counts and drops such samples).
        """
        if len(values) != self.n_live:
            raise UlogEncodeError(f"{self.name}: {len(values)} values, expected {self.n_live}")
        if self.derive is not None:
            extra = tuple(self.derive(values, context))
            if len(extra) != self.n_derived:
                raise UlogEncodeError(f"{self.name}: derive gave {len(extra)} values, expected {self.n_derived}")
            combined = (timestamp_us, *values, *extra) + self._tail
        else:
            combined = (timestamp_us, *values) + self._tail
        try:
            return self._struct.pack(*self._order(combined))
        except (struct.error, OverflowError, TypeError) as exc:
            raise UlogEncodeError(f"{self.name}: {exc}") from exc

    def wire_struct(self, msg_id: int) -> "WireStruct":
        """The whole 'D' message of subscription `msg_id` as one `struct.Struct` (see `WireStruct`)."""
        size = 2 + self.payload_size
        if size > MAX_PAYLOAD or not 0 <= msg_id <= 0xFFFF:
            raise UlogEncodeError(f"{self.name}: no 'D' message of {size} bytes under msg_id {msg_id}")
        codes, tokens, fixed = "<HBH", [], []
        run = b""  # fixed values packed so far, not yet emitted
        for f in self.wire:
            if f.kind is FieldKind.PADDING:
                continue
            code = C_TYPES[f.ctype][0]
            if f.kind is FieldKind.FIXED:
                run += struct.pack("<" + code * f.width, *[f.value] * f.width)
                continue
            if run:
                codes += f"{len(run)}s"
                tokens.append("*")
                fixed.append(run)
                run = b""
            codes += (str(f.count) if f.count else "") + code
            tokens.append(f.name)
        if run:
            codes += f"{len(run)}s"
            tokens.append("*")
            fixed.append(run)
        st = struct.Struct(codes)
        if st.size != 3 + size:  # pragma: no cover - layout error
            raise AssertionError(f"{self.name}: {st.size} bytes packed, expected {3 + size}")
        return WireStruct(st.pack, size, msg_id, " ".join(tokens), tuple(fixed))

    def data_packer(self, msg_id: int) -> Callable[..., bytes]:
        """`f(timestamp_us, *live, *derived) -> bytes`: the whole 'D' message (header, msg_id and the
        payload `pack` gives) for subscription `msg_id`, values as positional arguments in the order
        of `pack`'s `values` followed by the derived values (`derive` is not called).

        The function is generated: one call of `wire_struct(msg_id).pack` with the wire order
        spelled out, so a sample costs one Python call and one pack. A wrong number of values
        raises TypeError; a value that does not fit its type raises struct.error or OverflowError
        (callers fall back to `pack`, which says why).
        """
        ws = self.wire_struct(msg_id)
        args: dict[str, list[str]] = {TIMESTAMP: ["t"]}
        params: list[str] = []
        for f in [f for f in self.fields[1:] if f.kind is FieldKind.LIVE] + \
                 [f for f in self.fields[1:] if f.kind is FieldKind.DERIVED]:
            args[f.name] = [f"v{len(params) + i}" for i in range(f.width)]
            params += args[f.name]
        for f in self.fields:
            if f.kind is FieldKind.SAME_TIME:
                args[f.name] = ["t"]
        exprs, fixed = [str(ws.size), str(DATA_TYPE), str(msg_id)], iter(range(len(ws.fixed)))
        for token in ws.signature.split():
            exprs += [f"_k[{next(fixed)}]"] if token == "*" else args[token]
        fn = f"data_{self.name.replace('-', '_').replace('/', '_')}"
        source = f"def {fn}(t, {', '.join(params)}):\n    return _pack({', '.join(exprs)})\n"
        namespace: dict[str, Any] = {"_pack": ws.pack, "_k": ws.fixed}
        exec(source, namespace)  # noqa: S102 - source built above from the topic's own table
        return namespace[fn]

    def pack_reference(self, timestamp_us: int, values: Sequence[Any], context: Any = None) -> bytes:
        """`pack` written field by field (the readable reference the fast path is tested against)."""
        if len(values) != self.n_live:
            raise UlogEncodeError(f"{self.name}: {len(values)} values, expected {self.n_live}")
        extra = list(self.derive(values, context)) if self.derive is not None else []
        supplied = {FieldKind.LIVE: list(values), FieldKind.DERIVED: extra}
        by_name: dict[str, list[Any]] = {}
        for f in self.fields[1:]:
            if f.kind in supplied:
                by_name[f.name] = [supplied[f.kind].pop(0) for _ in range(f.width)]
        out = b""
        for f in self.wire:
            code = "<" + C_TYPES[f.ctype][0]
            if f.kind is FieldKind.PADDING:
                continue
            if f.name == TIMESTAMP or f.kind is FieldKind.SAME_TIME:
                vals = [timestamp_us]
            elif f.kind is FieldKind.FIXED:
                vals = [f.value] * f.width
            else:
                vals = by_name[f.name]
            for v in vals:
                out += struct.pack(code, v)
        return out
