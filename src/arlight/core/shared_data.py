"""Locating the project's shared real data (``../shared/data`` beside the repository).

``ARLIGHT_DATA`` overrides the folder. Callers treat a missing folder as "not available here"
(tests skip with a reason, benchmarks leave the figure out), never as an error.
"""

from __future__ import annotations

import os
from pathlib import Path

_REPOSITORY = Path(__file__).resolve().parents[3]


def shared_data_dir() -> Path | None:
    """The shared data folder if it exists, else None."""
    explicit = os.environ.get("ARLIGHT_DATA")
    folder = Path(explicit) if explicit else _REPOSITORY.parent / "shared" / "data"
    return folder if folder.is_dir() else None


def shared_data(relative: str) -> Path | None:
    """Path of ``relative`` inside the shared data folder if it exists, else None."""
    folder = shared_data_dir()
    if folder is None:
        return None
    path = folder / relative
    return path if path.exists() else None
