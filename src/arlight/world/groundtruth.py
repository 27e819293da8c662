"""Ground truth for augmentation (thesis section 7.6): for a frame of a simulated capture and a
virtual-object placement, path-traced L_r (without the object) and L_{r+v} (with it), rendered
with the same rays and seeds, the object mask, the true difference, and the augmented frame as
the device would have captured it, with the remaining Monte Carlo noise.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import ndimage

from arlight.core.cameras import Camera
from arlight.core.colour import luminance
from arlight.world.mobile_device import FrameState, MobileDevice
from arlight.world.renderer import GBuffer, RealityRenderer, Render, RenderSettings
from arlight.world.scene import Material, Scene, VirtualObject

VIRTUAL_MATERIAL = "virtual_default"


@dataclass
class AugmentationTruth:
    """without, with_object: the two renders; mask: (H, W) float32, 1 where a virtual object is the
    primary hit; delta: (H, W, 3) L_{r+v} - L_r and delta_noise its standard error;
    augmented_ldr: (H, W, 3) the device's noise-free 8-bit frame of L_{r+v}."""

    without: Render
    with_object: Render
    mask: np.ndarray
    delta: np.ndarray
    delta_noise: np.ndarray
    augmented_ldr: np.ndarray

    @property
    def object_footprint(self) -> np.ndarray:
        """(H, W) bool: the object's pixels and their 8 neighbours. The mask samples pixel centres,
        while the renders average rays over each pixel's square, so a pixel next to the mask
        may be partly object."""
        return ndimage.binary_dilation(self.mask > 0.5, np.ones((3, 3), bool))

    def surroundings_delta(self, delta: np.ndarray) -> np.ndarray:
        """A difference image (H, W, C) with the object's footprint zeroed: what the object does
        to its surroundings. Blurring the full difference would spread the object's radiance into
        a ring of pixels around it and count that as a change of the surroundings."""
        keep = ~self.object_footprint
        return np.where(keep[..., None] if delta.ndim == 3 else keep, delta, 0.0)

    def changed_region(self, threshold: float = 0.02, blur_px: float = 2.0) -> np.ndarray:
        """Pixels off the object's footprint where the object changes the radiance (shadows, colour
        bleeding): the signed difference's luminance off the object (:meth:`surroundings_delta`),
        smoothed by a Gaussian of ``blur_px`` pixels so that Monte Carlo noise cancels, exceeds
        ``threshold`` of the frame's mean luminance. (H, W) bool."""
        smoothed = ndimage.gaussian_filter(luminance(self.surroundings_delta(self.delta)), blur_px)
        level = threshold * float(luminance(self.without.radiance).mean())
        return (np.abs(smoothed) > level) & ~self.object_footprint

    def report(self) -> dict:
        """Noise figures: relative standard error of L_r, L_{r+v} and of delta in its changed region."""
        region = self.changed_region()
        delta_relative = (float(self.delta_noise[region].mean() / max(np.abs(self.delta[region]).mean(), 1e-12))
                          if region.any() else 0.0)
        return {"relative_noise_without": self.without.relative_noise(),
                "relative_noise_with": self.with_object.relative_noise(),
                "relative_noise_delta": delta_relative, "changed_pixels": int(region.sum()),
                "object_pixels": int((self.mask > 0.5).sum())}


def with_virtual_objects(scene: Scene, objects: list[VirtualObject], albedo=(0.7, 0.7, 0.7)) -> Scene:
    """A copy of ``scene`` whose virtual objects are ``objects`` (adds a default grey material if needed)."""
    materials = dict(scene.materials)
    materials.setdefault(VIRTUAL_MATERIAL, Material(albedo=albedo))
    return scene.model_copy(update={"virtual_objects": objects, "materials": materials})


def object_mask(renderer: RealityRenderer, camera: Camera, world_from_camera: np.ndarray,
                real: GBuffer) -> np.ndarray:
    """1 where a virtual object is the nearest primary hit, else 0: (H, W) float32. ``real``: the
    real scene's G-buffer from the same camera and pose."""
    virtual = renderer.gbuffer(camera, world_from_camera, "virtual")
    nearer = virtual.hit & (~real.hit | (virtual.depth <= real.depth + 1e-4))
    return nearer.astype(np.float32)


def augmentation_truth(scene: Scene, base_dir: Path, camera: Camera, world_from_camera: np.ndarray,
                       settings: RenderSettings, device: MobileDevice, state: FrameState) -> AugmentationTruth:
    """Ground truth of ``scene``'s virtual objects inserted into one frame (see the module docstring)."""
    renderer = RealityRenderer(scene, base_dir)
    without, with_object, delta, delta_noise = renderer.render_difference(camera, world_from_camera, settings)
    mask = object_mask(renderer, camera, world_from_camera, without.gbuffer)
    augmented, _ = device.capture_colour(with_object.radiance, state, noise=False)
    return AugmentationTruth(without, with_object, mask, delta, delta_noise, augmented)
