"""A content-addressed disk cache for renders: re-running a simulation with the same scene,
camera, pose and settings reads the result back instead of path tracing it again.

The key is a SHA-256 over a canonical JSON description plus the bytes of every file the scene
refers to. Entries are ``.npz`` files under ``ARLIGHT_CACHE`` (default ``~/.cache/arlight``),
written atomically; ``ARLIGHT_CACHE=off`` disables the cache.
"""

from __future__ import annotations

import hashlib
import json
import os
from functools import cache
from pathlib import Path

import numpy as np


def cache_dir() -> Path | None:
    """The cache folder, or None when caching is off."""
    value = os.environ.get("ARLIGHT_CACHE", "")
    if value.lower() in ("off", "0", "false", "no"):
        return None
    return Path(value) if value else Path.home() / ".cache" / "arlight"


@cache
def _file_digest(path: str, size: int, mtime_ns: int) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def file_digest(path: Path) -> str:
    """SHA-256 of a file's bytes (memoised per size and modification time)."""
    stat = path.stat()
    return _file_digest(str(path), stat.st_size, stat.st_mtime_ns)


def content_key(description: dict, files: list[Path]) -> str:
    """The cache key of a JSON-serialisable ``description`` and the files it depends on."""
    payload = json.dumps(description, sort_keys=True, default=_jsonable)
    digest = hashlib.sha256(payload.encode())
    for path in sorted(files):
        digest.update(file_digest(path).encode())
    return digest.hexdigest()[:32]


def _jsonable(value):
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"not serialisable for a cache key: {type(value).__name__}")


def load(key: str) -> dict[str, np.ndarray] | None:
    """The arrays stored under ``key``, or None on a miss (or a damaged entry, which is removed)."""
    folder = cache_dir()
    if folder is None:
        return None
    path = folder / f"{key}.npz"
    if not path.is_file():
        return None
    try:
        with np.load(path, allow_pickle=False) as data:
            return {name: data[name] for name in data.files}
    except (OSError, ValueError, EOFError):
        path.unlink(missing_ok=True)
        return None


def store(key: str, arrays: dict[str, np.ndarray]) -> None:
    """Store ``arrays`` under ``key`` (no-op when caching is off)."""
    folder = cache_dir()
    if folder is None:
        return
    folder.mkdir(parents=True, exist_ok=True)
    temporary = folder / f"{key}.{os.getpid()}.tmp.npz"
    np.savez(temporary, **arrays)
    temporary.replace(folder / f"{key}.npz")
