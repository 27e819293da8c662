"""Step timers: named wall-clock steps, summarised like the thesis's tables 5.1 and 7.2."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager

import numpy as np
from rich.table import Table


class StepTimer:
    """Accumulates durations per named step, in the order steps first appear.

    ``clock`` returns seconds (``time.perf_counter`` by default; tests inject a fake one).
    Kernels launched asynchronously (Dr.Jit) must be evaluated inside the step to be counted.
    """

    def __init__(self, clock: Callable[[], float] = time.perf_counter) -> None:
        self._clock = clock
        self._durations: dict[str, list[float]] = {}

    @contextmanager
    def step(self, name: str) -> Iterator[None]:
        """Time the body of a ``with`` block as one occurrence of ``name``."""
        start = self._clock()
        try:
            yield
        finally:
            self.add(name, self._clock() - start)

    def add(self, name: str, seconds: float) -> None:
        """Record one occurrence of ``name`` that took ``seconds``."""
        self._durations.setdefault(name, []).append(seconds)

    def add_totals(self, other: "StepTimer") -> None:
        """Record one occurrence per step of ``other``, lasting the sum of its occurrences there
        (a frame timed step by step, its repeated steps counted once per frame)."""
        for name, durations in other._durations.items():
            self.add(name, float(sum(durations)))

    @property
    def steps(self) -> list[str]:
        return list(self._durations)

    def samples_ms(self, name: str) -> np.ndarray:
        """All recorded durations of ``name`` in milliseconds, ``(K,)``."""
        return np.asarray(self._durations[name]) * 1e3

    def medians_ms(self) -> dict[str, float]:
        """Median milliseconds per step, in step order."""
        return {name: float(np.median(self.samples_ms(name))) for name in self._durations}

    def table(self, title: str = "Timings") -> Table:
        """A rich table: step, count, median ms, mean ms, share of the summed medians."""
        medians = self.medians_ms()
        total = sum(medians.values()) or 1.0
        table = Table(title=title)
        for column in ("step", "count", "median ms", "mean ms", "share"):
            table.add_column(column, justify="left" if column == "step" else "right")
        for name, median in medians.items():
            samples = self.samples_ms(name)
            table.add_row(name, str(len(samples)), f"{median:.2f}", f"{samples.mean():.2f}", f"{median / total:.0%}")
        table.add_row("total", "", f"{sum(medians.values()):.2f}", "", "100%", style="bold")
        return table
