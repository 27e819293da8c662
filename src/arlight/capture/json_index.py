"""Reading the JSON index files of capture formats with errors that name the file and the key."""

from __future__ import annotations

import json
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from arlight.capture.frame import CaptureError


def load_json(path: Path) -> dict:
    """Parse ``path``; CaptureError if it is missing, not JSON, or not an object."""
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError as error:
        raise CaptureError(f"{path}: no such file") from error
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise CaptureError(f"{path}: not valid JSON ({error})") from error
    if not isinstance(data, dict):
        raise CaptureError(f"{path}: expected a JSON object at the top level")
    return data


@contextmanager
def fields(where: str, what: str) -> Iterator[None]:
    """Turn a missing key or a malformed value while reading ``what`` into a CaptureError naming it."""
    try:
        yield
    except KeyError as error:
        raise CaptureError(f"{where}: {what} lacks {error.args[0]!r}") from error
    except (TypeError, ValueError) as error:
        if isinstance(error, CaptureError):
            raise
        raise CaptureError(f"{where}: {what} has a malformed value ({type(error).__name__}: {error})") from error
