"""A DNFI client (thesis section 5.3, chapter 6): its own camera view of the room with the
virtual objects, lit by the broadcast light model: G-buffer, shadow maps, tiled light culling,
differential shading over the camera image.

The client is handed the room (:class:`~arlight.dnfi.client.room.ClientRoom`: known geometry and
the objects to insert) and a source of camera images
(:class:`~arlight.dnfi.client.room.CameraImages`); it builds neither.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from arlight.core import device_arrays
from arlight.core.backend import mi
from arlight.core.cameras import PinholeCamera, camera_rays, pixel_grid
from arlight.core.materials import ObjectMaterial
from arlight.core.mesh import box_corners
from arlight.core.settings import setting
from arlight.core.timing import StepTimer
from arlight.dnfi.client.camera_animation import approach_poses
from arlight.dnfi.client.culling import Strategy, cull
from arlight.dnfi.client.gbuffer import ClientGBuffer, ClientObject, client_gbuffer, virtual_scene
from arlight.dnfi.client.glass import compose_glass
from arlight.dnfi.client.room import CameraImages, ClientRoom
from arlight.dnfi.client.shading import ShadedFrame, shade
from arlight.dnfi.client.shadow_maps import ShadowMaps
from arlight.dnfi.client.tiles import TileGrid
from arlight.dnfi.light_model import LightModel

CLIENT_STEPS = ("gbuffer", "shadow_maps", "culling", "shading")


@dataclass(frozen=True)
class ClientSettings:
    """How a client renders; each field's help says what it is."""

    culling: Strategy = setting("occupancy", "Light culling per tile: none, hemisphere, npc, occupancy or tll.")
    material: ObjectMaterial = setting(ObjectMaterial(), "The virtual objects' BRDF (its albedo comes from the room).")
    alpha: float = setting(1.0, "The objects' opacity; below 1 they are forward-shaded with the tiled light lists "
                           "and alpha-blended over the real scene (thesis 6.3.4, 6.4.2), their shadows scaled by it.",
                           minimum=0.0, maximum=1.0)
    layers: int = setting(4, "Transparent surfaces deep that the forward pass shades per pixel.")
    tile: int = setting(16, "Pixels per tile side (8 to 32).", minimum=8, maximum=32)
    shadow_resolution: int = setting(128, "Texels per shadow-map side.")
    slices_per_frame: int | None = setting(1, "Shadow-map slices of each kind re-rendered per frame (None: all).")
    prt_resolution: int = setting(16, "Cube-map texels per side of the PRT precomputation.")
    early_out: bool = setting(True, "Read the virtual shadow map first and skip a pair it cannot change; False "
                              "runs the thesis's shader (both maps at every facing pair; the same image).")


@dataclass
class ClientFrame:
    """One rendered frame: the shading result, its G-buffer and the camera image behind it."""

    shaded: ShadedFrame
    gbuffer: ClientGBuffer
    background: np.ndarray


