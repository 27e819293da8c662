"""Dr.Jit frozen functions (``dr.freeze``) that Python's cyclic garbage collector cannot
interrupt.

A frozen function records the kernels of its first call and replays them on later calls. If the
cyclic collector runs while a call is being recorded, it can free Dr.Jit variables that belong
to some other, earlier computation, inside the recording, which Dr.Jit answers by aborting the
process. So these calls pause the collector and re-enable it after the call (reference counting
still frees everything that is not in a cycle), and everything else behaves as ``dr.freeze``.
"""

from __future__ import annotations

import functools
import gc
from collections.abc import Callable

from arlight.core.backend import dr


def freeze(function: Callable) -> Callable:
    """``dr.freeze(function)``, called with the cyclic garbage collector paused."""
    frozen = dr.freeze(function)

    @functools.wraps(function)
    def call(*args, **kwargs):
        enabled = gc.isenabled()
        gc.disable()
        try:
            return frozen(*args, **kwargs)
        finally:
            if enabled:
                gc.enable()

    return call
