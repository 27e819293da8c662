"""The client's glass approximation (thesis section 5.4.6, eq. 5.12), an image-space effect:

    L = max(f L_refl, L_D) + (1 - f) T L_refr

for pixels whose front surface is a glass object. The reflected and the refracted ray (Snell,
index ``ior``) each go ``distance`` metres from the surface and are projected back into the
image, where the augmented image without the glass (the camera image there) is sampled
bilinearly. f is Schlick's Fresnel term of a dielectric, L_D the VALs' highlights (the shading
pass's result there), T = exp(-absorption * thickness) with the thickness between the glass's
front and back surfaces along the view ray.
"""

from __future__ import annotations

import cv2
import numpy as np

from arlight.core import device_arrays
from arlight.core.cameras import PinholeCamera
from arlight.core.materials import ObjectMaterial
from arlight.core.shading_model import dielectric_fresnel


def _sample(image: np.ndarray, camera: PinholeCamera, world_from_camera: np.ndarray, points: np.ndarray,
            fallback: np.ndarray) -> np.ndarray:
    """Bilinear samples of ``image`` (H, W, 3) where world ``points`` (N, 3) project; ``fallback``
    (N, 3) where they fall behind the camera or off the image."""
    local = (points - world_from_camera[:3, 3]) @ world_from_camera[:3, :3]
    z = local[:, 2]
    x = camera.fx * local[:, 0] / np.where(z > 1e-6, z, 1.0) + camera.cx
    y = camera.fy * local[:, 1] / np.where(z > 1e-6, z, 1.0) + camera.cy
    inside = (z > 1e-6) & (x >= 0) & (x <= camera.width - 1) & (y >= 0) & (y <= camera.height - 1)
    values = cv2.remap(image.astype(np.float32), x.astype(np.float32).reshape(1, -1),
                       y.astype(np.float32).reshape(1, -1), cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    return np.where(inside[:, None], values.reshape(-1, 3), fallback)


def refract(incident: np.ndarray, normal: np.ndarray, ratio: float) -> np.ndarray:
    """Snell refraction of unit ``incident`` directions (N, 3) at unit ``normal`` (N, 3) facing
    against them, index ratio n1 / n2; total internal reflection gives the mirror direction."""
    cos_i = -np.sum(incident * normal, axis=1, keepdims=True)
    k = 1.0 - ratio * ratio * (1.0 - cos_i * cos_i)
    refracted = ratio * incident + (ratio * cos_i - np.sqrt(np.maximum(k, 0.0))) * normal
    mirrored = incident + 2.0 * cos_i * normal
    return np.where(k >= 0, refracted, mirrored)


def compose_glass(shaded: np.ndarray, background: np.ndarray, mask: np.ndarray, position: np.ndarray,
                  normal: np.ndarray, thickness: np.ndarray, material: ObjectMaterial, camera: PinholeCamera,
                  world_from_camera: np.ndarray, distance: float = 0.3) -> np.ndarray:
    """Apply eq. 5.12 at the ``mask`` pixels (H, W) of the shaded image (H, W, 3): position,
    normal (front surface, facing the camera), thickness (H, W) metres; background: the camera
    image, which stands for what lies behind the glass."""
    source = np.where(mask[..., None], background, shaded)
    x, n = position[mask].astype(np.float64), normal[mask].astype(np.float64)
    view = x - world_from_camera[:3, 3]
    view /= np.linalg.norm(view, axis=1, keepdims=True)
    cos = np.clip(-np.sum(view * n, axis=1, keepdims=True), 0.0, 1.0)
    fresnel = device_arrays.host(dielectric_fresnel(device_arrays.floats(cos[:, 0]), material.ior))[:, None]
    behind = background[mask].astype(np.float64)
    reflected = _sample(source, camera, world_from_camera, x + distance * (view + 2.0 * cos * n), behind)
    refracted = _sample(source, camera, world_from_camera, x + distance * refract(view, n, 1.0 / material.ior),
                        behind)
    transmittance = np.exp(-np.asarray(material.absorption)[None] * thickness[mask][:, None])
    highlights = shaded[mask].astype(np.float64)
    result = shaded.copy()
    result[mask] = np.maximum(fresnel * reflected, highlights) + (1.0 - fresnel) * transmittance * refracted
    return result
