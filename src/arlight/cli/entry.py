"""The ``arlight`` executable: the command line of :mod:`arlight.cli.main`, with a missing
compute backend reported as one clear message instead of a traceback (the verbs' modules set the
backend up when they are imported)."""

from __future__ import annotations

import sys

from arlight.core.backend import BackendError


def main() -> None:
    """Import the command line and run it; exit 1 with the backend's message if none works."""
    try:
        from arlight.cli.main import app
    except BackendError as error:
        print(f"arlight: no compute backend: {error}", file=sys.stderr)
        raise SystemExit(1) from None
    app()
