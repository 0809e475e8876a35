"""On-disk cache of verified gain designs, keyed by everything the design depends on.

Key: SHA-256 of the canonical JSON of (format version, the design spec: vehicle parameters, box
with its parameterisation, region, margin, model options; `autopilot.lpv.design.design_spec`).
Format 2 added the model options (integrators, prefilter) and the box's parameterisation. A cache file holds the arrays (npz) and a JSON header with the key and a SHA-256 of the
array bytes. On load the header key, the array digest and shapes are checked, and the caller
re-verifies the gains independently: a corrupt, stale or tampered file is never trusted.
"""
from __future__ import annotations

import hashlib
import io
import json
import os
import tempfile
import zipfile
from pathlib import Path

import numpy as np

FORMAT_VERSION = 2


class CacheMiss(LookupError):
    """No usable cache entry (absent, stale, corrupt): the reason is the message."""


def default_cache_dir() -> Path:
    env = os.environ.get("LPV_CACHE_DIR")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "lpv-quad" / "gains"


def design_key(spec: dict) -> str:
    blob = json.dumps({"format": FORMAT_VERSION, **spec}, sort_keys=True, separators=(",", ":"), default=float)
    return hashlib.sha256(blob.encode()).hexdigest()


def _digest(arrays: dict[str, np.ndarray]) -> str:
    h = hashlib.sha256()
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name], dtype=np.float64)
        h.update(name.encode())
        h.update(str(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()


def path_for(cache_dir: Path, key: str) -> Path:
    return Path(cache_dir) / f"design-{key[:24]}.npz"


def save(cache_dir: Path, key: str, arrays: dict[str, np.ndarray], meta: dict) -> Path:
    """Write atomically (temp file + rename) so a crash never leaves a half-written entry."""
    cache_dir = Path(cache_dir)
    cache_dir.mkdir(parents=True, exist_ok=True)
    header = {"key": key, "format": FORMAT_VERSION, "digest": _digest(arrays), "meta": meta}
    buf = io.BytesIO()
    np.savez(buf, header=np.frombuffer(json.dumps(header).encode(), dtype=np.uint8), **arrays)
    target = path_for(cache_dir, key)
    fd, tmp = tempfile.mkstemp(dir=cache_dir, prefix=".tmp-", suffix=".npz")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(buf.getvalue())
        os.chmod(tmp, 0o644)
        os.replace(tmp, target)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return target


def load(cache_dir: Path, key: str, expected_shapes: dict[str, tuple[int, ...]]) -> tuple[dict[str, np.ndarray], dict]:
    """Arrays and metadata of the entry for `key`; raises CacheMiss with the reason otherwise."""
    target = path_for(cache_dir, key)
    if not target.exists():
        raise CacheMiss(f"no cache entry {target.name}")
    try:
        with np.load(target, allow_pickle=False) as data:
            header = json.loads(bytes(data["header"]).decode())
            arrays = {name: np.array(data[name]) for name in data.files if name != "header"}
    except (OSError, ValueError, KeyError, zipfile.BadZipFile, json.JSONDecodeError, UnicodeDecodeError, EOFError) as exc:
        raise CacheMiss(f"corrupt cache entry {target.name}: {exc}") from None
    if header.get("key") != key or header.get("format") != FORMAT_VERSION:
        raise CacheMiss(f"stale cache entry {target.name}")
    for name, shape in expected_shapes.items():
        if name not in arrays:
            raise CacheMiss(f"cache entry {target.name}: no array {name!r}")
        if arrays[name].shape != tuple(shape):
            raise CacheMiss(f"cache entry {target.name}: {name} has shape {arrays[name].shape}, expected {shape}")
    if header.get("digest") != _digest(arrays):
        raise CacheMiss(f"cache entry {target.name}: array digest mismatch (tampered or corrupt)")
    return arrays, header.get("meta", {})


def scan(cache_dir: Path) -> list[tuple[str, dict]]:
    """(key, metadata) of every readable entry in `cache_dir` (headers only, nothing verified).

    For finding a warm start; an entry found here is loaded with `load`, which checks it.
    """
    out = []
    cache_dir = Path(cache_dir)
    if not cache_dir.is_dir():
        return out
    for path in sorted(cache_dir.glob("design-*.npz")):
        try:
            with np.load(path, allow_pickle=False) as data:
                header = json.loads(bytes(data["header"]).decode())
        except (OSError, ValueError, KeyError, zipfile.BadZipFile, json.JSONDecodeError, UnicodeDecodeError, EOFError):
            continue
        if isinstance(header, dict) and isinstance(header.get("key"), str):
            out.append((header["key"], header.get("meta", {}) if isinstance(header.get("meta"), dict) else {}))
    return out