class ClientRenderer:
    """Renders ``room``'s virtual objects into ``camera``'s view over the images of ``images``;
    steps timed into :attr:`timer`.

    Args:
        room: the room's geometry and the objects to insert.
        images: where each frame's camera image comes from.
        camera: the client camera (its size is the frame's).
        settings: culling, materials, tiles and shadow maps.
    """

    def __init__(self, room: ClientRoom, images: CameraImages, camera: PinholeCamera,
                 settings: ClientSettings = ClientSettings()) -> None:
        self.room, self.images, self.camera, self.settings = room, images, camera, settings
        self.objects = [ClientObject.prepare(o.mesh, replace(settings.material, albedo=o.albedo),
                                             settings.prt_resolution)
                        for o in room.objects]
        if not self.objects:
            raise ValueError("the room has no virtual objects to render")
        self.transparent = settings.alpha < 1.0
        self._scene = room.real if self.transparent else room.with_objects
        by_id = {shape.id(): shape for shape in self._scene.shapes()}
        self._virtual_shapes = [] if self.transparent else [by_id[o.name] for o in room.objects]
        self._objects_scene = virtual_scene(self.objects)
        self._object_shapes = list(self._objects_scene.shapes())  # in object order
        _, self._directions, _ = camera_rays(camera, np.eye(4), pixel_grid(camera.width, camera.height))
        self._device_directions = device_arrays.vectors(self._directions)
        bounds = box_corners(room.bounds[0], room.bounds[1])
        self.maps = ShadowMaps(room.real, self._objects_scene,
                               np.stack([o.box_corners() for o in self.objects]), bounds, settings.shadow_resolution)
        self.timer = StepTimer()

    def coverage(self, world_from_camera: np.ndarray, size: tuple[int, int] = (96, 54)) -> float:
        """Share of the screen the virtual objects cover from a pose (ray cast at a small size,
        real occluders ignored)."""
        small = self.camera.scaled(*size)
        origins, directions, valid = camera_rays(small, world_from_camera, pixel_grid(small.width, small.height))
        rays = mi.Ray3f(device_arrays.points(origins), device_arrays.vectors(directions))
        return float((np.asarray(self._objects_scene.ray_test(rays)) & valid).mean())

    def approach(self, count: int) -> np.ndarray:
        """The figure-6.9 animation: ``count`` poses (count, 4, 4) from the scene's viewpoint
        towards the objects' centre, from 11 % of the screen to all of it."""
        target = np.mean([o.box_corners().mean(axis=0) for o in self.objects], axis=0)
        return approach_poses(self.room.viewpoint, target, self.coverage, count)

    def background(self, world_from_camera: np.ndarray) -> np.ndarray:
        """The camera's image of the room without the objects: (H, W, 3) float32."""
        return self.images.image(self.camera, world_from_camera)

    def prepare(self, model: LightModel, world_from_camera: np.ndarray) -> tuple[ClientGBuffer, np.ndarray]:
        """The frame's G-buffer and camera image; shadow maps follow the model's VALs."""
        if len(model.sh) < len(self.objects):
            raise ValueError(f"the light model has SH for {len(model.sh)} objects, the room has {len(self.objects)}")
        background = self.background(world_from_camera)
        with self.timer.step("gbuffer"):
            gbuffer = client_gbuffer(world_from_camera, self._device_directions, (self.camera.height, self.camera.width),
                                     self._scene, self._virtual_shapes, self.objects, model.sh)
        with self.timer.step("shadow_maps"):
            self.maps.update(model.positions, self.settings.slices_per_frame)
        return gbuffer, background

    def light(self, gbuffer: ClientGBuffer, background: np.ndarray, model: LightModel, world_from_camera: np.ndarray,
              culling: Strategy | None = None, early_out: bool | None = None) -> ShadedFrame:
        """Cull and shade a prepared frame (``culling`` and ``early_out`` override the settings')."""
        with self.timer.step("culling"):
            strategy = culling or self.settings.culling
            grid = TileGrid.from_depth(gbuffer.depth, self.settings.tile, gbuffer.virtual)
            occupancy = self.maps.occupancy() if strategy == "occupancy" else None
            lists = cull(strategy, grid, self.camera, world_from_camera, model.positions.astype(np.float64),
                         model.normals.astype(np.float64), self.maps.frusta, occupancy=occupancy)
        materials, eye = [o.material for o in self.objects], world_from_camera[:3, 3]
        with self.timer.step("shading"):
            early_out = self.settings.early_out if early_out is None else early_out
            opaque = shade(gbuffer, background, model, self.maps, grid, lists, materials, eye, self.settings.alpha,
                           early_out)
        glass = [k for k, m in enumerate(materials) if m.kind == "glass"]
        if glass and not self.transparent:
            with self.timer.step("glass"):
                opaque.radiance = self._glass(opaque.radiance, background, gbuffer, model, world_from_camera, glass)
        if not self.transparent:
            return opaque
        with self.timer.step("transparent"):
            return self._blend_transparent(opaque, gbuffer, model, world_from_camera, materials, early_out)

    def _behind(self, depth: np.ndarray) -> np.ndarray:
        """Distance along each pixel's ray just past the surface at camera depth ``depth`` (H, W),
        where the next ray cast starts (far away where there is no surface): (H W,)."""
        distance = depth.ravel() / self._directions[:, 2]
        return np.where(np.isfinite(distance), distance + 1e-4, 1e9)

    def _glass(self, shaded: np.ndarray, background: np.ndarray, gbuffer: ClientGBuffer, model: LightModel,
               world_from_camera: np.ndarray, glass: list[int]) -> np.ndarray:
        """Eq. 5.12 on the pixels of glass objects; their thickness from a second ray cast that
        starts just behind the front surface."""
        back = client_gbuffer(world_from_camera, self._device_directions, gbuffer.depth.shape, self._objects_scene,
                              self._object_shapes, self.objects, model.sh, self._behind(gbuffer.depth))
        thickness = np.where(np.isfinite(back.depth), back.depth - gbuffer.depth, 0.0) / self._directions[:, 2].reshape(
            gbuffer.depth.shape)
        for k in glass:
            mask = gbuffer.object == k
            shaded = compose_glass(shaded, background, mask, gbuffer.position, gbuffer.normal, thickness,
                                   self.objects[k].material, self.camera, world_from_camera)
        return shaded

    def _blend_transparent(self, opaque: ShadedFrame, gbuffer: ClientGBuffer, model: LightModel,
                           world_from_camera: np.ndarray, materials: list[ObjectMaterial],
                           early_out: bool) -> ShadedFrame:
        """Forward-shade the transparent objects' layers (front to back by repeated ray casting)
        with the tiled light lists, and alpha-blend them back to front over ``opaque``."""
        shape = gbuffer.depth.shape
        layers, start = [], np.zeros(gbuffer.depth.size)
        for _ in range(self.settings.layers):
            layer = client_gbuffer(world_from_camera, self._device_directions, shape, self._objects_scene,
                                   self._object_shapes, self.objects, model.sh, start)
            layer.depth = np.where(layer.depth < gbuffer.depth, layer.depth, np.inf).astype(np.float32)
            if not np.isfinite(layer.depth).any():
                break
            layers.append(layer)
            start = self._behind(layer.depth)
        if not layers:
            return opaque
        nearest = np.minimum(gbuffer.depth, layers[0].depth)
        grid = TileGrid.from_depth(nearest, self.settings.tile)
        lists = cull("tll", grid, self.camera, world_from_camera, model.positions.astype(np.float64),
                     model.normals.astype(np.float64), self.maps.frusta, depth_bounds=False)
        radiance = opaque.radiance.copy()
        alpha = self.settings.alpha
        evaluated, tests = opaque.evaluated, opaque.visibility_tests
        for layer in reversed(layers):
            shaded = shade(layer, np.zeros_like(radiance), model, self.maps, grid, lists, materials,
                           world_from_camera[:3, 3], early_out=early_out)
            covered = np.isfinite(layer.depth)[..., None]
            radiance = np.where(covered, alpha * shaded.radiance + (1.0 - alpha) * radiance, radiance)
            evaluated, tests = evaluated + shaded.evaluated, tests + shaded.visibility_tests
        return ShadedFrame(radiance.astype(np.float32), evaluated, tests)

    def render(self, model: LightModel, world_from_camera: np.ndarray, culling: Strategy | None = None) -> ClientFrame:
        """Render one frame with ``model``."""
        gbuffer, background = self.prepare(model, world_from_camera)
        return ClientFrame(self.light(gbuffer, background, model, world_from_camera, culling), gbuffer, background)
