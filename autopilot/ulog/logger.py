"""The flight logger: the control step hands it numbers, a background thread writes the ULog file.

On the caller's thread (the vehicle's; every method below is called from that one thread):

    write(topic, time_us, values)   copies a reference into a preallocated ring; no encoding, no
                                    I/O, never blocks, never raises. A full ring drops the sample
                                    (an 'O' dropout is written). Topics outside SDLOG_PROFILE or
                                    inside their logging interval cost one comparison.
    write_with(topic, time_us, build, *args)  the same, the sample built in the writer thread
    write_step(time_us, plan, *args)          one entry for many topics, all built in the thread
    start(...) / stop(...)          open / close a file (the work itself happens in the thread)
    on_param_change(name, value)    'P' in the data section
    log_string(severity, text)      'L' (e.g. every STATUSTEXT)
    service()                       hands the thread's notices (file opened, disk full, directory
                                    not writable) to `on_notice(severity, text)` on this thread,
                                    for the shell to send as STATUSTEXT

The thread encodes in bursts of about `BURST` samples (between bursts it gives up the GIL, so
the control thread waits at most one burst), and writes the file every `flush_interval_s`
(<= 1 s: a killed process loses at most that much), fsyncing every `fsync_interval_s`.
A write error stops the file with a warning and the flight goes on.

`threaded=False` runs nothing in the background: `work()` does the thread's work on the caller
(encode what is queued, write when the flush interval says; a lockstep vehicle calls it every
service tick, docs/timing.md), `pump()` the same and writes at once (deterministic tests). File I/O is `autopilot.ulog.sink`, the bytes `autopilot.ulog.session`.
The module is about 400 lines because the ring's two halves (producer on the caller,
consumer in the thread) share its indices and are only correct read together.
"""
from __future__ import annotations

import collections
import enum
import logging
import operator
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

from autopilot.ulog import format as ulog_format
from autopilot.ulog.fast_step import StepPlan, compile_plan
from autopilot.ulog.registry import TOPICS
from autopilot.ulog.session import LogIdentity, SessionEncoder, SessionStart
from autopilot.ulog.sink import LogSink
from autopilot.ulog.topic import Topic
from px4.wire import Severity

log = logging.getLogger(__name__)

NEVER = 1 << 62  # a due time no sample reaches
STEP = -1  # the ring entry of `write_step`
BURST = 64  # samples encoded between two releases of the GIL
FLUSH_BYTES = 1 << 16  # write early when this much is buffered
SYNC = ulog_format.sync()  # the 'S' message after every write


