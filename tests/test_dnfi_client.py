"""The DNFI client against independent references: PRT of an unoccluded vertex is the SH of the
clamped cosine (Ramamoorthi and Hanrahan's A_l), shadow maps agree with ray casting, unshadowed
shading is the light model's own irradiance, and light culling never changes the image."""

from dataclasses import replace

import numpy as np
import pytest
import trimesh
from scipy.optimize import linprog

from arlight.core import device_arrays, sh
from arlight.core.backend import mitsuba
from arlight.core.materials import ObjectMaterial
from arlight.core.mesh import TriangleMesh, box_corners
from arlight.core.pose import look_at
from arlight.dnfi.client.culling import pair_tests, tll_ranges
from arlight.dnfi.client.prt import indirect_radiance, transfer_coefficients
from arlight.dnfi.client.renderer import ClientRenderer, ClientSettings
from arlight.dnfi.client.shadow_maps import fit_frustum
from arlight.dnfi.client.tiles import TileGrid, tile_corners_world
from arlight.dnfi.light_model import LightModel
from arlight.eval.simulated_client import simulated_client
from arlight.world.builtin_scenes import builtin_scene
from arlight.world.mobile_capture import pinhole_for
from conftest import require_scene_data
from reference_brdf import reference_brdf


def test_prt_of_a_convex_mesh_is_the_clamped_cosine():
    sphere = TriangleMesh.from_trimesh(trimesh.creation.icosphere(2, 0.3))
    transfer = transfer_coefficients(sphere, resolution=24)
    expected = sh.COSINE_LOBE[[0, 1, 1, 1, 2, 2, 2, 2, 2]] * sh.basis(sphere.normals.astype(np.float64))
    np.testing.assert_allclose(transfer, expected, atol=0.02 * np.pi)


def test_prt_sees_occlusion():
    """An upward vertex right beside a unit box receives much less than the full cosine lobe, the
    same vertex 20 m away all of it."""
    box = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    near = trimesh.Trimesh([[0.55, -0.5, 0.0], [0.6, -0.5, 0.05], [0.6, -0.5, -0.05]], [[0, 2, 1]])
    far = trimesh.Trimesh([[20.55, -0.5, 0.0], [20.6, -0.5, 0.05], [20.6, -0.5, -0.05]], [[0, 2, 1]])
    merged = trimesh.util.concatenate([box, near, far])
    mesh = TriangleMesh(np.asarray(merged.vertices, np.float32), np.asarray(merged.faces, np.int32),
                        np.tile([0.0, 1.0, 0.0], (len(merged.vertices), 1)).astype(np.float32))
    dc = transfer_coefficients(mesh, resolution=16)[:, 0]
    full = sh.COSINE_LOBE[0] * sh.basis(np.array([[0.0, 1.0, 0.0]]))[0, 0]
    beside, away = dc[8:11], dc[11:14]
    assert np.all(beside < 0.8 * full) and np.all(np.abs(away - full) < 0.02 * full)


def synthetic_model(count: int = 24, seed: int = 0) -> LightModel:
    """VALs on the Cornell room's ceiling and walls, facing into it, random intensities."""
    rng = np.random.default_rng(seed)
    positions, normals = [], []
    for _ in range(count):
        if rng.uniform() < 0.5:
            positions.append([rng.uniform(0.3, 2.7), 2.49, rng.uniform(0.3, 2.7)])
            normals.append([0.0, -1.0, 0.0])
        else:
            positions.append([0.01, rng.uniform(0.3, 2.2), rng.uniform(0.3, 2.7)])
            normals.append([1.0, 0.0, 0.0])
    return LightModel(np.array(positions), np.array(normals), rng.uniform(0.5, 2.0, (count, 3)),
                      rng.uniform(0.01, 0.05, count), sh=rng.uniform(0.0, 0.3, (1, 9, 3)))


