"""The client's test animation of thesis figure 6.9: the camera moves straight towards the
virtual object, from where it covers about 11 % of the screen to where it fills it."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from arlight.core.pose import look_at


def distance_for_coverage(coverage: Callable[[float], float], target: float, low: float, high: float,
                          steps: int = 12) -> float:
    """The distance in [low, high] metres at which ``coverage(distance)`` (falling with distance)
    is ``target``, by bisection."""
    for _ in range(steps):
        middle = 0.5 * (low + high)
        low, high = (middle, high) if coverage(middle) > target else (low, middle)
    return 0.5 * (low + high)


def approach_poses(start: np.ndarray, target: np.ndarray, coverage: Callable[[np.ndarray], float], count: int,
                   start_coverage: float = 0.11, end_coverage: float = 0.995) -> np.ndarray:
    """``count`` world_from_camera poses (count, 4, 4) on the line from ``start`` (3,) to
    ``target`` (3,), looking at the target, from ``start_coverage`` to ``end_coverage`` of the
    screen; ``coverage(pose)`` measures the object's share of the screen for a pose."""
    start, target = np.asarray(start, np.float64), np.asarray(target, np.float64)
    direction = (start - target) / np.linalg.norm(start - target)
    span = float(np.linalg.norm(start - target))

    def at(distance: float) -> float:
        return coverage(look_at(target + direction * distance, target))

    far = distance_for_coverage(at, start_coverage, 0.01, span)
    near = distance_for_coverage(at, end_coverage, 0.01, far)
    distances = np.geomspace(far, near, count)
    return np.stack([look_at(target + direction * d, target) for d in distances])
