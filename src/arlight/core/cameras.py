"""Camera models: pinhole with Brown-Conrady distortion, equidistant fisheye, Scaramuzza omnidirectional.

All models share one interface, in OpenCV camera axes (x right, y down, z forward) and pixel
coordinates whose integer values are pixel centres (OpenCV's convention):

* ``project(points)``: camera-space points ``(N, 3)`` metres -> ``(pixels (N, 2) float64, valid (N,) bool)``;
* ``unproject(pixels)``: ``(N, 2)`` -> unit ray directions ``(N, 3)`` float64 in camera space;
* ``width``, ``height``: image size in pixels.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


def _as_points(points: np.ndarray) -> np.ndarray:
    points = np.asarray(points, np.float64)
    if points.ndim != 2 or points.shape[1] != 3:
        raise ValueError(f"expected points of shape (N, 3), got {points.shape}")
    return points


def _normalise(vectors: np.ndarray) -> np.ndarray:
    return vectors / np.linalg.norm(vectors, axis=-1, keepdims=True)


@dataclass(frozen=True)
class PinholeCamera:
    """Pinhole camera with optional Brown-Conrady distortion (OpenCV's 5-parameter model).

    fx, fy, cx, cy: pixels. distortion: (k1, k2, p1, p2, k3), dimensionless.
    """

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    distortion: tuple[float, float, float, float, float] = (0.0, 0.0, 0.0, 0.0, 0.0)

    @property
    def matrix(self) -> np.ndarray:
        """3x3 intrinsic matrix K."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def is_distorted(self) -> bool:
        return any(self.distortion)

    def _distort(self, xy: np.ndarray) -> np.ndarray:
        k1, k2, p1, p2, k3 = self.distortion
        x, y = xy[:, 0], xy[:, 1]
        r2 = x * x + y * y
        radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
        xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
        yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
        return np.stack([xd, yd], axis=1)

    def _undistort(self, xy_distorted: np.ndarray, iterations: int = 20) -> np.ndarray:
        """Invert the distortion by fixed-point iteration (as OpenCV's undistortPoints does)."""
        k1, k2, p1, p2, k3 = self.distortion
        xy = xy_distorted.copy()
        for _ in range(iterations):
            x, y = xy[:, 0], xy[:, 1]
            r2 = x * x + y * y
            radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
            dx = 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
            dy = p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
            xy = np.stack([(xy_distorted[:, 0] - dx) / radial, (xy_distorted[:, 1] - dy) / radial], axis=1)
        return xy

    def project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        points = _as_points(points)
        z = points[:, 2]
        valid = z > 1e-9
        xy = points[:, :2] / np.where(valid, z, 1.0)[:, None]
        if self.is_distorted:
            xy = self._distort(xy)
        pixels = np.stack([self.fx * xy[:, 0] + self.cx, self.fy * xy[:, 1] + self.cy], axis=1)
        return pixels, valid

    def unproject(self, pixels: np.ndarray) -> np.ndarray:
        pixels = np.asarray(pixels, np.float64)
        xy = np.stack([(pixels[:, 0] - self.cx) / self.fx, (pixels[:, 1] - self.cy) / self.fy], axis=1)
        if self.is_distorted:
            xy = self._undistort(xy)
        return _normalise(np.concatenate([xy, np.ones((len(xy), 1))], axis=1))

    def scaled(self, width: int, height: int) -> "PinholeCamera":
        """The same camera resampled to another resolution (distortion unchanged)."""
        sx, sy = width / self.width, height / self.height
        return PinholeCamera(
            width, height, self.fx * sx, self.fy * sy, (self.cx + 0.5) * sx - 0.5, (self.cy + 0.5) * sy - 0.5,
            self.distortion,
        )


@dataclass(frozen=True)
class EquidistantFisheyeCamera:
    """Equidistant fisheye: image radius r = f * theta, theta the angle to the optical axis.

    focal: pixels per radian. max_theta: largest angle imaged, radians (pi/2 for a 180-degree lens).
    """

    width: int
    height: int
    focal: float
    cx: float
    cy: float
    max_theta: float = np.pi / 2

    def project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        points = _as_points(points)
        radial = np.hypot(points[:, 0], points[:, 1])
        theta = np.arctan2(radial, points[:, 2])
        phi = np.arctan2(points[:, 1], points[:, 0])
        r = self.focal * theta
        pixels = np.stack([self.cx + r * np.cos(phi), self.cy + r * np.sin(phi)], axis=1)
        return pixels, theta <= self.max_theta

    def unproject(self, pixels: np.ndarray) -> np.ndarray:
        pixels = np.asarray(pixels, np.float64)
        dx, dy = pixels[:, 0] - self.cx, pixels[:, 1] - self.cy
        theta = np.hypot(dx, dy) / self.focal
        phi = np.arctan2(dy, dx)
        sin_theta = np.sin(theta)
        return np.stack([sin_theta * np.cos(phi), sin_theta * np.sin(phi), np.cos(theta)], axis=1)


@dataclass(frozen=True)
class ScaramuzzaCamera:
    """Scaramuzza's omnidirectional model (OCamCalib), in OpenCV axes.

    A pixel (u, v) maps through the inverse of the affine ``[[c, d], [e, 1]]`` about (cx, cy) to
    sensor coordinates (x, y), rho = |(x, y)|, and to the ray ``(x, y, -poly(rho))`` where
    ``poly(rho) = a0 + a1 rho + a2 rho^2 + ...`` (OCamCalib's a0 is negative for a forward view).
    ``poly`` is given lowest order first, in pixels. ``max_theta`` bounds the imaged angle, radians.
    """

    width: int
    height: int
    poly: tuple[float, ...]
    cx: float
    cy: float
    c: float = 1.0
    d: float = 0.0
    e: float = 0.0
    max_theta: float = np.pi / 2
    _lookup: tuple[np.ndarray, np.ndarray] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        # theta(rho) is monotonic over the imaged range: tabulate it once to invert it in project().
        rho_max = 2.0 * np.hypot(self.width, self.height)
        rho = np.linspace(0.0, rho_max, 8192)
        theta = np.arctan2(rho, -np.polyval(self.poly[::-1], rho))
        keep = np.concatenate([[True], np.diff(theta) > 0])
        first_drop = np.argmin(keep) if not keep.all() else len(rho)
        object.__setattr__(self, "_lookup", (theta[:first_drop], rho[:first_drop]))

    @property
    def _affine(self) -> np.ndarray:
        return np.array([[self.c, self.d], [self.e, 1.0]])

    def _sensor_from_pixels(self, pixels: np.ndarray) -> np.ndarray:
        centred = np.asarray(pixels, np.float64) - [self.cx, self.cy]
        return centred @ np.linalg.inv(self._affine).T

    def unproject(self, pixels: np.ndarray) -> np.ndarray:
        xy = self._sensor_from_pixels(pixels)
        rho = np.hypot(xy[:, 0], xy[:, 1])
        z = -np.polyval(self.poly[::-1], rho)
        return _normalise(np.concatenate([xy, z[:, None]], axis=1))

    def project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        points = _as_points(points)
        radial = np.hypot(points[:, 0], points[:, 1])
        theta = np.arctan2(radial, points[:, 2])
        table_theta, table_rho = self._lookup
        rho = np.interp(theta, table_theta, table_rho)
        coefficients = np.asarray(self.poly[::-1], np.float64)  # highest order first, for polyval
        slope = np.polyder(coefficients)
        cos_theta, sin_theta = np.cos(theta), np.sin(theta)
        for _ in range(3):  # Newton on g(rho) = rho cos(theta) + poly(rho) sin(theta) = 0
            g = rho * cos_theta + np.polyval(coefficients, rho) * sin_theta
            rho = rho - g / (cos_theta + np.polyval(slope, rho) * sin_theta)
        scale = np.where(radial > 0, rho / np.where(radial > 0, radial, 1.0), 0.0)
        xy = points[:, :2] * scale[:, None]
        pixels = xy @ self._affine.T + [self.cx, self.cy]
        valid = (theta <= min(self.max_theta, table_theta[-1])) & (np.linalg.norm(points, axis=1) > 0)
        return pixels, valid


Camera = PinholeCamera | EquidistantFisheyeCamera | ScaramuzzaCamera


def camera_rays(camera: Camera, world_from_camera: np.ndarray, pixels: np.ndarray) -> tuple[np.ndarray, np.ndarray,
                                                                                            np.ndarray]:
    """World-space rays through image coordinates ``pixels`` (N, 2).

    Returns origins (N, 3), unit directions (N, 3) float64 and valid (N,) bool (inside the
    imaged field: a fisheye's image circle).
    """
    directions = camera.unproject(pixels)
    if isinstance(camera, PinholeCamera):
        valid = np.ones(len(pixels), bool)
    else:
        theta = np.arccos(np.clip(directions[:, 2], -1.0, 1.0))
        valid = theta <= camera.max_theta
    world = directions @ np.asarray(world_from_camera)[:3, :3].T
    origins = np.broadcast_to(np.asarray(world_from_camera)[:3, 3], world.shape)
    return origins, world, valid


def pixel_grid(width: int, height: int) -> np.ndarray:
    """Centres of all pixels, row-major: ``(H * W, 2)`` float64 of (x, y)."""
    xs, ys = np.meshgrid(np.arange(width, dtype=np.float64), np.arange(height, dtype=np.float64))
    return np.stack([xs.ravel(), ys.ravel()], axis=1)


def backproject_depth(camera: PinholeCamera, depth: np.ndarray) -> np.ndarray:
    """Camera-space points of a depth image ``(H, W)`` metres along z -> ``(H, W, 3)`` float32.

    Pixels with depth <= 0 or non-finite give NaN points.
    """
    depth = np.asarray(depth, np.float64)
    if depth.shape != (camera.height, camera.width):
        raise ValueError(f"depth image is {depth.shape}, camera is {camera.height}x{camera.width}")
    rays = camera.unproject(pixel_grid(camera.width, camera.height))
    rays = rays / rays[:, 2:3]
    valid = np.isfinite(depth) & (depth > 0)
    points = rays * np.where(valid, depth, np.nan).reshape(-1, 1)
    return points.reshape(camera.height, camera.width, 3).astype(np.float32)