@pytest.fixture(scope="module")
def client():
    require_scene_data("cornell")
    scene, base_dir = builtin_scene("cornell")
    camera = pinhole_for(96, 54, 60.0)
    renderer = ClientRenderer(*simulated_client(scene, base_dir, spp=2), camera, ClientSettings(tile=8, slices_per_frame=None,
                                                                       shadow_resolution=64))
    obj = scene.virtual_objects[0]
    pose = look_at(np.array([2.2, 0.9, 2.1]), np.array(obj.position) + [0, 0.2, 0])
    return renderer, pose


def test_culling_never_changes_the_image(client):
    renderer, pose = client
    model = synthetic_model()
    gbuffer, background = renderer.prepare(model, pose)
    assert 0.02 < gbuffer.coverage < 0.9
    images, evaluated = {}, {}
    for strategy in ("none", "hemisphere", "npc", "occupancy", "tll"):
        for early_out in (True, False):
            shaded = renderer.light(gbuffer, background, model, pose, strategy, early_out)
            images[strategy, early_out], evaluated[strategy] = shaded.radiance, shaded.evaluated
    for strategy in ("hemisphere", "npc", "occupancy", "tll"):
        for early_out in (True, False):
            assert np.abs(images[strategy, early_out] - images["none", True]).max() <= 1e-5, strategy
    assert evaluated["none"] == model.count * np.isfinite(gbuffer.depth).sum()  # every pixel with a surface, every light
    assert evaluated["occupancy"] < evaluated["npc"] < evaluated["hemisphere"] <= evaluated["none"]
    assert evaluated["tll"] < evaluated["hemisphere"]
    assert np.abs(images["none", True] - background).max() > 0.01  # the object and its shadows are there


