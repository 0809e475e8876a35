"""Child processes of the launcher: start, wait for a ready line, forward output, stop by PID.

Children run in their own session (a terminal's Ctrl-C reaches only the launcher, which stops
them in order) and, on Linux, get SIGTERM if the launcher itself dies (PR_SET_PDEATHSIG), so
they are never orphaned.
"""
from __future__ import annotations

import ctypes
import os
import queue
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass

PR_SET_PDEATHSIG = 1


def _die_with_parent() -> None:  # runs in the child between fork and exec
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    except OSError:
        pass


class ChildFailed(RuntimeError):
    """A child exited or did not print its ready line in time."""


@dataclass(frozen=True)
class ReadyLine:
    text: str


class Child:
    """One child process whose stdout is read line by line on a thread.

    Until `ready()` returns, lines are queued for it; afterwards they are echoed to our stdout
    prefixed with the child's name. stderr is inherited (warnings reach the user directly).
    """

    def __init__(self, name: str, argv: list[str], env: dict[str, str] | None = None):
        self.name = name
        self.argv = argv
        self._lines: queue.Queue[str | None] = queue.Queue()
        self._echo = threading.Event()
        self.proc = subprocess.Popen(
            argv, stdout=subprocess.PIPE, stdin=subprocess.DEVNULL, text=True, bufsize=1,
            env={**os.environ, "PYTHONUNBUFFERED": "1", **(env or {})},
            start_new_session=True, preexec_fn=_die_with_parent if sys.platform.startswith("linux") else None,
        )
        self._reader = threading.Thread(target=self._read, name=f"{name}-stdout", daemon=True)
        self._reader.start()

    @property
    def pid(self) -> int:
        return self.proc.pid

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            if self._echo.is_set():
                print(f"[{self.name}] {line.rstrip()}", flush=True)
            else:
                self._lines.put(line.rstrip("\n"))
        self._lines.put(None)

    def ready(self, prefix: str, timeout_s: float) -> str:
        """The first stdout line starting with `prefix`; `ChildFailed` on exit or timeout."""
        deadline = time.monotonic() + timeout_s
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                raise ChildFailed(f"{self.name} printed no {prefix.strip()!r} line within {timeout_s:g} s")
            try:
                line = self._lines.get(timeout=min(left, 0.5))
            except queue.Empty:
                continue
            if line is None:
                self.proc.wait(timeout=5)
                raise ChildFailed(f"{self.name} exited with status {self.proc.returncode} before it was ready")
            if line.startswith(prefix):
                self._echo.set()
                return line
            print(f"[{self.name}] {line}", flush=True)

    def alive(self) -> bool:
        return self.proc.poll() is None

    def stop(self, timeout_s: float = 10.0) -> int:
        """SIGTERM by PID, SIGKILL after `timeout_s`; returns the exit status."""
        if self.proc.poll() is None:
            try:
                os.kill(self.proc.pid, signal.SIGTERM)
                self.proc.wait(timeout=timeout_s)
            except subprocess.TimeoutExpired:
                os.kill(self.proc.pid, signal.SIGKILL)
                self.proc.wait(timeout=timeout_s)
            except ProcessLookupError:
                self.proc.wait(timeout=timeout_s)
        self._reader.join(timeout=2.0)
        return self.proc.returncode
