"""Tiled differential shading on the client (thesis eq. 5.4, 5.5 and 5.11), in Dr.Jit kernels.

Every pixel takes the lights its tile's list holds. For light j inside its depth range, with
L_VAL,j = f * pi I_j cos(theta_i) cos(theta_j) / (pi r^2 + A_j) (eq. 5.5; f = rho / pi for
Lambertian surfaces, the object's BRDF at the VAL's centre for virtual ones):

    virtual pixels:  L = L_I + sum_j V_j V-hat_j L_VAL,j
    real pixels:     L = L_b - sum_j V_j (1 - V-hat_j) L_VAL,j

V and V-hat come from the real and the virtual shadow map of the light (one lookup each, depth
bias relative to the depth). Two kernels:

- ``early_out`` (the default): a real pixel's term is zero unless V-hat_j = 0, so each pair first
  projects the pixel into the light's frustum and reads the virtual map only inside it, and the
  rest of the pair's work runs only in packets of lanes where some virtual object shadows the
  pixel;
- the thesis's shader (``early_out=False``, section 5.3): every pair that faces the light reads
  both maps, wherever it is; its lookups are what the thesis's culling saves (section 6.4.1).

Both give the same image. Each shadow-map lookup counts as a visibility test (thesis figure
6.10b).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from arlight.core import device_arrays
from arlight.core.backend import dr, mi
from arlight.core.frozen import freeze
from arlight.core.materials import ObjectMaterial
from arlight.core.shading_model import DeviceBRDF, material_table
from arlight.dnfi.client.gbuffer import ClientGBuffer
from arlight.dnfi.client.shadow_maps import ShadowMaps
from arlight.dnfi.client.tiles import LightLists, TileGrid
from arlight.dnfi.light_model import LightModel


@dataclass
class ShadedFrame:
    """radiance: (H, W, 3) the augmented image (linear); evaluated: (pixel, light) pairs the
    lists made the pixels look at; visibility_tests: shadow-map lookups made."""

    radiance: np.ndarray
    evaluated: int
    visibility_tests: int


LIGHT_CONSTANTS = 22  # per light: projection (12), position (3), normal (3), intensity (3), area (1)


@dataclass
class _LightConstants:
    """What the shading kernel reads of the light model, the lists and the shadow maps (device
    arrays): ``table`` (M, LIGHT_CONSTANTS) flat, see :func:`light_table`; a tile's list as a
    bit mask ``masks`` (tiles, words) of 32 lights a word; the tiled light lists' depth ranges
    as dense (tiles, M) tables (None for strategies without them)."""

    count: int
    table: object
    masks: object
    words: int
    z_start: object | None
    z_end: object | None
    real_maps: object
    virtual_maps: object
    resolution: int
    bias: float

    @classmethod
    def upload(cls, model: LightModel, maps: ShadowMaps, lists: LightLists, ranges: bool = True) -> "_LightConstants":
        """ranges: False leaves out the lists' depth ranges."""
        count, tiles = model.count, len(lists.offsets) - 1
        words = -(-count // 32)
        tile_of_entry = np.repeat(np.arange(tiles), np.diff(lists.offsets))
        listed = np.zeros((tiles, words * 32), np.uint32)
        listed[tile_of_entry, lists.lights] = 1
        masks = (listed.reshape(tiles, words, 32) << np.arange(32, dtype=np.uint32)).sum(axis=2, dtype=np.uint32)
        ranged = ranges and bool(np.any(lists.z_start > 0) or np.any(np.isfinite(lists.z_end)))
        z_start = z_end = None
        if ranged:
            dense_start = np.full((tiles, count), np.inf, np.float32)
            dense_end = np.full((tiles, count), -np.inf, np.float32)
            dense_start[tile_of_entry, lists.lights] = lists.z_start
            dense_end[tile_of_entry, lists.lights] = lists.z_end
            z_start, z_end = device_arrays.floats(dense_start.ravel()), device_arrays.floats(dense_end.ravel())
        real_maps, virtual_maps = maps.device_maps()
        return cls(count, device_arrays.floats(light_table(model, maps).ravel()), device_arrays.uints(masks.ravel()),
                   words, z_start, z_end, real_maps, virtual_maps, maps.resolution, float(maps.bias))


def light_table(model: LightModel, maps: ShadowMaps) -> np.ndarray:
    """(M, LIGHT_CONSTANTS) float32: each VAL's shadow-map projection (see
    :func:`shadow_maps.projection_table`), position, normal, intensity and area."""
    return np.concatenate([maps.projection_table(), model.positions, model.normals, model.intensity,
                           np.asarray(model.area).reshape(-1, 1)], axis=1).astype(np.float32)


def shade(gbuffer: ClientGBuffer, background: np.ndarray, model: LightModel, maps: ShadowMaps, grid: TileGrid,
          lists: LightLists, materials: list[ObjectMaterial] | None = None, eye: np.ndarray | None = None,
          shadow_strength: float = 1.0, early_out: bool = True) -> ShadedFrame:
    """Shade every pixel of ``gbuffer`` over the camera image ``background`` (H, W, 3). Virtual
    pixels use their object's material (section 5.4.6: Lambert, normalised Blinn-Phong with its
    diffuse layer, or metal with the rescaled Schlick Fresnel and no diffuse layer), each VAL
    taken at its centre; ``eye`` (3,) is the camera position. Without materials all is Lambert.
    shadow_strength: the virtual objects' opacity, scaling the light they take from real pixels.
    early_out: False runs the thesis's shader, which reads both shadow maps at every facing pair
    (see the module's docstring).

    Two kernels: one for every virtual pixel, one for the real pixels whose tile's list is not
    empty (culling's whole gain); the other real pixels keep the camera image."""
    h, w = gbuffer.depth.shape
    background = np.asarray(background, np.float32)
    if model.count == 0 or lists.entries == 0:
        return ShadedFrame(np.where(gbuffer.virtual[..., None], gbuffer.indirect, background), 0, 0)
    depth = device_arrays.floats(gbuffer.depth.ravel())  # from the host: a layer's depth may be cut there
    # the image as one flat (H W 3) array: sent up and read back in one piece (three
    # components and their transposes cost more each way)
    image = device_arrays.floats(background.ravel())
    listed = np.diff(lists.offsets).reshape(grid.rows, grid.columns)  # the lights each tile's list holds
    # per tile, then spread to the pixels (cheaper than indexing the (H W,) tile of each pixel)
    lit = grid.spread(listed > 0, (h, w)) & np.isfinite(gbuffer.depth)
    # the early-out kernel's frustum test holds the lists' depth-range test (a real pixel in the
    # light's frustum is in its range, a virtual one in every frustum); its two gathers a pair
    # cost more than they saved
    lights = _LightConstants.upload(model, maps, lists, ranges=not early_out)
    glossy = materials is not None and any(m.kind != "lambert" for m in materials)
    material_data = device_arrays.floats(material_table(materials).ravel()) if glossy else None
    camera = mi.Point3f(*[dr.opaque(mi.Float, float(v)) for v in (np.zeros(3) if eye is None else eye)])
    tests = evaluated = 0
    # every virtual pixel (its PRT light, and the VALs its tile lists), the real ones with a list
    for virtual_pixels, chosen in ((True, gbuffer.virtual), (False, lit & ~gbuffer.virtual)):
        # chosen on the host: cheaper than gathering each pixel's list length on the device
        lanes = np.flatnonzero(chosen)
        if len(lanes) == 0:
            continue
        lanes = device_arrays.uints(lanes)
        material = (material_data, camera) if virtual_pixels and glossy else None
        start = gbuffer.surfaces["indirect"] if virtual_pixels else image
        shaded, lookups = _frozen_light_pass(virtual_pixels, early_out)(
            lanes, (w, grid.tile, grid.columns), start, depth, gbuffer.surfaces, lights, material,
            float(shadow_strength))
        # each pixel once, and already evaluated: a plain scatter, in place (a scatter_add would
        # reduce through per-core copies, one that reads its target would copy it first); the
        # 3-vector at once, to image[3 lane + c]: one kernel, where one a component made three
        dr.scatter(image, shaded, lanes)
        # the lanes' lookups (low 32 bits) and listed lights (high) in one sum: one read-back
        counts = int(dr.sum(lookups)[0])
        tests, evaluated = tests + (counts & 0xFFFFFFFF), evaluated + (counts >> 32)
    return ShadedFrame(np.asarray(image).reshape(h, w, 3), evaluated, tests)


@functools.cache
def _frozen_light_pass(on_object: bool, early_out: bool):
    """:func:`_light_pass` for virtual or real pixels with or without early-outs, frozen (made
    on first use: the Dr.Jit variant is set by then). One frozen function per kind keeps each
    one's recordings few (a recording per kind of light lists and material)."""

    def light_pass_of_kind(lanes, tiling, start, depth, surfaces, lights, material, shadow_strength):
        return _light_pass(lanes, tiling, start, depth, surfaces, lights, material, shadow_strength, on_object,
                           early_out)

    return freeze(light_pass_of_kind)


def _light_pass(lanes, tiling: tuple[int, int, int], start, depth, surfaces: dict, lights: _LightConstants,
                material, shadow_strength: float, on_object: bool, early_out: bool):
    """The pixels ``lanes`` (N,) (row-major indices; all virtual or all real as ``on_object``
    says) of an image cut into tiles as ``tiling`` says (image width, tile side, tile columns),
    with the VALs' differential light added to their radiance before it, ``start`` (virtual
    pixels: their PRT light, a device 3-vector over the image; real ones: the camera image, a
    flat (H W 3) device Float), from the G-buffer's ``depth`` and ``surfaces``;
    ``material``: the material table and the camera position for virtual pixels (None: all
    Lambert). Returns the shaded radiance (device 3-vector, N) and per lane
    the shadow-map lookups it made plus 2^32 times the lights its tile lists (mi.UInt64).

    Unrolled over the lights, whose constants are read once per packet of lanes (opaque
    scalars). A packet whose tiles do not list a light skips it. With ``early_out`` a pair first
    projects the pixel into the light's frustum and reads its virtual shadow map (the cheap
    part), and a real pixel goes on only where a virtual object shadows it; without, every pair
    facing the light reads both maps. Frozen (``dr.freeze``): after the first frame of a
    configuration, the kernel launches without being traced again."""
    z = dr.gather(mi.Float, depth, lanes)
    width, size, columns = tiling
    tile = (lanes // (width * size)) * columns + (lanes % width) // size
    x, n, rho = [mi.Vector3f(*[dr.gather(mi.Float, component, lanes) for component in surfaces[name]])
                 for name in ("position", "normal", "reflectance")]
    reflectance = (lambda wi: rho) if material is None else _material_reflectance(
        DeviceBRDF.gathered(material[0], dr.maximum(dr.gather(mi.Int32, surfaces["object"], lanes), 0)),
        dr.normalize(material[1] - x), n)
    constants = [dr.gather(mi.Float, lights.table, mi.UInt32(k)) for k in range(lights.count * LIGHT_CONSTANTS)]
    dr.eval(constants)  # width 1: kernel inputs the big kernel reads as scalars
    masks = [dr.gather(mi.UInt32, lights.masks, tile * lights.words + k) for k in range(lights.words)]
    bias, resolution = 1.0 + lights.bias, lights.resolution

    def keep(total, tests):
        """The branch that leaves the state as it is."""
        return total, tests

    def light_j(j: int, total, tests):
        c = constants[j * LIGHT_CONSTANTS:(j + 1) * LIGHT_CONSTANTS]
        row, position, normal, intensity, area = c[0:12], c[12:15], c[15:18], c[18:21], c[21]
        in_range = mi.Bool(True)
        if lights.z_start is not None:
            in_range = ((z >= dr.gather(mi.Float, lights.z_start, tile * lights.count + j))
                        & (z <= dr.gather(mi.Float, lights.z_end, tile * lights.count + j)))

        def projection():
            """The pixel inside the light's frustum, its depth there and its texel (clamped to
            the map's edge outside)."""
            lx, ly, lz = [row[4 * r] * x.x + row[4 * r + 1] * x.y + row[4 * r + 2] * x.z + row[4 * r + 3]
                          for r in range(3)]
            inside = in_range & (lz > 1e-9) & (dr.abs(lx) <= lz) & (dr.abs(ly) <= lz)
            safe = dr.maximum(lz, 1e-9)
            column = dr.clip(mi.UInt32(dr.floor((lx / safe + 1.0) * 0.5 * resolution)), 0, resolution - 1)
            line = dr.clip(mi.UInt32(dr.floor((ly / safe + 1.0) * 0.5 * resolution)), 0, resolution - 1)
            return inside, lz, (j * resolution + line) * resolution + column

        def occluded(maps, lz, texel, read):
            """Whether the shadow map ``maps`` holds a surface in front of the pixel (lanes
            ``read`` look it up, the others read no surface)."""
            return read & (lz > dr.gather(mi.Float, maps, texel, read) * bias)

        def geometry():
            """Direction to the VAL, both cosines, and whether they face each other."""
            d = mi.Vector3f(*position) - x
            r2 = dr.squared_norm(d)
            wi = d * dr.rsqrt(dr.maximum(r2, 1e-12))
            cos_i, cos_j = dr.dot(n, wi), -dr.dot(mi.Vector3f(*normal), wi)
            return wi, cos_i * cos_j / (dr.pi * r2 + area), in_range & (cos_i > 0) & (cos_j > 0)

        def taken(falloff):
            """The light a virtual shadow takes from a real pixel."""
            return -shadow_strength * rho * mi.Vector3f(*intensity) * falloff

        if on_object or not early_out:  # the facing test first, then the maps
            wi, falloff, facing = geometry()

            def lit(total, tests):
                inside, lz, texel = projection()
                read = inside if early_out else facing  # the thesis's shader reads the maps anyway
                shadowed = inside & occluded(lights.virtual_maps, lz, texel, read)
                visible = ~(inside & occluded(lights.real_maps, lz, texel, read))
                if on_object:  # lit by every VAL it faces and sees past both kinds of geometry
                    change = dr.select(visible & ~shadowed, reflectance(wi) * mi.Vector3f(*intensity) * falloff, 0.0)
                else:
                    change = dr.select(visible & shadowed, taken(falloff), 0.0)
                return total + change, tests + 2 * mi.UInt32(read)

            return dr.if_stmt((total, tests), facing, lit, keep)
        inside, lz, texel = projection()  # changed only where a virtual object shadows it
        shadowed = occluded(lights.virtual_maps, lz, texel, inside)

        def darkened(total, tests):
            wi, falloff, facing = geometry()
            lookup = facing & inside
            return (total + dr.select(lookup & ~occluded(lights.real_maps, lz, texel, lookup), taken(falloff), 0.0),
                    tests + mi.UInt32(lookup))

        return dr.if_stmt((total, tests + mi.UInt32(inside)), shadowed, darkened, keep)

    total = (dr.gather(mi.Vector3f, start, lanes) if on_object
             else mi.Vector3f(*[dr.gather(mi.Float, start, lanes * 3 + c) for c in range(3)]))
    tests = dr.zeros(mi.UInt32, dr.width(z))
    for j in range(lights.count):
        listed = (masks[j // 32] & mi.UInt32(1 << (j % 32))) != 0
        total, tests = dr.if_stmt((total, tests), listed, lambda total, tests, j=j: light_j(j, total, tests), keep)
    pairs = sum(dr.popcnt(mask) for mask in masks)
    return total, mi.UInt64(tests) | (mi.UInt64(pairs) << 32)


def _material_reflectance(brdf: DeviceBRDF, wo, n):
    """pi f(wi, wo) at virtual pixels as a function of wi (mi.Vector3f, world), by each lane's
    object material; ``wo`` the unit direction to the camera, ``n`` the unit normal."""
    return lambda wi: dr.pi * brdf.eval_world(wi, wo, n)