def test_occupancy_keeps_every_pair_whose_tile_a_virtual_object_shadows(client):
    """Brute force over the real pixels: wherever a pixel lies inside a light's frustum and
    behind its virtual map's depth, the occupancy test keeps that light for the pixel's tile;
    and it drops some pairs that NPC keeps."""
    renderer, pose = client
    model = synthetic_model()
    gbuffer, _ = renderer.prepare(model, pose)
    maps, tile = renderer.maps, 4  # small tiles: footprints of a few blocks
    grid = TileGrid.from_depth(gbuffer.depth, tile, gbuffer.virtual)
    corners = tile_corners_world(grid, renderer.camera, pose)
    _, npc, occupied = pair_tests(corners, model.positions, model.normals, maps.frusta, True,
                                  maps.occupancy())
    h, w = gbuffer.depth.shape
    pixel = np.flatnonzero(np.isfinite(gbuffer.depth.ravel()) & ~gbuffer.virtual.ravel())
    tile_of = (pixel // w // tile) * grid.columns + (pixel % w) // tile
    position = gbuffer.position.reshape(-1, 3)[pixel].astype(np.float64)
    table = maps.projection_table().reshape(-1, 3, 4).astype(np.float64)
    shadowed_pairs = 0
    for j in range(model.count):
        local = position @ table[j, :, :3].T + table[j, :, 3]
        inside = (local[:, 2] > 1e-9) & np.all(np.abs(local[:, :2]) <= local[:, 2:], axis=1)
        texel = np.clip(np.floor((local[:, :2] / np.maximum(local[:, 2:], 1e-9) + 1.0) * 0.5 * maps.resolution),
                        0, maps.resolution - 1).astype(int)
        shadowed = inside & (local[:, 2] > maps.virtual[j][texel[:, 1], texel[:, 0]] * (1.0 + maps.bias))
        assert occupied[tile_of[shadowed], j].all(), j
        shadowed_pairs += len(np.unique(tile_of[shadowed]))
    assert shadowed_pairs > 50  # enough shadow to test
    real_tiles = ~grid.virtual.ravel() & np.isfinite(grid.z_min.ravel())
    assert (npc & ~occupied)[real_tiles].sum() > 0.2 * npc[real_tiles].sum()


def test_tile_grid_bounds_and_spreads_like_a_loop_over_its_tiles():
    rng = np.random.default_rng(3)
    depth = rng.uniform(0.5, 4.0, (37, 53)).astype(np.float32)  # partial tiles at the right and the bottom
    depth[rng.uniform(size=depth.shape) < 0.3] = np.inf
    depth[:16, :16] = np.inf  # a tile that shows nothing
    virtual = np.zeros(depth.shape, bool)
    virtual[20, 40] = virtual[36, 3] = True  # one pixel in each of two tiles, one of them partial
    grid = TileGrid.from_depth(depth, 16, virtual)
    per_tile = rng.integers(0, 9, (grid.rows, grid.columns))
    assert (grid.rows, grid.columns) == (3, 4)
    spread = grid.spread(per_tile, depth.shape)
    for r in range(grid.rows):
        for c in range(grid.columns):
            block = depth[r * 16:(r + 1) * 16, c * 16:(c + 1) * 16]
            surfaces = block[np.isfinite(block)]
            assert grid.z_min[r, c] == (surfaces.min() if surfaces.size else np.inf)
            assert grid.z_max[r, c] == (surfaces.max() if surfaces.size else -np.inf)
            assert (spread[r * 16:(r + 1) * 16, c * 16:(c + 1) * 16] == per_tile[r, c]).all()
            assert grid.virtual[r, c] == virtual[r * 16:(r + 1) * 16, c * 16:(c + 1) * 16].any()
    assert spread.shape == depth.shape and grid.virtual.sum() == 2


def test_tiled_light_list_ranges_are_the_depth_extremes_of_the_light_frustum_in_the_tile():
    """Against linear programming (SciPy's HiGHS): each tile's depth range for a light is the
    least and the greatest camera depth over the tile's pyramid (pixel corners, z >= 1 mm) cut
    with the light's frustum (|x|, |y| <= tan_half z, near <= z <= far in the light's frame),
    and a pair without a range is infeasible. One light sees the objects from beside the
    camera, one from behind them, so that the camera is inside its frustum."""
    camera = pinhole_for(64, 48, 60.0)
    target = np.array([0.0, 0.5, 0.0])
    box = box_corners(target - 0.3, target + 0.3)[None]
    room = box_corners(np.array([-3.0, -2.0, -5.0]), np.array([3.0, 3.0, 5.0]))
    light_behind = np.array([0.0, 1.5, -3.0])
    eye = target + 0.9 * (target - light_behind)  # on the light's axis, past the objects
    frusta = [fit_frustum(np.array([1.5, 2.4, 2.0]), box, room), fit_frustum(light_behind, box, room)]
    world_from_camera = look_at(eye, target)
    grid = TileGrid.from_depth(np.ones((camera.height, camera.width), np.float32), 16)
    candidates = np.ones((grid.rows * grid.columns, len(frusta)), bool)
    z_start, z_end = tll_ranges(grid, camera, world_from_camera, frusta, candidates)
    met = 0
    for tile in range(grid.rows * grid.columns):
        row, column = divmod(tile, grid.columns)
        x0, x1 = [(column * grid.tile - 0.5 + d - camera.cx) / camera.fx for d in (0, grid.tile)]
        y0, y1 = [(row * grid.tile - 0.5 + d - camera.cy) / camera.fy for d in (0, grid.tile)]
        # A p <= b over camera-space points p: x0 z <= x <= x1 z, likewise y, z >= 1 mm
        pyramid = np.array([[-1, 0, x0], [1, 0, -x1], [0, -1, y0], [0, 1, -y1], [0, 0, -1]], float)
        for j, f in enumerate(frusta):
            light = f.light_from_world @ world_from_camera  # light frame from camera space
            r, t = light[:3, :3], light[:3, 3]
            rows = [r[0] - f.tan_half * r[2], -r[0] - f.tan_half * r[2], r[1] - f.tan_half * r[2],
                    -r[1] - f.tan_half * r[2], -r[2], r[2]]
            bounds = [f.tan_half * t[2] - t[0], f.tan_half * t[2] + t[0], f.tan_half * t[2] - t[1],
                      f.tan_half * t[2] + t[1], t[2] - f.near, f.far - t[2]]
            a = np.vstack([pyramid, rows])
            b = np.concatenate([[0, 0, 0, 0, -1e-3], bounds])
            low, high = (linprog([0, 0, sign], A_ub=a, b_ub=b, bounds=[(None, None)] * 3) for sign in (1.0, -1.0))
            if low.status == 2:  # infeasible
                assert z_end[tile, j] < z_start[tile, j], (tile, j)
                continue
            met += 1
            assert abs(z_start[tile, j] - max(low.fun, 0.0)) < 1e-3 * (1 + low.fun), (tile, j)
            assert abs(z_end[tile, j] + high.fun) < 1e-3 * (1 - high.fun), (tile, j)
    assert 0 < met < 2 * grid.rows * grid.columns
    assert np.all(z_start[:, 1] < 2e-3)  # the camera is inside the second frustum: it starts at its near plane

def test_the_thesis_shader_gives_the_same_image_with_more_lookups(client):
    """The kernel without early-outs reads both maps at every facing pair: the same image as
    the default kernel, under every strategy, and at least as many visibility tests; culling
    leaves it fewer tests."""
    renderer, pose = client
    model = synthetic_model(seed=2)
    gbuffer, background = renderer.prepare(model, pose)
    reference = renderer.light(gbuffer, background, model, pose, "none")
    tests = {}
    for strategy in ("none", "hemisphere", "npc", "tll"):
        shaded = renderer.light(gbuffer, background, model, pose, strategy, early_out=False)
        assert np.abs(shaded.radiance - reference.radiance).max() <= 1e-5, strategy
        tests[strategy] = shaded.visibility_tests
    assert tests["none"] > reference.visibility_tests
    assert tests["npc"] < tests["hemisphere"] <= tests["none"]


def test_shadow_maps_agree_with_ray_casting(client):
    renderer, pose = client
    model = synthetic_model(8, seed=3)
    gbuffer, _ = renderer.prepare(model, pose)
    maps = renderer.maps
    mi = mitsuba()
    points = gbuffer.position[np.isfinite(gbuffer.depth) & ~gbuffer.virtual].reshape(-1, 3)[::7]
    agree = []
    for j in range(model.count):
        frustum = maps.frusta[j]
        npc, depth = frustum.to_npc(points)
        inside = np.all(np.abs(npc[:, :2]) <= 1, axis=1) & (depth > 0)
        texel = np.clip(((npc[:, :2] + 1) / 2 * maps.resolution).astype(int), 0, maps.resolution - 1)
        by_map = depth <= maps.virtual[j][texel[:, 1], texel[:, 0]] * (1 + maps.bias)
        towards = model.positions[j] - points
        distance = np.linalg.norm(towards, axis=1)
        rays = mi.Ray3f(device_arrays.points(points), device_arrays.vectors(towards / distance[:, None]))
        rays.maxt = mi.Float(distance.astype(np.float32))
        by_rays = ~np.asarray(maps.virtual_scene.ray_test(rays))
        agree.append(np.mean(by_map[inside] == by_rays[inside]) if inside.any() else 1.0)
    assert np.mean(agree) > 0.97


def test_lights_on_a_surface_are_not_shadowed_by_it(client):
    """The server's VALs lie on the surfaces that emit them: on the ceiling, and at the ceiling
    light, whose panel hangs a millimetre below the ceiling, where a cluster of panel and ceiling
    texels puts its centroid between the two. The real shadow map must see past those surfaces:
    its lookups agree with rays cast from the object towards each light, stopping short of it."""
    renderer, pose = client
    positions = np.array([[1.4, 2.4995, 1.2], [1.6, 2.4995, 1.4], [0.8, 2.5, 0.9], [2.2, 2.5, 2.0]])
    model = LightModel(positions, np.tile([0.0, -1.0, 0.0], (4, 1)), np.ones((4, 3)), np.full(4, 0.02),
                       sh=np.zeros((1, 9, 3)))
    gbuffer, _ = renderer.prepare(model, pose)
    maps, mi = renderer.maps, mitsuba()
    points = (gbuffer.position + 0.01 * gbuffer.normal)[gbuffer.virtual].reshape(-1, 3)
    for j in range(model.count):
        npc, depth = maps.frusta[j].to_npc(points)
        texel = np.clip(((npc[:, :2] + 1) / 2 * maps.resolution).astype(int), 0, maps.resolution - 1)
        by_map = depth <= maps.real[j][texel[:, 1], texel[:, 0]] * (1 + maps.bias)
        towards = positions[j] - points
        distance = np.linalg.norm(towards, axis=1)
        rays = mi.Ray3f(device_arrays.points(points), device_arrays.vectors(towards / distance[:, None]))
        rays.maxt = mi.Float((distance - 0.03).astype(np.float32))
        by_rays = ~np.asarray(maps.real_scene.ray_test(rays))
        assert by_rays.mean() > 0.5  # the object sees these lights (mostly: the room has a board)
        assert np.mean(by_map == by_rays) > 0.95, j


def test_unshadowed_shading_is_the_light_models_irradiance(client):
    renderer, pose = client
    model = synthetic_model(12, seed=5)
    gbuffer, background = renderer.prepare(model, pose)
    renderer.maps.clear()  # nothing casts shadows
    shaded = renderer.light(gbuffer, background, model, pose, "none").radiance
    virtual = gbuffer.virtual
    points, normals = gbuffer.position[virtual], gbuffer.normal[virtual]
    expected = gbuffer.indirect[virtual] + gbuffer.reflectance[virtual] / np.pi * model.irradiance(points, normals)
    np.testing.assert_allclose(shaded[virtual], expected, rtol=1e-4, atol=1e-6)
    np.testing.assert_allclose(shaded[~virtual], background[~virtual], atol=1e-6)


def test_shadow_map_slices_follow_the_most_recently_moved_lights(client):
    renderer, _ = client
    maps = renderer.maps
    model = synthetic_model(40, seed=7)  # 3 slices: 16, 16 and 8 lights
    positions = model.positions.astype(np.float64)
    assert maps.update(positions, None) == list(range(40))  # everything is new
    assert maps.update(positions, 1) == []  # nothing moved: the maps stay
    moved = positions.copy()
    moved[20] += [0.1, 0, 0]  # slice 1
    assert maps.update(moved, 1) == list(range(16, 32))
    older = moved.copy()
    older[3] += [0.1, 0, 0]  # slice 0 moves, but no slice is rendered this frame
    assert maps.update(older, 0) == []
    newer = older.copy()
    newer[35] += [0.1, 0, 0]  # then slice 2 moves: it goes first
    assert maps.update(newer, 1) == list(range(32, 40))
    assert maps.update(newer, 1) == list(range(16))
    assert maps.update(newer, 1) == []


def test_vpls_carry_the_atlas_light_and_clusters_conserve_it():
    from arlight.eval.light_comparison import cluster_vpls, sample_vpls

    rng = np.random.default_rng(2)
    texels = 4096
    position = rng.uniform(0, 3, (texels, 3))
    normal = np.tile([0.0, 1.0, 0.0], (texels, 1))
    area = rng.uniform(0, 1e-3, texels) * (rng.uniform(size=texels) > 0.2)
    grey = rng.gamma(0.5, 1.0, (texels, 1))
    radiance = grey * [1.0, 0.8, 0.6]
    total = (radiance * area[:, None]).sum(axis=0)
    vpls = sample_vpls(position, normal, area, radiance, 512)
    np.testing.assert_allclose(vpls.intensity.sum(axis=0), total, rtol=0.05)
    clusters = cluster_vpls(vpls, 16)
    assert clusters.count == 16
    np.testing.assert_allclose(clusters.intensity.sum(axis=0), vpls.intensity.sum(axis=0), rtol=1e-5)
    np.testing.assert_allclose(clusters.area.sum(), vpls.area.sum(), rtol=1e-5)


@pytest.mark.parametrize("material", [ObjectMaterial("phong", specular=0.4, exponent=30.0),
                                      ObjectMaterial("metal", exponent=40.0)])
def test_glossy_and_metal_objects_reflect_each_val_by_their_brdf(material):
    """Without shadows, a virtual pixel shows its PRT light (none for metal) plus, per VAL, its
    BRDF (tests/reference_brdf.py, evaluated independently in NumPy) times pi I cos cos / (pi r^2 + A)."""
    from arlight.core.sampling import orthonormal_basis

    scene, base_dir = builtin_scene("cornell")
    camera = pinhole_for(96, 54, 60.0)
    renderer = ClientRenderer(*simulated_client(scene, base_dir, spp=2), camera, ClientSettings(tile=8, shadow_resolution=32,
                                                                       slices_per_frame=None, material=material))
    obj = scene.virtual_objects[0]
    eye = np.array([2.2, 0.9, 2.1])
    pose = look_at(eye, np.array(obj.position) + [0, 0.2, 0])
    model = synthetic_model(6, seed=9)
    gbuffer, background = renderer.prepare(model, pose)
    renderer.maps.clear()
    shaded = renderer.light(gbuffer, background, model, pose, "none").radiance[gbuffer.virtual]
    x, n = gbuffer.position[gbuffer.virtual].astype(np.float64), gbuffer.normal[gbuffer.virtual].astype(np.float64)
    tangent, bitangent = orthonormal_basis(n)

    def local(v):
        return np.stack([np.sum(v * tangent, 1), np.sum(v * bitangent, 1), np.sum(v * n, 1)], axis=1)

    wo = eye - x
    wo /= np.linalg.norm(wo, axis=1, keepdims=True)
    expected = gbuffer.indirect[gbuffer.virtual].astype(np.float64)
    assert (material.kind == "metal") == np.allclose(expected, 0.0)
    reflectance = reference_brdf(replace(material, albedo=tuple(scene.materials[obj.material].albedo)))
    for j in range(model.count):
        d = model.positions[j] - x
        r2 = np.sum(d * d, axis=1)
        wi = d / np.sqrt(r2)[:, None]
        cos_i = np.sum(wi * n, axis=1)
        cos_j = -wi @ model.normals[j]
        facing = (cos_i > 0) & (cos_j > 0)
        f = reflectance.eval(local(wi), local(wo))
        expected += np.where(facing[:, None], np.pi * f * model.intensity[j] * (cos_i * cos_j / (np.pi * r2 +
                                                                                               model.area[j]))[:, None],
                             0.0)
    np.testing.assert_allclose(shaded, expected, rtol=2e-3, atol=1e-5)


def test_transparent_objects_blend_between_nothing_and_opaque():
    """Forward-shaded, alpha-blended objects: nearly opaque they give the deferred image, nearly
    clear the camera image (their shadows scale with alpha too)."""
    scene, base_dir = builtin_scene("cornell")
    camera = pinhole_for(96, 54, 60.0)
    obj = scene.virtual_objects[0]
    pose = look_at(np.array([2.2, 0.9, 2.1]), np.array(obj.position) + [0, 0.2, 0])
    model = synthetic_model(12, seed=4)
    images = {}
    for alpha in (1.0, 1.0 - 1e-6, 1e-6):
        renderer = ClientRenderer(*simulated_client(scene, base_dir, spp=2), camera, ClientSettings(tile=8, alpha=alpha,
                                                                           shadow_resolution=64, slices_per_frame=None))
        frame = renderer.render(model, pose, "npc")
        images[alpha], background = frame.shaded.radiance, frame.background
    opaque = images[1.0]
    assert np.abs(images[1.0 - 1e-6] - opaque).max() <= 1e-3 * max(opaque.max(), 1.0)
    assert np.abs(images[1e-6] - background).max() <= 1e-3 * max(opaque.max(), 1.0)
    assert np.abs(opaque - background).max() > 0.01


def test_glass_of_index_one_without_absorption_is_invisible_where_it_faces_the_camera():
    """With ior 1 nothing bends or reflects (Schlick's f vanishes facing the camera) and nothing
    is absorbed: eq. 5.12 gives the camera image back; a real glass does not."""
    require_scene_data("cornell")
    scene, base_dir = builtin_scene("cornell")
    camera = pinhole_for(96, 54, 60.0)
    obj = scene.virtual_objects[0]
    pose = look_at(np.array([2.2, 0.9, 2.1]), np.array(obj.position) + [0, 0.2, 0])
    empty = LightModel(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0), sh=np.zeros((1, 9, 3)))
    results = {}
    for ior, absorption in ((1.0, (0.0, 0.0, 0.0)), (1.5, (2.0, 2.0, 2.0))):
        material = ObjectMaterial("glass", ior=ior, absorption=absorption)
        renderer = ClientRenderer(*simulated_client(scene, base_dir, spp=2), camera, ClientSettings(tile=8, material=material))
        frame = renderer.render(empty, pose)
        to_camera = pose[:3, 3] - frame.gbuffer.position
        to_camera /= np.linalg.norm(to_camera, axis=2, keepdims=True)
        facing = frame.gbuffer.virtual & (np.sum(frame.gbuffer.normal * to_camera, axis=2) > 0.9)
        assert facing.sum() > 10
        results[ior] = np.abs(frame.shaded.radiance[facing] - frame.background[facing]).max()
        scale = frame.background[facing].max()
    assert results[1.0] <= 1e-4 * scale
    assert results[1.5] > 0.05 * scale


