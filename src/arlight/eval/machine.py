"""A description of the machine and backend, recorded with every benchmark."""

from __future__ import annotations

import os
import platform
from datetime import datetime, timezone

from arlight.core import backend


def machine_info() -> dict:
    """CPU model, core count, OS, Python, the compute backend in use, and the date (UTC, ISO 8601)."""
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as handle:
            cpu = next(line.split(":", 1)[1].strip() for line in handle if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    details = backend.info()
    return {"cpu": cpu, "cores": os.cpu_count(), "os": f"{platform.system()} {platform.release()}",
            "python": platform.python_version(), "backend": details.variant, "gpu": details.gpu,
            "date": datetime.now(timezone.utc).isoformat(timespec="seconds")}
