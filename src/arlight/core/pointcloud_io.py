"""PLY point clouds with normals, float radiance and confidence (binary little-endian, via plyfile).

Vertex properties: ``x y z`` (float32, metres), ``nx ny nz`` (float32, unit), ``radiance_r
radiance_g radiance_b`` (float32, linear), ``confidence`` (float32), ``clipped`` (uint8, 1 where
the radiance is only a lower bound: the camera saturated it). Optional ``red green blue`` (uint8,
an sRGB preview) help viewers such as MeshLab or CloudCompare.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from plyfile import PlyData, PlyElement

from arlight.core.colour import linear_to_srgb, luminance


class PointCloudError(ValueError):
    """A point-cloud file is missing or malformed; the message names the file."""


@dataclass(frozen=True)
class PointCloud:
    """positions, normals, radiance: (N, 3) float32; confidence: (N,) float32; clipped: (N,)
    bool, True where the radiance is only a lower bound (every observation kept was saturated;
    None: none is)."""

    positions: np.ndarray
    normals: np.ndarray
    radiance: np.ndarray
    confidence: np.ndarray
    clipped: np.ndarray | None = None

    def __post_init__(self) -> None:
        clipped = np.zeros(len(self.positions), bool) if self.clipped is None else np.asarray(self.clipped, bool)
        if clipped.shape != (len(self.positions),):
            raise ValueError(f"clipped has shape {clipped.shape}, expected ({len(self.positions)},)")
        object.__setattr__(self, "clipped", clipped)

    def __len__(self) -> int:
        return len(self.positions)

    def digest(self):
        """A sha256 (hashlib) of the positions, normals, radiance and clipped marks, to key what
        is derived from this cloud and kept on disk; update it with what else the key depends on."""
        digest = hashlib.sha256()
        for column in (self.positions, self.normals, self.radiance, self.clipped):
            digest.update(np.ascontiguousarray(column).tobytes())
        return digest

    def clipped_share(self) -> float:
        """The fraction of the cloud's summed radiance (luminance) that is only a lower bound:
        how much of the captured light the camera saturated (0 for an empty or dark cloud)."""
        power = luminance(np.maximum(self.radiance, 0.0))
        total = float(power.sum())
        return float(power[self.clipped].sum()) / total if total > 0 else 0.0

    def clipping_note(self, least_share: float = 0.01) -> str | None:
        """What the saturated samples do to rendering, for users; None where they carry less than
        ``least_share`` of the captured light."""
        share = self.clipped_share()
        if share < least_share:
            return None
        return (f"{int(self.clipped.sum())} points, {share:.0%} of the captured light, were saturated in every "
                "observation: their radiance is only a lower bound, so the lights among them are too dark, and the "
                "surfaces they light get too high a reflectance")


def write_ply(path: str | Path, cloud: PointCloud, preview_colours: bool = True) -> Path:
    """Write ``cloud`` as a binary PLY; creates parent folders; returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    n = len(cloud)
    fields = [("x", "f4"), ("y", "f4"), ("z", "f4"), ("nx", "f4"), ("ny", "f4"), ("nz", "f4"),
              ("radiance_r", "f4"), ("radiance_g", "f4"), ("radiance_b", "f4"), ("confidence", "f4"), ("clipped", "u1")]
    if preview_colours:
        fields += [("red", "u1"), ("green", "u1"), ("blue", "u1")]
    vertex = np.empty(n, dtype=fields)
    for axis, name in enumerate("xyz"):
        vertex[name] = cloud.positions[:, axis]
        vertex["n" + name] = cloud.normals[:, axis]
    for channel, name in enumerate(("radiance_r", "radiance_g", "radiance_b")):
        vertex[name] = cloud.radiance[:, channel]
    vertex["confidence"] = cloud.confidence
    vertex["clipped"] = cloud.clipped
    if preview_colours:
        srgb = np.round(np.clip(linear_to_srgb(np.clip(cloud.radiance, 0, 1)), 0, 1) * 255).astype(np.uint8)
        for channel, name in enumerate(("red", "green", "blue")):
            vertex[name] = srgb[:, channel]
    PlyData([PlyElement.describe(vertex, "vertex")], byte_order="<").write(str(path))
    return path


def read_ply(path: str | Path) -> PointCloud:
    """Read a PLY point cloud written by :func:`write_ply` (or any PLY with ``x y z``).

    Missing normals read as zeros, missing radiance as the 8-bit colours (decoded to [0, 1]
    sRGB values) or zeros, missing confidence as ones. Raises :class:`PointCloudError`.
    """
    path = Path(path)
    if not path.is_file():
        raise PointCloudError(f"{path}: no such point-cloud file")
    try:
        vertex = PlyData.read(str(path))["vertex"].data
    except Exception as error:
        raise PointCloudError(f"{path}: not a readable PLY point cloud ({type(error).__name__}: {error})") from error
    names = set(vertex.dtype.names or ())
    if not {"x", "y", "z"} <= names:
        raise PointCloudError(f"{path}: vertex element lacks x, y, z")

    def columns(keys: tuple[str, ...]) -> np.ndarray | None:
        if set(keys) <= names:
            return np.stack([np.asarray(vertex[k], np.float32) for k in keys], axis=1)
        return None

    n = len(vertex)
    positions = columns(("x", "y", "z"))
    normals = columns(("nx", "ny", "nz"))
    radiance = columns(("radiance_r", "radiance_g", "radiance_b"))
    if radiance is None:
        colours = columns(("red", "green", "blue"))
        radiance = colours / 255.0 if colours is not None else np.zeros((n, 3), np.float32)
    confidence = np.asarray(vertex["confidence"], np.float32) if "confidence" in names else np.ones(n, np.float32)
    clipped = np.asarray(vertex["clipped"]) > 0 if "clipped" in names else None
    return PointCloud(positions, normals if normals is not None else np.zeros((n, 3), np.float32),
                      radiance.astype(np.float32), confidence, clipped)
