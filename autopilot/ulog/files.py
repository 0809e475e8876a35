"""The log directory, laid out as PX4's (`logger.cpp` `get_log_file_name`):

    <root>/YYYY-MM-DD/HH_MM_SS.ulg      UTC date and time of the log start
    <root>/sess001/log001.ulg           when UTC is unknown

A second log starting within the same second gets `HH_MM_SS_1.ulg`. `list_logs` is the listing
the MAVLink log download serves (oldest first, so ids are stable while logs are only added).
"""
from __future__ import annotations

import datetime as dt
import os
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

SUFFIX = ".ulg"
MAX_FILES_PER_DIR = 999


@dataclass(frozen=True)
class LogFile:
    """One log: its path, size [bytes] and modification time [s since 1970, UTC] (LOG_ENTRY.time_utc)."""

    path: Path
    size_bytes: int
    time_utc_s: int


def utc_name(utc_us: int) -> tuple[str, str]:
    """(directory, file stem) for a log started at `utc_us`: ("2024-05-01", "12_30_05")."""
    t = dt.datetime.fromtimestamp(utc_us / 1e6, tz=dt.timezone.utc)
    return t.strftime("%Y-%m-%d"), t.strftime("%H_%M_%S")


def new_log_path(root: Path, utc_us: int | None) -> Path:
    """A path that does not exist yet (creates nothing). Raises OSError when none is free."""
    root = Path(root)
    if utc_us is not None and utc_us > 0:
        day, stem = utc_name(utc_us)
        for n in range(MAX_FILES_PER_DIR + 1):
            p = root / day / (f"{stem}{SUFFIX}" if n == 0 else f"{stem}_{n}{SUFFIX}")
            if not p.exists():
                return p
        raise OSError(f"no free log name for {day}/{stem}")
    sessions = sorted(d.name for d in root.glob("sess[0-9][0-9][0-9]")) if root.is_dir() else []
    session = root / (sessions[-1] if sessions else "sess001")
    for n in range(1, MAX_FILES_PER_DIR + 1):
        p = session / f"log{n:03d}{SUFFIX}"
        if not p.exists():
            return p
    raise OSError(f"{session} is full")


def list_logs(root: Path) -> list[LogFile]:
    """Every `<root>/<dir>/*.ulg`, sorted by directory then file name (chronological)."""
    root = Path(root)
    out: list[LogFile] = []
    try:
        dirs = sorted(d for d in root.iterdir() if d.is_dir())
    except OSError:
        return out
    for d in dirs:
        try:
            files = sorted(f for f in d.iterdir() if f.suffix == SUFFIX and f.is_file())
        except OSError:
            continue
        for f in files:
            try:
                st = f.stat()
            except OSError:
                continue
            out.append(LogFile(f, int(st.st_size), int(st.st_mtime)))
    return out


def erase_logs(root: Path, keep: Callable[[], Path | None] = lambda: None) -> int:
    """Delete every listed log except `keep()` (the file being written) and the directories left
    empty. Returns the number of files deleted; errors are skipped."""
    keep_path = keep()
    removed = 0
    for log in list_logs(root):
        if keep_path is not None and os.path.abspath(log.path) == os.path.abspath(keep_path):
            continue
        try:
            log.path.unlink()
            removed += 1
        except OSError:
            pass
    try:
        for d in Path(root).iterdir():
            if d.is_dir() and not any(d.iterdir()):
                shutil.rmtree(d, ignore_errors=True)
    except OSError:
        pass
    return removed
