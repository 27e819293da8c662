"""The LightModel the server broadcasts: virtual area lights (VALs) plus, per virtual object,
9 RGB spherical-harmonic coefficients of the indirect radiance around it (thesis 5.2.3, 5.2.4).

A VAL is a disk-shaped Lambertian emitter (eq. 5.4): position (metres), unit normal, radiant
intensity I_perp per RGB channel (W/sr), and area (m^2). Its contribution to the irradiance of a
surface point x with normal n is E = pi I cos(theta_x) cos(theta_j) / (pi r^2 + A).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from arlight.core import sh


@dataclass
class LightModel:
    """positions, normals, intensity: (M, 3) float32; area: (M,) float32; sh: (K, 9, 3) float32
    radiance SH per virtual object (in the order the scene lists them); sequence: u32 counter;
    timestamp: seconds."""

    positions: np.ndarray
    normals: np.ndarray
    intensity: np.ndarray
    area: np.ndarray
    sh: np.ndarray = field(default_factory=lambda: np.zeros((0, 9, 3), np.float32))
    sequence: int = 0
    timestamp: float = 0.0

    def __post_init__(self) -> None:
        self.positions = np.asarray(self.positions, np.float32).reshape(-1, 3)
        self.normals = np.asarray(self.normals, np.float32).reshape(-1, 3)
        self.intensity = np.asarray(self.intensity, np.float32).reshape(-1, 3)
        self.area = np.asarray(self.area, np.float32).reshape(-1)
        self.sh = np.asarray(self.sh, np.float32).reshape(-1, 9, 3)
        m = len(self.positions)
        if not (len(self.normals) == len(self.intensity) == len(self.area) == m):
            raise ValueError("positions, normals, intensity and area must describe the same number of VALs")

    @property
    def count(self) -> int:
        return len(self.positions)

    def irradiance(self, points: np.ndarray, normals: np.ndarray, visibility: np.ndarray | None = None) -> np.ndarray:
        """Irradiance (N, 3) W/m^2 from all VALs at points (N, 3) with normals (N, 3), eq. 5.4;
        unoccluded, or weighted by ``visibility`` (N, M) in [0, 1] of each VAL from each point."""
        d = self.positions[None, :, :] - np.asarray(points, np.float64)[:, None, :]  # (N, M, 3)
        r2 = np.sum(d * d, axis=2)
        direction = d / np.sqrt(np.maximum(r2, 1e-12))[..., None]
        cos_receiver = np.clip(np.sum(direction * np.asarray(normals, np.float64)[:, None, :], axis=2), 0, None)
        cos_emitter = np.clip(-np.sum(direction * self.normals[None], axis=2), 0, None)
        weight = np.pi * cos_receiver * cos_emitter / (np.pi * r2 + self.area[None])
        if visibility is not None:
            weight = weight * visibility
        return (weight @ self.intensity).astype(np.float32)

    def main_light(self, centre: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The brightest VAL as seen from ``centre`` (3,): unit direction towards it and the
        irradiance (3,) it gives a surface at ``centre`` facing it (what WebXR/ARCore/ARKit call
        the main light). Zeros when the model has no VAL."""
        if self.count == 0:
            return np.zeros(3, np.float32), np.zeros(3, np.float32)
        d = self.positions - np.asarray(centre, np.float32)
        r2 = np.maximum(np.sum(d * d, axis=1), 1e-12)
        direction = d / np.sqrt(r2)[:, None]
        cos_emitter = np.clip(-np.sum(direction * self.normals, axis=1), 0, None)
        each = np.pi * self.intensity * (cos_emitter / (np.pi * r2 + self.area))[:, None]
        brightest = int(np.argmax(each @ np.array([0.2126, 0.7152, 0.0722], np.float32)))
        return direction[brightest].astype(np.float32), each[brightest].astype(np.float32)

    def webxr_sh(self, index: int = 0) -> np.ndarray:
        """Object ``index``'s SH in the WebXR / ARCore layout (27 floats, radiance)."""
        return sh.to_webxr(self.sh[index])

    def arkit_sh(self, index: int = 0) -> np.ndarray:
        """Object ``index``'s SH in the ARKit layout (three planes of 9, radiance)."""
        return sh.to_arkit(self.sh[index])
