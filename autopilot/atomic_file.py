"""Replacing a file so that a crash leaves either the old or the new one, never a torn one: a
temporary file in the same folder, written and fsync'ed, then `os.replace`d over the target
(the parameter store and the signing key store write this way)."""
from __future__ import annotations

import os
import tempfile
from pathlib import Path


def replace_file(path: Path, data: bytes, *, mode: int | None = None, sync_dir: bool = False) -> None:
    """Write `data` to `path` atomically; `mode` set on the new file before it holds anything
    (mkstemp's 0600 otherwise); `sync_dir`: fsync the folder too, so the rename itself survives a
    power loss. OSError on failure, the old file then stays."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=path.name + ".", suffix=".tmp", dir=path.parent)
    try:
        if mode is not None:
            os.fchmod(fd, mode)
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    if sync_dir:
        dir_fd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(dir_fd)
        finally:
            os.close(dir_fd)
