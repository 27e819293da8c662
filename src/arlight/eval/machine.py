"""A description of the machine and backend, recorded with every benchmark."""

from __future__ import annotations

import os
import platform

from arlight.core import backend


def machine_info() -> dict:
    """CPU model, core count, OS, Python, and the compute backend in use."""
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as handle:
            cpu = next(line.split(":", 1)[1].strip() for line in handle if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    details = backend.info()
    return {"cpu": cpu, "cores": os.cpu_count(), "os": f"{platform.system()} {platform.release()}",
            "python": platform.python_version(), "backend": details.variant, "gpu": details.gpu}
