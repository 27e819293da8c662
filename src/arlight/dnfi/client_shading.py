"""Tiled differential shading on the client (thesis eq. 5.4, 5.5 and 5.11), one Dr.Jit kernel.

Every pixel walks its tile's compacted light list. For light j inside its depth range, with
L_VAL,j = f * pi I_j cos(theta_i) cos(theta_j) / (pi r^2 + A_j) (eq. 5.5; f = rho / pi for
Lambertian surfaces, the object's BRDF at the VAL's centre for virtual ones):

    virtual pixels:  L = L_I + sum_j V_j V-hat_j L_VAL,j
    real pixels:     L = L_b - sum_j V_j (1 - V-hat_j) L_VAL,j

V and V-hat come from the real and the virtual shadow map of the light (one lookup each, depth
bias relative to the depth). A (pixel, light) pair facing each other counts as a visibility
test (thesis figure 6.10b).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from arlight.core import device_arrays
from arlight.core.backend import mitsuba
from arlight.core.materials import ObjectMaterial
from arlight.dnfi.client_gbuffer import ClientGBuffer
from arlight.dnfi.light_culling import LightLists, TileGrid
from arlight.dnfi.light_model import LightModel
from arlight.dnfi.shadow_maps import ShadowMaps


@dataclass
class ShadedFrame:
    """radiance: (H, W, 3) the augmented image (linear); evaluated: (pixel, light) pairs the
    lists made the pixels look at; visibility_tests: pairs facing each other (shadow lookups)."""

    radiance: np.ndarray
    evaluated: int
    visibility_tests: int


KINDS = {"lambert": 0, "phong": 1, "metal": 2, "glass": 3}


def material_table(materials: list[ObjectMaterial]) -> np.ndarray:
    """Per object: kind, diffuse albedo (3), specular, exponent, eta (3), k (3): (K, 12) float32
    (glass: its VAL highlights only, a specular lobe of weight 1 and no diffuse layer)."""
    table = np.zeros((max(len(materials), 1), 12), np.float32)
    for k, m in enumerate(materials):
        specular = 1.0 if m.kind == "glass" else m.specular
        table[k] = (KINDS[m.kind], *m.albedo, specular, m.exponent, *m.eta, *m.k)
    return table


def shade(gbuffer: ClientGBuffer, background: np.ndarray, model: LightModel, maps: ShadowMaps, grid: TileGrid,
          lists: LightLists, materials: list[ObjectMaterial] | None = None, eye: np.ndarray | None = None,
          shadow_strength: float = 1.0) -> ShadedFrame:
    """Shade every pixel of ``gbuffer`` over the camera image ``background`` (H, W, 3). Virtual
    pixels use their object's material (section 5.4.6: Lambert, normalised Blinn-Phong with its
    diffuse layer, or metal with the rescaled Schlick Fresnel and no diffuse layer), each VAL
    taken at its centre; ``eye`` (3,) is the camera position. Without materials all is Lambert.
    shadow_strength: the virtual objects' opacity, scaling the light they take from real pixels."""
    mi = mitsuba()
    import drjit as dr

    h, w = gbuffer.depth.shape
    base = np.where(gbuffer.virtual.ravel()[:, None], gbuffer.indirect.reshape(-1, 3), background.reshape(-1, 3))
    if model.count == 0 or lists.entries == 0:
        return ShadedFrame(base.reshape(h, w, 3).astype(np.float32), 0, 0)
    tile = grid.tile_of_pixels(h, w).ravel()
    start, end = lists.offsets[tile], lists.offsets[tile + 1]
    # only pixels with a surface and a non-empty list run the kernel (culling's whole gain)
    lit = np.flatnonzero(np.isfinite(gbuffer.depth).ravel() & (end > start))
    if len(lit) == 0:
        return ShadedFrame(base.reshape(h, w, 3).astype(np.float32), 0, 0)

    def at_lit(image: np.ndarray) -> np.ndarray:
        """The lit pixels' rows of an (H, W, ...) image (np.take: fancy indexing is 7x slower)."""
        return np.take(image.reshape(h * w, -1), lit, axis=0)

    every = len(lit) == h * w
    lit_lanes = None if every else device_arrays.uints(lit)

    def surface(name: str):
        """A G-buffer surface attribute at the lit pixels, on the device."""
        value = gbuffer.surfaces[name]
        return value if every else mi.Vector3f(*[dr.gather(mi.Float, component, lit_lanes) for component in value])

    start, end = start[lit], end[lit]
    x, n, rho = mi.Point3f(surface("position")), surface("normal"), surface("reflectance")
    z = device_arrays.floats(at_lit(gbuffer.depth).ravel())
    virtual = device_arrays.floats(at_lit(gbuffer.virtual).ravel().astype(np.float32)) > 0.5
    light_index = device_arrays.uints(lists.lights)
    z_start, z_end = device_arrays.floats(lists.z_start), device_arrays.floats(lists.z_end)
    positions = device_arrays.floats(model.positions.ravel())
    normals = device_arrays.floats(model.normals.ravel())
    intensity = device_arrays.floats(model.intensity.ravel())
    area = device_arrays.floats(model.area)
    table = device_arrays.floats(maps.frusta_table().ravel())
    real_maps, virtual_maps = maps.device_maps()
    resolution, bias = maps.resolution, float(maps.bias)
    materials_data = device_arrays.floats(material_table(materials or []).ravel())
    object_index = device_arrays.uints(np.maximum(at_lit(gbuffer.object).ravel(), 0))
    camera = [float(v) for v in (np.zeros(3) if eye is None else eye)]
    m = [dr.gather(mi.Float, materials_data, object_index * 12 + c) for c in range(12)]
    kind = dr.select(virtual, m[0], 0.0) if materials else mi.Float(0.0)
    specular, exponent = m[4], m[5]
    eta, extinction = mi.Vector3f(m[6], m[7], m[8]), mi.Vector3f(m[9], m[10], m[11])
    wo = dr.normalize(mi.Vector3f(camera[0] - x.x, camera[1] - x.y, camera[2] - x.z))

    def reflectance(wi):
        """pi f(wi, wo): Lambert's rho, plus the Blinn-Phong lobe, or the metal's F D, or glass's lobe."""
        h = dr.normalize(wi + wo)
        lobe = (exponent + 8.0) / 8.0 * dr.power(dr.maximum(dr.dot(n, h), 0.0), exponent)
        c = dr.clip(dr.dot(wi, h), 0.0, 1.0)
        fresnel = ((eta - 1.0) ** 2 + 4.0 * eta * (1.0 - c) ** 5 + extinction**2) / ((eta + 1.0) ** 2 + extinction**2)
        return dr.select(kind > 2.5, specular * lobe, dr.select(kind > 1.5, fresnel * lobe,
                                                               dr.select(kind > 0.5, rho + specular * lobe, rho)))

    def vec(array, j):
        return mi.Vector3f(*[dr.gather(mi.Float, array, j * 3 + c) for c in range(3)])

    def cond(i, stop, total, tests):
        return i < stop

    def body(i, stop, total, tests):
        j = dr.gather(mi.UInt32, light_index, i)
        in_range = (z >= dr.gather(mi.Float, z_start, i)) & (z <= dr.gather(mi.Float, z_end, i))
        d = vec(positions, j) - x
        r2 = dr.squared_norm(d)
        wi = d * dr.rsqrt(dr.maximum(r2, 1e-12))
        cos_i, cos_j = dr.dot(n, wi), -dr.dot(vec(normals, j), wi)
        facing = in_range & (cos_i > 0) & (cos_j > 0)
        radiance = reflectance(wi) * vec(intensity, j) * (cos_i * cos_j / (dr.pi * r2 + dr.gather(mi.Float, area, j)))
        row = [dr.gather(mi.Float, table, j * 16 + k) for k in range(16)]
        lx = row[0] * x.x + row[1] * x.y + row[2] * x.z + row[3]
        ly = row[4] * x.x + row[5] * x.y + row[6] * x.z + row[7]
        lz = row[8] * x.x + row[9] * x.y + row[10] * x.z + row[11]
        u = lx / (dr.maximum(lz, 1e-9) * row[12])
        v = ly / (dr.maximum(lz, 1e-9) * row[12])
        inside = (lz > 1e-9) & (dr.abs(u) <= 1.0) & (dr.abs(v) <= 1.0) & (row[15] < 0.5)
        column = dr.clip(mi.UInt32(dr.floor((u + 1.0) * 0.5 * resolution)), 0, resolution - 1)
        line = dr.clip(mi.UInt32(dr.floor((v + 1.0) * 0.5 * resolution)), 0, resolution - 1)
        texel = (j * resolution + line) * resolution + column
        lookup = facing & inside
        lit_real = ~lookup | (lz <= dr.gather(mi.Float, real_maps, texel, lookup) * (1.0 + bias))
        lit_virtual = ~lookup | (lz <= dr.gather(mi.Float, virtual_maps, texel, lookup) * (1.0 + bias))
        real_visible, virtual_visible = mi.Float(lit_real), mi.Float(lit_virtual)
        factor = dr.select(virtual, real_visible * virtual_visible,
                           -shadow_strength * real_visible * (1.0 - virtual_visible))
        total = total + dr.select(facing, radiance * factor, 0.0)
        return i + 1, stop, total, tests + mi.UInt32(facing)

    lanes = len(lit)
    state = (device_arrays.uints(start), device_arrays.uints(end), dr.zeros(mi.Vector3f, lanes), dr.zeros(mi.UInt32, lanes))
    _, _, total, tests = dr.while_loop(state, cond, body, labels=("i", "stop", "total", "tests"),
                                       label="tiled differential shading")
    radiance = base.astype(np.float32)
    if every:
        radiance += device_arrays.host(total, np.float32)
    else:
        radiance[lit] += device_arrays.host(total, np.float32)
    return ShadedFrame(radiance.reshape(h, w, 3), int((end - start).sum()), int(np.asarray(tests, np.int64).sum()))
