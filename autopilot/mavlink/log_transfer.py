"""MAVLink log download as PX4 serves it (`src/modules/mavlink/mavlink_log_handler.cpp`, the MAVLink
log protocol; docs/logs.md, "Download"):

    LOG_REQUEST_LIST(start, end)   -> LOG_ENTRY per log (id 0.., num_logs, last_log_num, time_utc,
                                      size), or one LOG_ENTRY id 0, num_logs 0 when there is none
    LOG_REQUEST_DATA(id, ofs, count) -> LOG_DATA (id, ofs, count <= 90, data) up to min(size, ofs+count);
                                      a request at or past the end gets one LOG_DATA with count 0
    LOG_REQUEST_END                -> stop sending
    LOG_ERASE                      -> delete every log (but the one being written)

Ids index the listing taken at LOG_REQUEST_LIST (oldest first) and are 0-based, as PX4, MAVSDK
(`LogFiles`: ids 0..num_logs-1) and QGroundControl use them. The handler only answers: requests
set its state and `service(budget_bytes, send)` emits at most `budget_bytes` of frames per call,
so the vehicle's loop never stalls behind a download.

Narrow seams: a `LogStore` (listing, open, erase) and a `send(msg)` callable; `LogService` is the
shell the vehicle routes the four LOG_* messages to (one transfer per link, like PX4's per-instance
handler).
"""
from __future__ import annotations

import enum
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO, Callable, Protocol, Sequence

from pymavlink.dialects.v20 import common as mavlink

from autopilot.ulog.files import LogFile, erase_logs, list_logs

CHUNK = 90  # LOG_DATA.data
ENTRY_FRAME_BYTES = 14 + 12  # LOG_ENTRY payload + MAVLink 2 header and CRC
DATA_FRAME_BYTES = 97 + 12
DEFAULT_BUDGET_BYTES = 16 * DATA_FRAME_BYTES  # per service tick: 16 LOG_DATA, ~0.15 ms (docs/logs.md)
ALL = 0xFFFF

Send = Callable[[mavlink.MAVLink_message], None]


class LogStore(Protocol):
    """What the transfer may see of the logs."""

    def entries(self) -> Sequence[LogFile]: ...

    def open(self, entry: LogFile) -> BinaryIO: ...

    def erase_all(self) -> None: ...


class LogDirectory:
    """`LogStore` over a log directory (`autopilot.ulog.files`); `active()` names the file being
    written, which LOG_ERASE keeps."""

    def __init__(self, root: Path | str, active: Callable[[], Path | None] = lambda: None) -> None:
        self.root = Path(root)
        self.active = active

    def entries(self) -> Sequence[LogFile]:
        return list_logs(self.root)

    def open(self, entry: LogFile) -> BinaryIO:
        return open(entry.path, "rb")

    def erase_all(self) -> None:
        erase_logs(self.root, self.active)


class Refusal(enum.Enum):
    UNKNOWN_ID = "LOG_REQUEST_DATA for an id not in the listing"
    OPEN_FAILED = "log file could not be opened"
    READ_FAILED = "log file could not be read"


@dataclass
class _Listing:
    next_id: int
    last_id: int


@dataclass
class _Reading:
    id: int
    ofs: int
    end: int