class _GroupSchedule:
    """Which topics of a `StepGroup` plan are due, decided without visiting every entry while the
    intervals repeat. `always_topics`: those of interval 0, all due once the step's time reaches
    `all_due_us`; `periodic_slotted`: (topic, interval, bit) of the kernel's other topics and
    `periodic_other` those of the topics outside the kernel (bit N_SLOTS + their index), the
    latter due from `next_due_us` on, when each is checked. A set of `bits` names the due entries
    (`entries_of`). Valid while `version` is the logger's `_due_version` (nothing else wrote the
    due times since `summarize`), and only when every topic of interval 0 is one of the kernel's
    (else `last_of` gives NEVER and the loop decides every step). Topics the file does not log
    are never due (their due time is NEVER) and are left out."""

    def __init__(self, entries: tuple, interval_us: Sequence[int], n_slots: int, subscribed) -> None:
        self.entries = entries
        entries = tuple(e for e in entries if e[0] in subscribed)  # the others are never due (t < NEVER)
        self.always_topics = tuple(e[0] for e in entries if interval_us[e[0]] == 0)
        self.always_mask = sum(1 << e[3] for e in entries if interval_us[e[0]] == 0 and e[3] >= 0)
        self.periodic_slotted = tuple((e[0], interval_us[e[0]], 1 << e[3]) for e in entries
                                      if interval_us[e[0]] != 0 and e[3] >= 0)
        others = [e for e in entries if interval_us[e[0]] != 0 and e[3] < 0]
        self.periodic_other = tuple((e[0], interval_us[e[0]], 1 << (n_slots + j)) for j, e in enumerate(others))
        self._bit = {id(e): (1 << e[3] if e[3] >= 0 else 1 << (n_slots + others.index(e))) for e in entries
                     if e[3] >= 0 or e in others}
        every = [e for e in entries if interval_us[e[0]] == 0]
        if every and all(e[3] >= 0 for e in every):
            self.last_of = operator.itemgetter(*self.always_topics, self.always_topics[0])  # a tuple
        else:
            self.last_of = lambda last: (NEVER,)
        self._by_bits: dict[int, tuple] = {}
        self._topics_by_bits: dict[int, tuple] = {}
        self.version = -1
        self.all_due_us = self.next_due_us = NEVER

    def summarize(self, due: Sequence[int], version: int) -> None:
        self.version = version
        self.all_due_us = max([due[t] for t in self.always_topics], default=0)
        self.next_due_us = min([due[t] for t, _, _ in self.periodic_other], default=NEVER)

    def entries_of(self, bits: int) -> tuple:
        """The entries whose bit is in `bits` (the every-step ones being all in it), in plan order."""
        hit = self._by_bits.get(bits)
        if hit is None:
            hit = self._by_bits[bits] = tuple(e for e in self.entries if bits & self._bit.get(id(e), 0))
        return hit

    def topics_of(self, bits: int) -> tuple:
        """The topics of `entries_of(bits)`."""
        hit = self._topics_by_bits.get(bits)
        if hit is None:
            hit = self._topics_by_bits[bits] = tuple(e[0] for e in self.entries_of(bits))
        return hit


class _Control(enum.Enum):
    START = "start"
    STOP = "stop"
    PARAM = "param"
    STRING = "string"
    CLOSE = "close"


@dataclass(frozen=True)
class LoggerStats:
    samples: int  # 'D' messages encoded (all files)
    bytes_written: int
    dropped: int  # samples lost to a full ring
    rejected: int  # samples refused by the encoder (bad values, time backwards)
    files: int  # files opened
    errors: int  # write / open failures


Notice = Callable[[Severity, str], None]


