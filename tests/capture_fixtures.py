"""Small synthetic captures written by the tests: frames with a known camera, depth and path."""

from __future__ import annotations

import numpy as np

from arlight.capture.frame import Frame
from arlight.core.cameras import PinholeCamera
from arlight.core.pose import look_at

CAMERA = PinholeCamera(32, 24, 30.0, 31.0, 15.5, 11.5)


def synthetic_frames(count: int = 4, seed: int = 0) -> list[Frame]:
    """``count`` frames on a straight 0.1 m-per-frame path looking at the origin, dense depth in [0.5, 3] m."""
    rng = np.random.default_rng(seed)
    frames = []
    for i in range(count):
        colour = np.round(rng.uniform(size=(24, 32, 3)) * 255) / 255
        depth = np.round(rng.uniform(0.5, 3.0, (24, 32)) * 1000) / 1000
        depth[:2] = 0.0  # no depth in the top rows
        pose = look_at([0.1 * i, 0.0, -2.0], [0.0, 0.0, 0.0])
        frames.append(Frame(i, i / 30.0, colour.astype(np.float32), pose, CAMERA, depth=depth.astype(np.float32)))
    return frames
