"""Services toward ground stations: STATUSTEXT on every link, telemetry streams per link,
parameter lists sent in bounded batches, messages that must follow a COMMAND_ACK, and the
messages a client asks for by id (REQUEST_MESSAGE).

It owns no vehicle state: telemetry comes from `frame_source()` (a `TelemetryFrame` snapshot the
vehicle builds on demand, at most once per service tick) and PARAM_VALUEs from the parameter
store. Implements the `GcsOutput` protocol the MAVLink handlers use (`autopilot.mavlink.context`).
"""
from __future__ import annotations

from typing import Any, Callable, Iterable

from pymavlink.dialects.v20 import common as mavlink

from autopilot.mavlink import params_protocol, telemetry
from autopilot.mavlink.link import Link
from autopilot.mavlink.streams import STREAMABLE, StreamScheduler
from autopilot.params.store import ParamStore
from px4.wire import Severity

PARAM_BUDGET_PER_TICK = 10  # PARAM_VALUEs per service tick, over all links

# A source of operator notices: drained on every flush, each (severity, text) goes out as STATUSTEXT.
NoticeSource = Callable[[], Iterable[tuple[Severity, str]]]
# A source's cheap "is there anything?" check: False means calling the source now would give no
# notice and do nothing else, so a flush skips it (most flushes find every source empty).
NoticePending = Callable[[], bool]


class GcsServices:
    def __init__(self, links: list[Link], params: ParamStore, sysid: int,
                 frame_source: Callable[[], telemetry.TelemetryFrame]) -> None:
        self.links = links
        self._params = params
        self._sysid = sysid
        self._frame_source = frame_source
        self._streams: dict[int, StreamScheduler] = {id(link): StreamScheduler(link.mode) for link in links}
        self._link_streams = [(link, self._streams[id(link)]) for link in links]
        self._param_queues: dict[Link, list[int]] = {}
        self._params_queued = False  # some queue in `_param_queues` is not empty
        self._after_ack: list[tuple[Link, Any]] = []
        self._notice_sources: list[tuple[NoticeSource, NoticePending | None]] = []
        self._statustext_listeners: list[Callable[[Severity, str], None]] = []

    def on_statustext(self, listener: Callable[[Severity, str], None]) -> None:
        """Call `listener(severity, text)` for every STATUSTEXT sent (the flight log keeps them)."""
        self._statustext_listeners.append(listener)

    def add_notice_source(self, source: NoticeSource, pending: NoticePending | None = None) -> None:
        """Drain `source` on every flush, in the order the sources were added. With `pending` it is
        called only when `pending()` is true: `pending` must be true whenever `source()` would
        return a notice or have any other effect (it is the source's own cheap check)."""
        self._notice_sources.append((source, pending))

    # ---- GcsOutput --------------------------------------------------------------------------
    def statustext(self, severity: Severity, text: str) -> None:
        self.broadcast(telemetry.statustext(severity, text))
        for listener in self._statustext_listeners:
            listener(severity, text)

    def broadcast(self, msg) -> None:
        for link in self.links:
            link.send(msg)

    def streams_for(self, link: Link) -> StreamScheduler:
        return self._streams[id(link)]

    def queue_param_list(self, link: Link) -> None:
        self._param_queues[link] = list(range(len(self._params.specs)))
        self._params_queued = True

    def send_after_ack(self, link: Link, msg) -> None:
        """`msg` goes out once the COMMAND_ACK being built has been sent (`flush_after_ack`)."""
        self._after_ack.append((link, msg))

    def requested_messages(self, msg_id: int) -> list | None:
        """The messages that answer REQUEST_MESSAGE for `msg_id`, or None when it is not available."""
        if msg_id == mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            return [telemetry.autopilot_version(self._sysid)]
        name = next((n for n, i in STREAMABLE.items() if i == msg_id), None)
        if name is None:
            return None
        return telemetry.BUILDERS[name](self._frame_source()) or None

    def flush_after_ack(self) -> None:
        """The messages queued behind the ACK just sent, then the notices it caused."""
        pending, self._after_ack = self._after_ack, []
        for target, msg in pending:
            target.send(msg)
        self.flush_notices()

    def flush_notices(self) -> None:
        """Every source's notices as STATUSTEXT, source by source in the order they were added (a
        source whose `pending()` is false is skipped: it has nothing)."""
        for source, pending in self._notice_sources:
            if pending is not None and not pending():
                continue
            for severity, text in source():
                self.statustext(severity, text)

    # ---- periodic work ------------------------------------------------------------------------
    def send_streams(self, now_us: int) -> telemetry.TelemetryFrame | None:
        """Every stream due at `now_us` on every link (one frame built, if any is due). Returns
        the frame it built (for other users in the same tick) or None."""
        frame = None
        for link, streams in self._link_streams:
            if now_us < streams.earliest_due_us:  # `due` would say nothing is
                continue
            due = streams.due(now_us)
            if not due:
                continue
            if frame is None:
                frame = self._frame_source()
            for name in due:
                for msg in telemetry.BUILDERS[name](frame):
                    link.send(msg)
        return frame

    def send_param_lists(self, budget: int = PARAM_BUDGET_PER_TICK) -> None:
        """Up to `budget` queued PARAM_VALUEs (bounded work per service tick)."""
        if not self._params_queued:
            return
        for link, queue in self._param_queues.items():
            while queue and budget > 0:
                link.send(params_protocol.param_value_message(self._params, queue.pop(0)))
                budget -= 1
        self._params_queued = any(self._param_queues.values())

    def close(self) -> None:
        for link in self.links:
            link.close()
