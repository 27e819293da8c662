"""Smooth handheld camera paths: an orbit around a point of interest with a hand's slow shake, and
a scan of the whole room for environment acquisition."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from arlight.core.pose import look_at
from arlight.world.scene import Scene


@dataclass(frozen=True)
class Orbit:
    """An arc of ``sweep_deg`` degrees from ``start_deg`` around ``target`` (3,) at ``radius``
    metres and eye ``height``, always looking at the target. ``shake_m`` and ``shake_deg`` are
    the amplitudes of the hand's smooth tremor (sums of slow sinusoids with random phases)."""

    target: tuple[float, float, float]
    radius: float = 1.5
    height: float = 1.45
    start_deg: float = 190.0
    sweep_deg: float = 260.0
    shake_m: float = 0.02
    shake_deg: float = 1.0
    seed: int = 0

    def poses(self, count: int) -> np.ndarray:
        """``count`` world_from_camera poses ``(count, 4, 4)`` along the arc (OpenCV axes)."""
        rng = np.random.default_rng(self.seed)
        t = np.linspace(0.0, 1.0, count)
        angles = np.radians(self.start_deg + self.sweep_deg * t)
        target = np.asarray(self.target, np.float64)
        frequencies = np.array([0.7, 1.9, 3.1])
        phases = rng.uniform(0, 2 * np.pi, (6, 3))

        def tremor(row: int) -> np.ndarray:
            return np.sin(2 * np.pi * frequencies[None] * t[:, None] + phases[row][None]).sum(1) / 3

        eyes = np.stack([target[0] + self.radius * np.cos(angles), np.full(count, self.height),
                         target[2] + self.radius * np.sin(angles)], axis=1)
        eyes += self.shake_m * np.stack([tremor(0), tremor(1), tremor(2)], axis=1)
        distance = np.linalg.norm(eyes - target, axis=1, keepdims=True)
        aim = target + distance * np.radians(self.shake_deg) * np.stack([tremor(3), tremor(4), tremor(5)], axis=1)
        return np.stack([look_at(eye, point) for eye, point in zip(eyes, aim)])


def default_orbit(scene: Scene, seed: int = 0) -> Orbit:
    """An orbit around the scene's first virtual object (else the room's centre), sized to the room."""
    low, high = np.asarray(scene.room_min), np.asarray(scene.room_max)
    if scene.virtual_objects:
        target = np.asarray(scene.virtual_objects[0].position, np.float64) + [0, 0.1, 0]
    else:
        target = (low + high) / 2
    margin = np.minimum(target - low, high - target)[[0, 2]].min()
    radius = float(np.clip(margin - 0.3, 0.6, 1.8))
    return Orbit(target=tuple(target), radius=radius, height=float(min(target[1] + 0.7, high[1] - 0.4)), seed=seed)


@dataclass(frozen=True)
class RoomScan:
    """Environment acquisition (thesis section 7.6.1): the user walks a circle of ``radius``
    metres around ``centre`` (3,) at eye ``height``, turning the device twice a lap (facing out,
    then in across the room, each twice) and tilting it between ``pitch_deg`` (down, up) degrees
    three times a lap, so that walls, floor and the whole ceiling, lights included, are seen.
    ``shake_m``: amplitude of the hand's tremor."""

    centre: tuple[float, float, float]
    radius: float = 0.8
    height: float = 1.5
    pitch_deg: tuple[float, float] = (-50.0, 60.0)
    shake_m: float = 0.01
    seed: int = 0

    def poses(self, count: int) -> np.ndarray:
        """``count`` world_from_camera poses ``(count, 4, 4)`` along one turn (OpenCV axes)."""
        rng = np.random.default_rng(self.seed)
        t = np.linspace(0.0, 1.0, count, endpoint=False)
        walk = 2 * np.pi * t
        low, high = np.radians(self.pitch_deg)
        pitch = (low + high) / 2 + (high - low) / 2 * np.sin(3 * walk)
        centre = np.asarray(self.centre, np.float64)
        eyes = np.stack([centre[0] + self.radius * np.cos(walk), np.full(count, self.height),
                         centre[2] + self.radius * np.sin(walk)], axis=1)
        eyes += self.shake_m * rng.standard_normal((count, 3))
        yaw = 2 * walk
        view = np.stack([np.cos(yaw) * np.cos(pitch), np.sin(pitch), np.sin(yaw) * np.cos(pitch)], axis=1)
        return np.stack([look_at(eye, eye + direction) for eye, direction in zip(eyes, view)])


def default_scan(scene: Scene, seed: int = 0) -> RoomScan:
    """A scan from the middle of the room, its circle a fifth of the room's smaller side."""
    low, high = np.asarray(scene.room_min), np.asarray(scene.room_max)
    centre = (low + high) / 2
    return RoomScan(centre=tuple(centre), radius=float(np.min((high - low)[[0, 2]]) / 5),
                    height=float(min(1.5, high[1] - 0.3)), seed=seed)