class LogTransfer:
    """The state of one client's listing or download (see the module docstring)."""

    def __init__(self, store: LogStore) -> None:
        self.store = store
        self.entries: list[LogFile] | None = None  # the listing ids refer to
        self._listing: _Listing | None = None
        self._no_logs_pending = False
        self._reading: _Reading | None = None
        self._file: tuple[int, BinaryIO] | None = None  # the open log (kept between chunk requests)
        self._end_of_log: tuple[int, int] | None = None  # (id, ofs) of a count-0 LOG_DATA to send
        self.refused: dict[Refusal, int] = {r: 0 for r in Refusal}
        self._handlers = {"LOG_REQUEST_LIST": self._on_request_list, "LOG_REQUEST_DATA": self._on_request_data,
                          "LOG_REQUEST_END": self._on_request_end, "LOG_ERASE": self._on_erase}

    @property
    def busy(self) -> bool:
        return (self._listing is not None or self._no_logs_pending or self._reading is not None
                or self._end_of_log is not None)

    def handle(self, msg) -> bool:
        """Take one LOG_* request; False for any other message."""
        handler = self._handlers.get(msg.get_type())
        if handler is None:
            return False
        handler(msg)
        return True

    # ---- requests ---------------------------------------------------------------------------
    def _snapshot(self) -> list[LogFile]:
        self.entries = list(self.store.entries())
        return self.entries

    def _on_request_list(self, msg) -> None:
        self._reading, self._end_of_log = None, None
        self._close_file()
        entries = self._snapshot()
        if not entries:
            self._listing, self._no_logs_pending = None, True
            return
        n = len(entries)
        first = min(int(msg.start), n - 1)
        last = n - 1 if int(msg.end) >= n else max(first, int(msg.end))
        self._listing = _Listing(first, last)

    def _on_request_data(self, msg) -> None:
        self._listing = None
        entries = self.entries if self.entries is not None else self._snapshot()
        log_id, ofs, count = int(msg.id), int(msg.ofs), int(msg.count)
        if not 0 <= log_id < len(entries):
            self.refused[Refusal.UNKNOWN_ID] += 1
            return
        entry = entries[log_id]
        end = min(entry.size_bytes, ofs + count)
        self._reading = None
        if ofs >= end:  # at or past the end of the log (or count 0): one empty LOG_DATA
            self._end_of_log = (log_id, ofs)
            return
        self._end_of_log = None
        if self._file is None or self._file[0] != log_id:
            self._close_file()
            try:
                self._file = (log_id, self.store.open(entry))
            except OSError:
                self.refused[Refusal.OPEN_FAILED] += 1
                return
        self._reading = _Reading(log_id, ofs, end)

    def _on_request_end(self, msg) -> None:
        self._listing, self._no_logs_pending, self._end_of_log, self._reading = None, False, None, None
        self._close_file()

    def _on_erase(self, msg) -> None:
        self._on_request_end(msg)
        self.store.erase_all()
        self.entries = None

    def _close_file(self) -> None:
        if self._file is not None:
            try:
                self._file[1].close()
            except OSError:
                pass
            self._file = None

    # ---- answers ----------------------------------------------------------------------------
    def service(self, budget_bytes: int, send: Send) -> int:
        """Send what is due, at most `budget_bytes` of MAVLink frames. Returns the bytes counted."""
        used = 0
        if self._no_logs_pending and used + ENTRY_FRAME_BYTES <= budget_bytes:
            send(mavlink.MAVLink_log_entry_message(0, 0, 0, 0, 0))
            self._no_logs_pending = False
            used += ENTRY_FRAME_BYTES
        while self._listing is not None and used + ENTRY_FRAME_BYTES <= budget_bytes:
            lst, entries = self._listing, self.entries or []
            e = entries[lst.next_id]
            send(mavlink.MAVLink_log_entry_message(lst.next_id, len(entries), len(entries) - 1,
                                                  max(0, e.time_utc_s) & 0xFFFFFFFF, e.size_bytes & 0xFFFFFFFF))
            used += ENTRY_FRAME_BYTES
            if lst.next_id >= lst.last_id:
                self._listing = None
            else:
                lst.next_id += 1
        if self._end_of_log is not None and used + DATA_FRAME_BYTES <= budget_bytes:
            log_id, ofs = self._end_of_log
            send(mavlink.MAVLink_log_data_message(log_id, ofs & 0xFFFFFFFF, 0, [0] * CHUNK))
            self._end_of_log = None
            used += DATA_FRAME_BYTES
        reading = self._reading
        if reading is not None and self._file is not None:
            n_chunks = min((budget_bytes - used) // DATA_FRAME_BYTES, -(-(reading.end - reading.ofs) // CHUNK))
            if n_chunks > 0:
                fh = self._file[1]
                try:
                    fh.seek(reading.ofs)
                    block = fh.read(min(reading.end - reading.ofs, n_chunks * CHUNK))
                except (OSError, ValueError):
                    self.refused[Refusal.READ_FAILED] += 1
                    block = b""
                for k in range(0, len(block), CHUNK):
                    part = block[k:k + CHUNK]
                    send(mavlink.MAVLink_log_data_message(reading.id, reading.ofs, len(part),
                                                          list(part.ljust(CHUNK, b"\0"))))
                    reading.ofs += len(part)
                    used += DATA_FRAME_BYTES
                if not block:  # the file shrank or vanished: tell the client it ended here
                    self._end_of_log = (reading.id, reading.ofs)
                    self._reading = None
                elif reading.ofs >= reading.end:
                    self._reading = None  # the file stays open for the next chunk request
        return used


class LogService:
    """The shell the vehicle routes LOG_REQUEST_LIST / _DATA / _END and LOG_ERASE to:

        GCS_HANDLERS["LOG_REQUEST_LIST"] = lambda v, link, msg: v.logs.handle(link, msg)   # (and the other three)
        v.logs.service()                                                                  # in Vehicle.service()

    Each link gets its own transfer; answers go to the link the request came on."""

    def __init__(self, store: LogStore, budget_bytes: int = DEFAULT_BUDGET_BYTES) -> None:
        self.store = store
        self.budget_bytes = budget_bytes
        self._transfers: dict[int, tuple[object, LogTransfer]] = {}

    def handle(self, link, msg) -> bool:
        key = id(link)
        if key not in self._transfers:
            self._transfers[key] = (link, LogTransfer(self.store))
        return self._transfers[key][1].handle(msg)

    def service(self, budget_bytes: int | None = None) -> int:
        """Answer on every link, `budget_bytes` (default: the constructor's) shared in total."""
        left = self.budget_bytes if budget_bytes is None else budget_bytes
        used = 0
        for link, transfer in list(self._transfers.values()):
            if transfer.busy and left > 0:
                n = transfer.service(left, link.send)
                used += n
                left -= n
        return used

