"""The synthetic world as a DNFI client's room: the scene's geometry and virtual objects
(:class:`~arlight.dnfi.client.room.ClientRoom`) and its path-traced views as the camera's
images (:class:`SimulatedCamera`)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from arlight.core.cameras import PinholeCamera
from arlight.dnfi.client.room import ClientRoom, PlacedObject
from arlight.world.renderer import RealityRenderer, RenderSettings
from arlight.world.scene import Scene


def client_room(world: RealityRenderer) -> ClientRoom:
    """The room of ``world``'s scene as its clients know it: the real geometry, the same with the
    virtual objects, and the objects as placed (the world's own meshes, so that PRT interpolates
    over the vertices it ray casts)."""
    scene = world.scene
    meshes = world.builder.virtual_meshes()
    objects = [PlacedObject(o.name, meshes[o.name], tuple(scene.materials[o.material].albedo))
               for o in scene.virtual_objects]
    return ClientRoom(world.mitsuba_scene("real"), world.mitsuba_scene("real+virtual"), objects,
                      np.array([scene.room_min, scene.room_max], np.float64),
                      np.asarray(scene.view.position, np.float64))


@dataclass
class SimulatedCamera:
    """Camera images path traced from the world without its virtual objects (cached on disk).

    Attributes:
        world: the world's renderer.
        spp: samples per pixel of each image.
    """

    world: RealityRenderer
    spp: int = 8

    def image(self, camera: PinholeCamera, world_from_camera: np.ndarray) -> np.ndarray:
        """(H, W, 3) float32 linear radiance of the room without the objects."""
        return self.world.render(camera, world_from_camera, RenderSettings(spp=self.spp), "real").radiance


def simulated_client(scene: Scene, base_dir: Path, spp: int = 8) -> tuple[ClientRoom, SimulatedCamera]:
    """``scene``'s room and its simulated camera, sharing one renderer."""
    world = RealityRenderer(scene, base_dir)
    return client_room(world), SimulatedCamera(world, spp)