def test_gbuffer_interpolates_the_vertices_prt_radiance(client):
    """At the object's pixels the G-buffer's indirect radiance is the barycentric blend of its
    triangle's vertex PRT radiance (eq. 5.6): the triangle found here by brute force among those
    nearest the G-buffer's position (the one it lies in), the weights by trimesh."""
    renderer, pose = client
    model = synthetic_model(seed=4)
    gbuffer, _ = renderer.prepare(model, pose)
    obj = renderer.objects[0]
    mesh = obj.mesh.to_trimesh()
    points = gbuffer.position[gbuffer.virtual & (gbuffer.object == 0)].astype(np.float64)
    shaded = gbuffer.indirect[gbuffer.virtual & (gbuffer.object == 0)]
    assert len(points) > 50
    near = np.argpartition(np.linalg.norm(mesh.triangles_center[None] - points[:, None], axis=2), 24, axis=1)[:, :24]
    radiance = indirect_radiance(obj.transfer, obj.diffuse, model.sh[0])
    found = 0
    for point, candidates, value in zip(points, near, shaded):
        weights = trimesh.triangles.points_to_barycentric(mesh.triangles[candidates], np.tile(point, (24, 1)))
        normal = mesh.face_normals[candidates]
        off_plane = np.abs(np.sum((point - mesh.triangles[candidates, 0]) * normal, axis=1))
        inside = (weights.min(axis=1) > -1e-3) & (off_plane < 1e-4)
        if inside.any():
            k = np.flatnonzero(inside)[0]
            np.testing.assert_allclose(value, weights[k] @ radiance[mesh.faces[candidates[k]]], rtol=0.01, atol=1e-5)
            found += 1
    assert found > 0.8 * len(points)
