"""What a DNFI client is handed about the room (thesis section 5.3): its known geometry, the
virtual objects to insert, and where the camera image of each frame comes from.

The client never builds the world it renders into. A real deployment hands it the room's
reconstructed mesh and the device camera's frames; the benchmarks and tests hand it the
synthetic world's geometry and path-traced views (:mod:`arlight.eval.simulated_client`). Both go
through these two types.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from arlight.core.cameras import PinholeCamera
from arlight.core.mesh import TriangleMesh


@dataclass(frozen=True)
class PlacedObject:
    """A virtual object as the client inserts it.

    Attributes:
        name: the object's name; in :attr:`ClientRoom.with_objects` its shape's id.
        mesh: the placed mesh, world coordinates (metres) with vertex normals.
        albedo: (3,) linear RGB diffuse albedo in [0, 1].
    """

    name: str
    mesh: TriangleMesh
    albedo: tuple[float, float, float]


@dataclass
class ClientRoom:
    """The room's known geometry as Mitsuba scenes for ray casting, and the objects to insert.

    Attributes:
        real: ``mi.Scene`` of the real (reconstructed) geometry: the G-buffer's real surfaces and
            the real shadow receivers and occluders.
        with_objects: ``mi.Scene`` of the same geometry plus every object of :attr:`objects`, each
            a shape whose ``id()`` is the object's name (the opaque G-buffer's single ray cast).
        objects: the virtual objects, in the light model's SH order.
        bounds: (2, 3) float64, the room's axis-aligned box (min, max), metres: the extent the
            shadow maps' real-occluder frusta cover.
        viewpoint: (3,) float64, metres: where a default camera path starts (the scene's view).
    """

    real: object
    with_objects: object
    objects: list[PlacedObject]
    bounds: np.ndarray
    viewpoint: np.ndarray


class CameraImages(Protocol):
    """The camera image of a client frame: the device camera's frame, or a simulated view."""

    def image(self, camera: PinholeCamera, world_from_camera: np.ndarray) -> np.ndarray:
        """The image the camera saw from ``world_from_camera`` (4, 4): (H, W, 3) float32, linear
        radiance in the light model's units, ``camera``'s size."""
        ...
