"""Tiled differential shading on the client (thesis eq. 5.4, 5.5 and 5.11), in Dr.Jit kernels.

Every pixel walks its tile's compacted light list. For light j inside its depth range, with
L_VAL,j = f * pi I_j cos(theta_i) cos(theta_j) / (pi r^2 + A_j) (eq. 5.5; f = rho / pi for
Lambertian surfaces, the object's BRDF at the VAL's centre for virtual ones):

    virtual pixels:  L = L_I + sum_j V_j V-hat_j L_VAL,j
    real pixels:     L = L_b - sum_j V_j (1 - V-hat_j) L_VAL,j

V and V-hat come from the real and the virtual shadow map of the light (one lookup each, depth
bias relative to the depth). A real pixel's term is zero unless V-hat_j = 0, so each pair first
reads the virtual map (a cheap projection), and the rest of the pair's work runs only in packets
of lanes where some virtual object shadows the pixel. Each shadow-map lookup counts as a
visibility test (thesis figure 6.10b).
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
    lists made the pixels look at; visibility_tests: shadow-map lookups made."""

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


@dataclass
class _LightConstants:
    """What the shading kernel reads of the light model, the lists and the shadow maps.

    Each light's constants are opaque device scalars, read once per packet of lanes (the kernel
    is unrolled over the lights); a tile's list is a bit mask (tiles, words) of 32 lights a
    word, and the tiled light lists' depth ranges are dense (tiles, M) tables."""

    count: int
    projection: list  # per light: 12 scalars (see shadow_maps.projection_table)
    position: list  # per light: 3 scalars
    normal: list
    intensity: list
    area: list  # per light: 1 scalar
    masks: object  # (tiles, words) uint32, flat
    words: int
    z_start: object | None  # (tiles, M) float32, flat; None without depth ranges
    z_end: object | None
    real_maps: object
    virtual_maps: object
    resolution: int
    bias: float

    @classmethod
    def upload(cls, model: LightModel, maps: ShadowMaps, lists: LightLists) -> "_LightConstants":
        mi = mitsuba()
        import drjit as dr

        def scalars(values: np.ndarray) -> list:
            return [[dr.opaque(mi.Float, float(v)) for v in row] for row in np.asarray(values, np.float32)]

        count, tiles = model.count, len(lists.offsets) - 1
        words = -(-count // 32)
        tile_of_entry = np.repeat(np.arange(tiles), np.diff(lists.offsets))
        listed = np.zeros((tiles, words * 32), np.uint32)
        listed[tile_of_entry, lists.lights] = 1
        masks = (listed.reshape(tiles, words, 32) << np.arange(32, dtype=np.uint32)).sum(axis=2, dtype=np.uint32)
        ranged = bool(np.any(lists.z_start > 0) or np.any(np.isfinite(lists.z_end)))
        z_start = z_end = None
        if ranged:
            dense_start = np.full((tiles, count), np.inf, np.float32)
            dense_end = np.full((tiles, count), -np.inf, np.float32)
            dense_start[tile_of_entry, lists.lights] = lists.z_start
            dense_end[tile_of_entry, lists.lights] = lists.z_end
            z_start, z_end = device_arrays.floats(dense_start.ravel()), device_arrays.floats(dense_end.ravel())
        real_maps, virtual_maps = maps.device_maps()
        return cls(count, scalars(maps.projection_table()), scalars(model.positions), scalars(model.normals),
                   scalars(model.intensity), scalars(np.asarray(model.area)[:, None]),
                   device_arrays.uints(masks.ravel()), words, z_start, z_end, real_maps, virtual_maps,
                   maps.resolution, float(maps.bias))


def shade(gbuffer: ClientGBuffer, background: np.ndarray, model: LightModel, maps: ShadowMaps, grid: TileGrid,
          lists: LightLists, materials: list[ObjectMaterial] | None = None, eye: np.ndarray | None = None,
          shadow_strength: float = 1.0) -> ShadedFrame:
    """Shade every pixel of ``gbuffer`` over the camera image ``background`` (H, W, 3). Virtual
    pixels use their object's material (section 5.4.6: Lambert, normalised Blinn-Phong with its
    diffuse layer, or metal with the rescaled Schlick Fresnel and no diffuse layer), each VAL
    taken at its centre; ``eye`` (3,) is the camera position. Without materials all is Lambert.
    shadow_strength: the virtual objects' opacity, scaling the light they take from real pixels.

    Only pixels with a surface and a non-empty list run a kernel (culling's whole gain): one for
    the virtual pixels, one for the real ones."""
    h, w = gbuffer.depth.shape
    virtual = gbuffer.virtual.ravel()
    base = np.where(virtual[:, None], gbuffer.indirect.reshape(-1, 3), background.reshape(-1, 3))
    if model.count == 0 or lists.entries == 0:
        return ShadedFrame(base.reshape(h, w, 3).astype(np.float32), 0, 0)
    tile = grid.tile_of_pixels(h, w).ravel()
    listed = np.diff(lists.offsets)[tile]
    lit = np.isfinite(gbuffer.depth).ravel() & (listed > 0)
    lights = _LightConstants.upload(model, maps, lists)
    radiance = device_arrays.vectors(base)
    tests = 0
    for on_object in (True, False):
        pixels = np.flatnonzero(lit & (virtual == on_object))
        if len(pixels):
            tests += _shade_pixels(radiance, gbuffer, pixels, tile[pixels], lights, on_object, materials or [], eye,
                                   shadow_strength)
    return ShadedFrame(device_arrays.host(radiance, np.float32).reshape(h, w, 3), int(listed[lit].sum()), tests)


def _shade_pixels(radiance, gbuffer: ClientGBuffer, pixels: np.ndarray, tiles: np.ndarray, lights: _LightConstants,
                  on_object: bool, materials: list[ObjectMaterial], eye: np.ndarray | None,
                  shadow_strength: float) -> int:
    """Add the VALs' differential light at ``pixels`` (N,) (row-major indices; all virtual or
    all real as ``on_object`` says) in ``tiles`` (N,) to the image ``radiance`` (a device
    3-vector, one lane per pixel); returns the shadow-map lookups made.

    One kernel, unrolled over the lights. A packet of lanes whose tiles do not list a light
    skips it. A pair first projects the pixel into the light's frustum and reads its virtual
    shadow map (the cheap part); a real pixel goes on only where a virtual object shadows it."""
    mi = mitsuba()
    import drjit as dr

    h, w = gbuffer.depth.shape
    lanes = device_arrays.uints(pixels)
    tile = device_arrays.uints(tiles)
    x, n, rho = [mi.Vector3f(*[dr.gather(mi.Float, component, lanes) for component in gbuffer.surfaces[name]])
                 for name in ("position", "normal", "reflectance")]
    z = device_arrays.floats(np.take(gbuffer.depth.ravel(), pixels))
    reflectance = _material_reflectance(gbuffer, pixels, x, n, rho, materials, eye) if on_object else (
        lambda wi: rho)
    masks = [dr.gather(mi.UInt32, lights.masks, tile * lights.words + k) for k in range(lights.words)]
    bias, resolution = 1.0 + lights.bias, lights.resolution

    def light_j(j: int, total, tests):
        row, position, normal = lights.projection[j], lights.position[j], lights.normal[j]
        in_range = mi.Bool(True)
        if lights.z_start is not None:
            in_range = ((z >= dr.gather(mi.Float, lights.z_start, tile * lights.count + j))
                        & (z <= dr.gather(mi.Float, lights.z_end, tile * lights.count + j)))
        lx, ly, lz = [row[4 * r] * x.x + row[4 * r + 1] * x.y + row[4 * r + 2] * x.z + row[4 * r + 3]
                      for r in range(3)]
        inside = in_range & (lz > 1e-9) & (dr.abs(lx) <= lz) & (dr.abs(ly) <= lz)
        safe = dr.maximum(lz, 1e-9)
        column = dr.clip(mi.UInt32(dr.floor((lx / safe + 1.0) * 0.5 * resolution)), 0, resolution - 1)
        line = dr.clip(mi.UInt32(dr.floor((ly / safe + 1.0) * 0.5 * resolution)), 0, resolution - 1)
        texel = (j * resolution + line) * resolution + column
        shadowed = inside & (lz > dr.gather(mi.Float, lights.virtual_maps, texel, inside) * bias)

        def contribution(total, tests):
            d = mi.Vector3f(*position) - x
            r2 = dr.squared_norm(d)
            wi = d * dr.rsqrt(dr.maximum(r2, 1e-12))
            cos_i, cos_j = dr.dot(n, wi), -dr.dot(mi.Vector3f(*normal), wi)
            facing = in_range & (cos_i > 0) & (cos_j > 0)
            light = reflectance(wi) * mi.Vector3f(*lights.intensity[j]) * (
                cos_i * cos_j / (dr.pi * r2 + lights.area[j][0]))
            lookup = facing & inside
            lit_real = ~lookup | (lz <= dr.gather(mi.Float, lights.real_maps, texel, lookup) * bias)
            factor = dr.select(lit_real & ~shadowed, 1.0, 0.0) if on_object else dr.select(
                lit_real, -shadow_strength, 0.0)
            return total + dr.select(facing, light * factor, 0.0), tests + mi.UInt32(lookup)

        tests = tests + mi.UInt32(inside)
        if on_object:
            return contribution(total, tests)
        return dr.if_stmt((total, tests), shadowed, contribution, lambda total, tests: (total, tests))

    total, tests = dr.zeros(mi.Vector3f, len(pixels)), dr.zeros(mi.UInt32, len(pixels))
    for j in range(lights.count):
        listed = (masks[j // 32] & mi.UInt32(1 << (j % 32))) != 0
        total, tests = dr.if_stmt((total, tests), listed, lambda total, tests, j=j: light_j(j, total, tests),
                                  lambda total, tests: (total, tests))
    dr.scatter_add(radiance, total, lanes)
    return int(dr.sum(mi.UInt64(tests))[0])


def _material_reflectance(gbuffer: ClientGBuffer, pixels: np.ndarray, x, n, rho, materials: list[ObjectMaterial],
                          eye: np.ndarray | None):
    """pi f(wi, wo) at virtual ``pixels`` as a function of wi: Lambert's rho, plus the
    Blinn-Phong lobe, or the metal's F D, or glass's lobe, by each pixel's object material
    (Lambert for all without materials)."""
    mi = mitsuba()
    import drjit as dr

    if not materials:
        return lambda wi: rho
    table = device_arrays.floats(material_table(materials).ravel())
    object_index = device_arrays.uints(np.maximum(np.take(gbuffer.object.ravel(), pixels), 0))
    m = [dr.gather(mi.Float, table, object_index * 12 + c) for c in range(12)]
    kind, specular, exponent = m[0], m[4], m[5]
    eta, extinction = mi.Vector3f(m[6], m[7], m[8]), mi.Vector3f(m[9], m[10], m[11])
    camera = [float(v) for v in (np.zeros(3) if eye is None else eye)]
    wo = dr.normalize(mi.Vector3f(camera[0] - x.x, camera[1] - x.y, camera[2] - x.z))

    def reflectance(wi):
        h = dr.normalize(wi + wo)
        lobe = (exponent + 8.0) / 8.0 * dr.power(dr.maximum(dr.dot(n, h), 0.0), exponent)
        c = dr.clip(dr.dot(wi, h), 0.0, 1.0)
        fresnel = ((eta - 1.0) ** 2 + 4.0 * eta * (1.0 - c) ** 5 + extinction**2) / ((eta + 1.0) ** 2 + extinction**2)
        return dr.select(kind > 2.5, specular * lobe, dr.select(kind > 1.5, fresnel * lobe,
                                                               dr.select(kind > 0.5, rho + specular * lobe, rho)))

    return reflectance
