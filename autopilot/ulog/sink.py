"""One log file being written (the writer thread's I/O): bytes collect in `buffer`, `flush()`
writes them every `flush_interval_s` and fsyncs every `fsync_interval_s` (< 0: never). A failing
open or write closes the file and reports why through `notify(severity, text)`; the caller then
drops what it would have written until the next `open`.
"""
from __future__ import annotations

import errno
import logging
import os
from pathlib import Path
from typing import Callable

from autopilot.ulog.files import new_log_path
from px4.wire import Severity

log = logging.getLogger(__name__)

Notify = Callable[[Severity, str], None]
STATUSTEXT_CHARS = 50


def reason(exc: OSError) -> str:
    """A short cause for a STATUSTEXT."""
    if exc.errno == errno.ENOSPC:
        return "disk full"
    if exc.errno in (errno.EACCES, errno.EPERM, errno.EROFS):
        return "log dir not writable"
    return exc.strerror or type(exc).__name__


class LogSink:
    def __init__(self, notify: Notify, flush_interval_s: float, fsync_interval_s: float,
                 clock: Callable[[], float]) -> None:
        self.notify = notify
        self.flush_interval_s = flush_interval_s
        self.fsync_interval_s = fsync_interval_s
        self._clock = clock
        self.buffer = bytearray()  # the same object for the sink's life (callers may hold it)
        self.path: Path | None = None
        self.files = self.errors = self.bytes_written = 0
        self._fd: int | None = None
        self._last_flush = self._last_fsync = 0.0

    @property
    def is_open(self) -> bool:
        return self._fd is not None

    def open(self, root: Path, utc_us: int | None, first: bytes) -> Path | None:
        """Create the next log file under `root` and write `first` to it. None when that failed."""
        self.close()
        try:
            path = new_log_path(root, utc_us)
            path.parent.mkdir(parents=True, exist_ok=True)
            self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        except OSError as exc:
            log.warning("cannot open a log in %s: %s", root, exc)
            self._fail(f"Logging off: {reason(exc)}")
            return None
        self.path = path
        self.files += 1
        self._last_flush = self._last_fsync = self._clock()
        self.buffer.clear()
        self.buffer += first
        self.flush(force=True)
        return self.path

    def flush(self, force: bool = False, next_chunk: bytes = b"") -> None:
        """Write the buffer when due (or `force`); it then starts again with `next_chunk`."""
        if self._fd is None:
            self.buffer.clear()
            return
        now = self._clock()
        if not force and now - self._last_flush < self.flush_interval_s:
            return
        self._last_flush = now
        if self.buffer:
            with memoryview(self.buffer) as view:
                data = view
                try:
                    while data:
                        n = os.write(self._fd, data)
                        self.bytes_written += n
                        data = data[n:]
                except OSError as exc:
                    log.warning("log write failed: %s", exc)
                    failed = exc
                else:
                    failed = None
                finally:
                    data.release()
            if failed is not None:
                self._fail(f"Logging stopped: {reason(failed)}")
                return
            self.buffer.clear()
            self.buffer += next_chunk
        if 0 <= self.fsync_interval_s <= now - self._last_fsync:
            self._last_fsync = now
            try:
                os.fsync(self._fd)
            except OSError:
                pass

    def close(self) -> None:
        """Write what is buffered, fsync, close (no-op when closed)."""
        if self._fd is None:
            self.buffer.clear()
            return
        self.flush(force=True)
        fd, self._fd = self._fd, None
        if fd is not None:
            try:
                os.fsync(fd)
            except OSError:
                pass
            os.close(fd)
        self.path = None
        self.buffer.clear()

    def _fail(self, text: str) -> None:
        self.errors += 1
        self.notify(Severity.WARNING, text[:STATUSTEXT_CHARS])
        fd, self._fd = self._fd, None
        if fd is not None:
            try:
                os.close(fd)
            except OSError:
                pass
        self.path = None
        self.buffer.clear()