class Logger:
    """See the module docstring. `root` None: logging is off (every call is a no-op).
    `fast_steps` False: `write_step` entries are encoded with the plan's readable builders even
    when it has fast ones (the same bytes, slower; `autopilot.ulog.fast_step`)."""

    def __init__(self, root: Path | str | None, identity: LogIdentity = LogIdentity(),
                 on_notice: Notice | None = None, capacity: int = 1 << 14, flush_interval_s: float = 0.5,
                 fsync_interval_s: float = 1.0, topics: Sequence[Topic] = TOPICS, threaded: bool = True,
                 clock: Callable[[], float] = time.monotonic, fast_steps: bool = True) -> None:
        if capacity < 2 or capacity & (capacity - 1):
            raise ValueError("capacity must be a power of two >= 2")
        if not 0.0 < flush_interval_s <= 1.0:
            raise ValueError("flush_interval_s must be in (0, 1]")
        self.root = Path(root) if root is not None else None
        self.identity = identity
        self.on_notice = on_notice
        self.topics = tuple(topics)
        self.flush_interval_s = flush_interval_s
        # ---- shared between the caller (producer) and the thread (consumer) -------------------
        self._slots: list[Any] = [None] * capacity
        self._mask = capacity - 1
        self._capacity = capacity
        self._head = 0  # written by the producer only
        self._tail = 0  # written by the consumer only
        self._controls: collections.deque = collections.deque()  # (seq, kind, payload)
        self._notices: collections.deque = collections.deque()  # (Severity, text) from the consumer
        self._dropped = 0
        self._drop_first_us: int | None = None
        self._drop_last_us = 0
        self._wake = threading.Event()
        # ---- producer only -----------------------------------------------------------------
        self._due = [NEVER] * len(self.topics)
        self._interval_us = [0] * len(self.topics)
        self._logging = False
        self._bad_calls = 0
        # ---- consumer only -----------------------------------------------------------------
        self._session: SessionEncoder | None = None
        self._sink = LogSink(lambda sev, text: self._notices.append((sev, text)), flush_interval_s,
                             fsync_interval_s, clock)
        self._last_time_us = 0
        self._dropped_seen = 0
        self._samples = self._rejected = 0
        self._step_due = [NEVER] * len(self.topics)  # write_step's intervals, applied here
        self._due_version = 0  # +1 whenever `_step_due` is written outside `_encode_step_group`
        self._step_interval_us = [0] * len(self.topics)
        self.fast_steps = fast_steps  # False: every step plan the readable way (the reference); may change
        self._plan_session: SessionEncoder | None = None  # the file `_compiled` was made for
        self._compiled: dict[int, tuple] = {}  # id(plan) -> (plan, compile_plan(plan, session))
        self._hot: tuple | None = None  # (plan, session, _compiled, *its entry) of the last group step
        self._closed = False
        self._thread: threading.Thread | None = None
        if threaded:
            self._thread = threading.Thread(target=self._run, name="ulog-writer", daemon=True)
            self._thread.start()

    # ======================================================================== caller's thread
    @property
    def logging(self) -> bool:
        return self._logging

    def wants(self, topic: int, time_us: int) -> bool:
        """Whether a sample of `topic` at `time_us` would be kept (logging, in the profile, its
        interval elapsed): test it before building an expensive sample."""
        try:
            return time_us >= self._due[topic]
        except (IndexError, TypeError):
            return False

    def write(self, topic: int, time_us: int, values: Sequence[Any]) -> bool:
        """Queue one sample of `topic` (a `TopicId`): its live values, flattened, in declaration
        order (`Topic.live_names`). Pass a fresh tuple/list: it is read later. True if queued."""
        return self._put(topic, time_us, values, None)

    def write_with(self, topic: int, time_us: int, build: Callable[..., Sequence[Any]], *args: Any) -> bool:
        """Queue a sample that the writer thread builds as `build(*args)` (e.g. a `vehicle_topics`
        function on the step's VehicleState and ControlOutput): the control step then only stores
        references. `args` must not change afterwards (frozen values, arrays nobody writes again)."""
        return self._put(topic, time_us, args, build)

    def write_step(self, time_us: int, plan: Sequence[tuple[int, Callable[..., Sequence[Any]]]], *args: Any) -> bool:
        """One entry for a whole control step: the writer thread builds `build(*args)` for each
        (topic, build) of `plan` (profile and intervals applied there; a builder returning None
        logs nothing for that step). The cheapest way to log many topics per step
        (`autopilot.ulog.step_plan`); `args` must not change afterwards, as for `write_with`."""
        if not self._logging:
            return False
        head = self._head
        if head - self._tail >= self._capacity:
            self._dropped += 1
            if self._drop_first_us is None:
                self._drop_first_us = time_us
            self._drop_last_us = time_us
            return False
        self._slots[head & self._mask] = (STEP, time_us, args, plan)
        self._head = head + 1
        return True

    def _put(self, topic: int, time_us: int, values: Any, build: Callable | None) -> bool:
        try:
            if time_us < self._due[topic]:
                return False
        except (IndexError, TypeError):
            self._bad_calls += 1
            return False
        head = self._head
        if head - self._tail >= self._capacity:
            self._dropped += 1
            if self._drop_first_us is None:
                self._drop_first_us = time_us
            self._drop_last_us = time_us
            return False
        self._due[topic] = time_us + self._interval_us[topic]
        self._slots[head & self._mask] = (topic, time_us, values, build)
        self._head = head + 1
        return True

    def start(self, time_us: int, utc_us: int | None = None,
              params: Sequence[tuple[str, int | float]] | Mapping[str, int | float] = (),
              profile: int = 1, reason: str = "", box: tuple | None = None) -> bool:
        """Start a new file (stopping the current one). Returns False when logging is off (no root)."""
        if self.root is None or self._closed:
            return False
        if self._logging:
            self.stop(time_us)
        profile = int(profile) or 1  # PX4: no profile bit selected -> the default set
        items = tuple(params.items()) if isinstance(params, Mapping) else tuple(params)
        start = SessionStart(int(time_us), None if utc_us is None else int(utc_us), items, profile, reason, box)
        self._control(_Control.START, start)
        for i, topic in enumerate(self.topics):
            ms = topic.interval_ms(profile)
            self._interval_us[i] = 0 if ms is None else ms * 1000
            self._due[i] = NEVER if ms is None else 0
        self._logging = True
        return True

    def stop(self, time_us: int | None = None) -> None:
        if not self._logging:
            return
        self._due = [NEVER] * len(self.topics)
        self._logging = False
        self._control(_Control.STOP, time_us)

    def on_param_change(self, name: str, value: int | float) -> None:
        if self._logging:
            self._control(_Control.PARAM, (name, value))

    def log_string(self, severity: int, text: str, time_us: int | None = None) -> None:
        """A logged string at `time_us` (default: the latest sample's time)."""
        if self._logging:
            self._control(_Control.STRING, (int(severity), time_us, str(text)))

    def service(self) -> None:
        """Deliver the writer's notices to `on_notice` (call from the shell's housekeeping tick)."""
        for _ in range(len(self._notices)):
            severity, text = self._notices.popleft()
            if self.on_notice is not None:
                try:
                    self.on_notice(severity, text)
                except Exception:  # the shell's callback must not stop the caller
                    log.exception("on_notice failed")

    @property
    def current_path(self) -> Path | None:
        """The file being written (the log service keeps it on LOG_ERASE)."""
        return self._sink.path

    def stats(self) -> LoggerStats:
        sink = self._sink
        return LoggerStats(self._samples, sink.bytes_written, self._dropped, self._rejected + self._bad_calls,
                           sink.files, sink.errors)

    def pump(self) -> None:
        """Do the writer's work now (threaded=False), flushing what is encoded."""
        self._drain()
        self._flush(force=True)

    def work(self) -> None:
        """threaded=False: the writer thread's tick on the caller (encode everything queued, write
        and fsync when their intervals are due). Nothing while a thread does the work."""
        if self._thread is not None or self._closed:
            return
        try:
            self._drain()
            self._flush()
        except Exception:  # as in the thread: the next call starts clean, the flight goes on
            log.exception("ulog writer")
            self._fail(Severity.ERROR, "Logging failed: internal error")

    def close(self, timeout_s: float = 5.0) -> None:
        """Stop logging, write what is queued, end the thread."""
        if self._closed:
            return
        self.stop()
        self._closed = True
        self._control(_Control.CLOSE, None)
        if self._thread is not None:
            self._thread.join(timeout_s)
        else:
            self.pump()

    def _control(self, kind: _Control, payload: Any) -> None:
        self._controls.append((self._head, kind, payload))
        self._wake.set()

    # ======================================================================== writer thread
    def _run(self) -> None:
        period = min(0.05, self.flush_interval_s / 4)
        while True:
            self._wake.wait(period)
            self._wake.clear()
            try:
                done = self._drain()
                self._flush()
            except Exception:  # never let the thread die: the next call starts clean
                log.exception("ulog writer")
                self._fail(Severity.ERROR, "Logging failed: internal error")
                done = False
            if done:
                self._flush(force=True)
                return

    def _drain(self) -> bool:
        """Encode everything queued, controls in order with the data. True after CLOSE."""
        closed = False
        while True:
            head = self._head
            ctrl = self._controls[0] if self._controls else None
            limit = head if ctrl is None else min(head, ctrl[0])
            self._encode_until(limit)
            if ctrl is not None and self._tail >= ctrl[0]:
                self._controls.popleft()
                closed = self._apply(ctrl[1], ctrl[2]) or closed
                continue
            break
        self._note_dropouts()
        return closed

    def _encode_until(self, limit: int) -> None:
        """Encode the ring up to `limit` in bursts of about BURST samples (a step plan counts
        its topics), giving the GIL back between bursts."""
        slots, mask, buf = self._slots, self._mask, self._sink.buffer
        i = self._tail
        while i < limit:
            session = self._session
            work = 0
            while i < limit and work < BURST:
                topic, t, values, build = slots[i & mask]
                slots[i & mask] = None
                i += 1
                if session is None:
                    work += 1
                    continue
                if topic == STEP:
                    work += len(build) if isinstance(build, (tuple, list)) else 1
                    self._encode_step(session, buf, t, values, build)
                    continue
                work += 1
                if build is not None:
                    try:
                        values = build(*values)
                    except Exception:  # a builder that fails on odd values: that sample is lost
                        self._rejected += 1
                        continue
                    if values is None:  # the builder had nothing to log
                        continue
                msg = session.sample(topic, t, values)
                if msg is None:
                    self._rejected += 1
                else:
                    buf += msg
                    self._samples += 1
                    if t > self._last_time_us:
                        self._last_time_us = t
            self._tail = i
            if len(buf) >= FLUSH_BYTES:
                self._flush(force=True)
            if i < limit:
                time.sleep(0)  # give the GIL back between bursts

    def _encode_step(self, session: SessionEncoder, buf: bytearray, t: int, args: tuple, plan) -> None:
        """One `write_step` entry: the plan's fast builders where it has them (a `StepPlan`, see
        `autopilot.ulog.fast_step`; compiled once per file), else `_encode_step_readable`; the
        same bytes either way. A due topic's fast builder gives its 'D' message; a topic without
        one, or whose fast builder raises, or whose time went backwards, goes the readable way
        (`_step_sample`), which logs it or counts it as it always did."""
        hot = self._hot  # the last plan that took the group way, with this file's compiled plans
        if (hot is not None and hot[0] is plan and hot[1] is session and hot[2] is self._compiled and type(t) is int
                and self.fast_steps):
            self._encode_step_group(session, buf, t, args, hot[3], hot[4], hot[5])
            return
        compiled = self._compiled.get(id(plan)) if self.fast_steps and session is self._plan_session else None
        if compiled is None or compiled[0] is not plan:
            if not self.fast_steps or not isinstance(plan, StepPlan):
                self._encode_step_readable(session, buf, t, args, plan)
                return
            if session is not self._plan_session:
                self._plan_session, self._compiled = session, {}
            try:
                compiled = (plan, compile_plan(plan, session))
            except (TypeError, ValueError, IndexError):  # not a plan: the readable loop counts it
                compiled = (plan, None)
            self._compiled[id(plan)] = compiled
        if compiled[1] is None:
            self._encode_step_readable(session, buf, t, args, plan)
            return
        prepare, entries, group = compiled[1]
        due, interval = self._step_due, self._step_interval_us
        if group is not None and type(t) is int:
            self._hot = (plan, session, self._compiled, prepare, entries, group)
            self._encode_step_group(session, buf, t, args, prepare, entries, group)
            return
        self._due_version += 1
        prepared = prepare(args) if prepare is not None else None
        encoded = 0
        try:
            for topic, fast, build, _ in entries:
                if t < due[topic]:
                    continue
                due[topic] = t + interval[topic]
                encoded += self._topic_sample(session, buf, topic, fast, build, t, args, prepared)
        except (TypeError, ValueError, IndexError):  # no usable time
            self._rejected += 1
            return
        finally:
            session.samples += encoded
            self._samples += encoded
        if isinstance(t, int) and t > self._last_time_us:
            self._last_time_us = t

    def _encode_step_group(self, session: SessionEncoder, buf: bytearray, t: int, args: tuple, prepare, entries,
                           group) -> None:
        """`_encode_step` for an int time with a `StepGroup`: the due topics are decided first
        (as the loop does, in plan order), the group's due topics are encoded in one kernel call,
        then every due topic's message goes out in plan order: the kernel's where it wrote one, the
        per-topic way (fast builder, else readable) for the others.

        The usual step takes a shorter way to the same decisions (`_GroupSchedule`): while nothing
        else wrote the due times, every topic of interval 0 is due once the step's time reaches
        theirs, and when no topic outside the kernel is due yet, the due ones are those every-step
        topics and the kernel's periodic topics whose time has come."""
        due, last = self._step_due, session.last_us
        plan = group.schedule
        if plan is None:
            plan = group.schedule = _GroupSchedule(entries, self._step_interval_us, group.n_slots, session.msg_ids)
        if (plan.version == self._due_version and plan.all_due_us <= t < NEVER
                and t >= max(plan.last_of(last))):
            for topic in plan.always_topics:
                due[topic] = t  # interval 0
            plan.all_due_us = t
            due_bits = mask = plan.always_mask
            for topic, interval_us, bit in plan.periodic_slotted:
                if t >= due[topic]:
                    due[topic] = t + interval_us
                    due_bits |= bit
                    if t >= last[topic]:  # else: older than its last sample, the per-topic way
                        mask |= bit
            if t >= plan.next_due_us:  # topics outside the kernel are due
                following = NEVER
                for topic, interval_us, bit in plan.periodic_other:
                    at = due[topic]
                    if t >= at:
                        at = due[topic] = t + interval_us
                        due_bits |= bit
                    if at < following:
                        following = at
                plan.next_due_us = following
            result = group.encode(t, args, mask)
            if result & group.all_slots == due_bits:  # all in the kernel (the messages in plan order)
                buf += group.view[:result >> group.n_slots]
                for topic in plan.topics_of(due_bits):
                    last[topic] = t
                encoded = due_bits.bit_count()
                session.samples += encoded
                self._samples += encoded
                if t > self._last_time_us:
                    self._last_time_us = t
                return
            self._emit_group(session, buf, t, args, prepare, group, plan.entries_of(due_bits), result)
            return
        todo = []
        mask = 0
        interval = self._step_interval_us
        for entry in entries:
            topic = entry[0]
            if t < due[topic]:
                continue
            due[topic] = t + interval[topic]
            todo.append(entry)
            if entry[3] >= 0 and t >= last[topic]:
                mask |= 1 << entry[3]
        plan.summarize(due, self._due_version)
        self._emit_group(session, buf, t, args, prepare, group, todo, group.encode(t, args, mask) if mask else 0)

    def _emit_group(self, session: SessionEncoder, buf: bytearray, t: int, args: tuple, prepare, group, todo,
                    result: int) -> None:
        """The due entries `todo` in plan order: the kernel's message where `result` (its return)
        has it, the per-topic way for the others."""
        last = session.last_us
        done = result & group.all_slots
        ends, view = group.ends.tolist(), group.view
        prepared = missing = object()
        encoded = 0
        for topic, fast, build, slot in todo:
            if slot >= 0 and done >> slot & 1:
                buf += view[ends[slot - 1] if slot else 0:ends[slot]]
                last[topic] = t
                encoded += 1
                continue
            if prepared is missing and fast is not None and t >= last[topic] and not hasattr(fast, "plain"):
                prepared = prepare(args) if prepare is not None else None
            encoded += self._topic_sample(session, buf, topic, fast, build, t, args,
                                          None if prepared is missing else prepared)
        session.samples += encoded
        self._samples += encoded
        if t > self._last_time_us:
            self._last_time_us = t

    def _topic_sample(self, session: SessionEncoder, buf: bytearray, topic, fast, build, t: int, args: tuple,
                      prepared) -> int:
        """One due topic the per-topic way: its fast builder's message (returns 1), nothing when
        the builder says the step has none (0), else the readable builder's (`_step_sample`, which
        counts its own; 0)."""
        if fast is not None and t >= session.last_us[topic]:
            try:
                msg = fast(t, args, prepared)
            except Exception:  # an unexpected value: the readable way says what happens
                msg = False
            if msg is None:  # nothing for this topic in this step
                return 0
            if msg is not False:
                buf += msg
                session.last_us[topic] = t
                return 1
        self._step_sample(session, buf, topic, build, t, args)
        return 0

    def _encode_step_readable(self, session: SessionEncoder, buf: bytearray, t: int, args: tuple, plan) -> None:
        """`_encode_step` with the plan's readable builders (the reference)."""
        self._due_version += 1
        due, interval = self._step_due, self._step_interval_us
        try:
            for topic, build in plan:
                if t < due[topic]:
                    continue
                due[topic] = t + interval[topic]
                self._step_sample(session, buf, topic, build, t, args)
        except (TypeError, ValueError, IndexError):  # not a plan, or no usable time
            self._rejected += 1
            return
        if isinstance(t, int) and t > self._last_time_us:
            self._last_time_us = t

    def _step_sample(self, session: SessionEncoder, buf: bytearray, topic: int, build, t: int, args: tuple) -> None:
        """One topic of a step the readable way: build, encode, count."""
        try:
            values = build(*args)
        except Exception:  # a builder failing on odd values: that sample is lost
            self._rejected += 1
            return
        if values is None:  # nothing for this topic in this step
            return
        msg = session.sample(topic, t, values)
        if msg is None:
            self._rejected += 1
        else:
            buf += msg
            self._samples += 1

    def _note_dropouts(self) -> None:
        dropped = self._dropped
        if dropped == self._dropped_seen:
            return
        first = self._drop_first_us
        self._drop_first_us = None
        self._dropped_seen = dropped
        if self._session is not None:
            span_ms = (self._drop_last_us - first) / 1000.0 if first is not None else 1.0
            self._sink.buffer += self._session.dropout(span_ms + 1.0)

    def _apply(self, kind: _Control, payload: Any) -> bool:
        buf = self._sink.buffer
        if kind is _Control.START:
            self._close_file()
            self._open(payload)
        elif kind is _Control.STOP:
            if self._session is not None:
                t = self._last_time_us if payload is None else max(payload, self._last_time_us)
                buf += self._session.string(int(Severity.INFO), t, "[logger] stopped")
            self._close_file()
        elif kind is _Control.PARAM and self._session is not None:
            msg = self._session.parameter(*payload)
            if msg is not None:
                buf += msg
        elif kind is _Control.STRING and self._session is not None:
            severity, t, text = payload
            buf += self._session.string(severity, self._last_time_us if t is None else t, text)
        elif kind is _Control.CLOSE:
            self._close_file()
            return True
        return False

    def _open(self, start: SessionStart) -> None:
        assert self.root is not None
        session = SessionEncoder(start, self.identity, self.topics)
        path = self._sink.open(self.root, start.utc_us, session.begin())
        if path is None or not self._sink.is_open:
            return
        self._session = session
        self._last_time_us = start.time_us
        self._due_version += 1
        for i, topic in enumerate(self.topics):
            ms = topic.interval_ms(start.profile)
            self._step_due[i] = NEVER if ms is None else 0
            self._step_interval_us[i] = 0 if ms is None else ms * 1000
        self._notices.append((Severity.INFO, f"[logger] {path.relative_to(self.root).as_posix()}"[:50]))

    def _flush(self, force: bool = False) -> None:
        self._sink.flush(force, SYNC if self._session is not None else b"")
        if not self._sink.is_open:
            self._session = None  # a failed write ends the file

    def _close_file(self) -> None:
        self._sink.close()
        self._session = None

    def _fail(self, severity: Severity, text: str) -> None:
        """Give up on the current file after an internal error (the flight goes on)."""
        self._notices.append((severity, text[:50]))
        self._sink.close()
        self._session = None
