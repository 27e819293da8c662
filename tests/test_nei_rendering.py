"""NEI rendering against analytic truth: environment queries in a box room of known walls,
solid voxelisation, material estimation and object shading in a white furnace, the virtual
object's differential shadow against the view factor of a sphere, and the sample cache's
unbiasedness."""

import copy

import numpy as np
import pytest
import trimesh
from scipy import stats

from arlight.core import cubemap, device_arrays
from arlight.core.backend import mitsuba
from arlight.core.cameras import PinholeCamera, camera_rays, pixel_grid
from arlight.core.lanes import lane_rng
from arlight.core.materials import ObjectMaterial
from arlight.core.mesh import TriangleMesh
from arlight.core.pointcloud_io import PointCloud
from arlight.core.pose import invert, look_at
from arlight.nei.acquisition.hash_grid import HashGrid
from arlight.nei.augment.differential_background import DifferentialPlan
from arlight.nei.augment.material_estimation import estimate_reflectance
from arlight.nei.environment.cone_tracing import VoxelConeTracer
from arlight.nei.environment.distance_impostor import DistanceImpostor
from arlight.nei.environment.environment_map import EnvironmentMapQuery
from arlight.nei.environment.impostor_tracing import ImpostorTracer
from arlight.nei.environment.scene_volume import SceneVolume
from arlight.nei.environment.surface_sampling import surface_cone
from arlight.nei.object.shading import shade_object
from arlight.nei.object.virtual_object import PrimaryHits, VirtualObject
from reference_brdf import reference_brdf

ROOM = np.array([4.0, 3.0, 5.0])
FACE_COLOURS = np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 0], [0, 1, 1], [1, 0, 1]], float)


def box_room(step: float = 0.02, uniform: float | None = None) -> PointCloud:
    """Samples every ``step`` metres on the walls of the box [0, ROOM]; each wall its own colour
    (order -x, +x, -y, +y, -z, +z), or radiance ``uniform`` everywhere (a white furnace)."""
    points, colours = [], []
    for axis in range(3):
        a, b = [i for i in range(3) if i != axis]
        u, v = np.meshgrid(np.arange(0, ROOM[a], step) + step / 2, np.arange(0, ROOM[b], step) + step / 2,
                           indexing="ij")
        for side in range(2):
            p = np.zeros((u.size, 3))
            p[:, a], p[:, b], p[:, axis] = u.ravel(), v.ravel(), side * ROOM[axis]
            points.append(p)
            colour = FACE_COLOURS[2 * axis + side] if uniform is None else np.full(3, uniform)
            colours.append(np.tile(colour, (u.size, 1)))
    positions = np.concatenate(points).astype(np.float32)
    normals = np.zeros_like(positions)
    normals[:, 1] = 1
    return PointCloud(positions, normals, np.concatenate(colours).astype(np.float32),
                      np.ones(len(positions), np.float32))


def box_exit(origins: np.ndarray, directions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distance to the room's wall along each ray and that wall's colour."""
    with np.errstate(divide="ignore"):
        t = np.where(directions > 0, (ROOM - origins) / directions, -origins / directions)
    axis = t.argmin(axis=1)
    side = (directions[np.arange(len(t)), axis] > 0).astype(int)
    return t.min(axis=1), FACE_COLOURS[2 * axis + side]


def random_rays(count: int, centre: np.ndarray, spread: float, seed: int = 0):
    rng = np.random.default_rng(seed)
    origins = centre + rng.uniform(-spread, spread, (count, 3))
    directions = rng.normal(size=(count, 3))
    return origins, directions / np.linalg.norm(directions, axis=1, keepdims=True)


@pytest.fixture(scope="module")
def room():
    cloud = box_room()
    grid = HashGrid.from_cloud(cloud, cell_size=0.01)
    centre = np.array([2.0, 1.2, 2.5])
    return cloud, DistanceImpostor.build(grid, centre, 256), centre


def test_impostor_texels_follow_the_cubemap_convention(room):
    _, impostor, _ = room
    directions = np.random.default_rng(3).normal(size=(2000, 3))
    face, row, column = cubemap.direction_to_texel(directions, 256)
    index = impostor._texel(device_arrays.vectors(directions), 256)
    np.testing.assert_array_equal(np.asarray(index), face * 256 * 256 + row * 256 + column)


def test_impostor_radiance_blends_the_two_mip_levels_around_a_cone(room):
    """radiance_towards at a continuous level is the linear blend of the texels that the cube-map
    convention picks on the two levels around it (each level's own resolution), by host lookup."""
    _, impostor, _ = room
    rng = np.random.default_rng(4)
    directions = rng.normal(size=(3000, 3))
    levels = rng.uniform(0.0, len(impostor.radiance) - 1, 3000)
    levels[:300] = np.floor(levels[:300])  # whole levels, the coarsest included
    levels[:10] = len(impostor.radiance) - 1
    got = device_arrays.host(impostor.radiance_towards(device_arrays.vectors(directions), device_arrays.floats(levels)))

    def on_level(level):
        faces = [impostor.radiance[int(k)] for k in level]
        texels = [cubemap.direction_to_texel(d[None], f.shape[1]) for d, f in zip(directions, faces)]
        return np.array([f[t[0][0], t[1][0], t[2][0]] for f, t in zip(faces, texels)])

    low = np.floor(levels)
    high = np.minimum(low + 1, len(impostor.radiance) - 1)
    weight = (levels - low)[:, None]
    expected = (1 - weight) * on_level(low) + weight * on_level(high)
    assert np.ptp(expected) > 0.1  # the room's walls differ
    np.testing.assert_allclose(got, expected, rtol=1e-4, atol=1e-5)


def test_queries_find_the_walls_of_a_box_room(room):
    cloud, impostor, centre = room
    origins, directions = random_rays(20000, centre, 0.5)
    truth_t, truth_colour = box_exit(origins, directions)
    zero = device_arrays.floats(np.zeros(len(origins)))
    o, d = device_arrays.points(origins), device_arrays.vectors(directions)
    figures = {}
    for query in (ImpostorTracer(impostor), VoxelConeTracer(SceneVolume.build(cloud, 256)),
                  EnvironmentMapQuery(impostor)):
        result = query.query(o, d, zero)
        distance, colour = device_arrays.host(result.distance), device_arrays.host(result.radiance)
        found = np.isfinite(distance)
        error = np.abs(distance[found] - truth_t[found]) / truth_t[found]
        figures[query.name] = (found.mean(), np.median(error), np.mean(np.abs(colour - truth_colour).max(1) < 0.3))
    dit, vct, em = figures["dit"], figures["vct"], figures["em"]
    assert dit[0] > 0.999 and dit[1] < 0.003 and dit[2] > 0.99
    assert vct[0] > 0.95 and vct[1] < 0.02 and vct[2] > 0.95
    # environment mapping ignores where the ray starts: parallax makes it clearly worse off-centre
    assert em[1] > 10 * dit[1] and em[2] < dit[2]


def test_cone_layers_split_at_a_distance(room):
    """VCT split along its axis: in front of the wall a cone has crossed nothing (transmittance 1)
    and what lies behind the split is the wall's colour; past the wall everything is in front
    (but for the few cones that leave the volume, whose last voxels hold the walls, before they
    are opaque)."""
    mi = mitsuba()
    cloud = box_room()
    tracer = VoxelConeTracer(SceneVolume.build(cloud, 128))
    origins, directions = random_rays(200, ROOM / 2, 0.5, seed=7)
    distance, colour = box_exit(origins, directions)
    o, w = device_arrays.points(origins), device_arrays.vectors(directions)
    cone = mi.Float(np.full(len(origins), 0.01))
    def split_at(t):  # lifted along the axis itself: the same as starting further along
        return tracer.layers_behind(o, w, cone, device_arrays.points(origins + directions * t[:, None]), w)

    before, behind = split_at(0.5 * distance)
    past, _ = split_at(distance + 0.2)
    assert np.asarray(before).min() > 0.99
    assert np.median(np.abs(np.asarray(behind).T - colour).max(axis=1)) < 0.05
    assert np.quantile(np.asarray(past), 0.9) < 0.1


def test_tracing_from_the_centre_is_environment_mapping(room):
    _, impostor, centre = room
    origins, directions = random_rays(5000, centre, 0.0, seed=1)
    zero = device_arrays.floats(np.zeros(len(origins)))
    o, d = device_arrays.points(origins), device_arrays.vectors(directions)
    traced = device_arrays.host(ImpostorTracer(impostor).query(o, d, zero).radiance)
    mapped = device_arrays.host(EnvironmentMapQuery(impostor).query(o, d, zero).radiance)
    assert np.mean(np.all(traced == mapped, axis=1)) > 0.99


def cloud_with_table(table_height: float = 1.0, half_side: float = 0.5, step: float = 0.02):
    """The box room with a horizontal table top (a square of side 2 ``half_side`` at
    ``table_height``, sampled every ``step`` metres, radiance 0.5) in its middle, and the point
    15 cm above the table's centre, where an object on it would stand: (cloud, centre (3,))."""
    cloud = box_room(step)
    centre = np.array([2.0, table_height + 0.15, 2.5])
    u, v = np.meshgrid(np.arange(-half_side, half_side, step) + step / 2, np.arange(-half_side, half_side, step) + step / 2)
    top = np.column_stack([centre[0] + u.ravel(), np.full(u.size, table_height), centre[2] + v.ravel()])
    cloud = PointCloud(np.concatenate([cloud.positions, top.astype(np.float32)]),
                       np.concatenate([cloud.normals, np.tile([0.0, 1.0, 0.0], (len(top), 1)).astype(np.float32)]),
                       np.concatenate([cloud.radiance, np.full((len(top), 3), 0.5, np.float32)]),
                       np.ones(len(cloud.positions) + len(top), np.float32))
    return cloud, centre


def room_with_table(step: float = 0.02):
    """:func:`cloud_with_table` with a distance impostor at its centre: (impostor, centre)."""
    cloud, centre = cloud_with_table(step=step)
    return DistanceImpostor.build(HashGrid.from_cloud(cloud, cell_size=step), centre, 256), centre


def test_cones_split_over_a_table_see_past_it():
    """A cone from the table top that grazes it at 15 degrees, split 30 cm along (where an object
    on the table would be), has nothing in front of the split (the table's plane cannot hide
    anything above it) and finds the walls behind it, not the table's own grey voxels."""
    mi = mitsuba()
    cloud, centre = cloud_with_table()
    tracer = VoxelConeTracer(SceneVolume.build(cloud, 128))
    rng = np.random.default_rng(5)
    count = 200
    origins = np.column_stack([centre[0] + rng.uniform(-0.3, 0.3, count), np.full(count, 1.01),
                               centre[2] + rng.uniform(-0.3, 0.3, count)])
    azimuth, elevation = rng.uniform(0, 2 * np.pi, count), np.radians(15.0)
    directions = np.column_stack([np.cos(azimuth) * np.cos(elevation), np.full(count, np.sin(elevation)),
                                  np.sin(azimuth) * np.cos(elevation)])
    _, wall = box_exit(origins, directions)
    o, w = device_arrays.points(origins), device_arrays.vectors(directions)
    up = device_arrays.vectors(np.tile([0.0, 1.0, 0.0], (count, 1)))
    front, behind = tracer.layers_behind(o, w, mi.Float(np.full(count, 0.05)),
                                         device_arrays.points(origins + 0.3 * directions), up)
    assert np.median(np.asarray(front)) > 0.95
    assert np.median(np.abs(np.asarray(behind).T - wall).max(axis=1)) < 0.15


def test_a_near_surface_hides_what_lies_behind_it_in_the_impostor():
    """Seen from 15 cm above it, the table's samples (2 cm apart) land up to 17 texels apart; each
    covers its cell, so towards the table the impostor stores the table, not the floor (1.15 m
    below) that showed between single-texel samples in 61 % of these directions. A few
    directions along the cube's seams, where a face's hole filling reads only its own samples,
    may still miss it."""
    impostor, centre = room_with_table()
    rng = np.random.default_rng(4)
    # directions from the centre that meet the table top
    points = np.column_stack([centre[0] + rng.uniform(-0.45, 0.45, 500), np.full(500, 1.0),
                              centre[2] + rng.uniform(-0.45, 0.45, 500)])
    directions = points - centre
    expected = np.linalg.norm(directions, axis=1)
    stored = np.asarray(impostor.distance_towards(device_arrays.vectors(directions)))
    close = np.abs(stored - expected) <= 0.05 * expected + 0.01
    assert close.mean() > 0.9
    assert np.median(np.abs(stored - expected) / expected) < 0.02


@pytest.mark.parametrize("method", ["em", "dit"])
def test_queries_hide_the_object_from_points_the_centre_does_not_see(method):
    """The occlusion test of EM and DIT: a floor point under the table gets a real surface at
    its origin (distance 0: the object hidden; DIT's search used to find no crossing there and
    report nothing in the way). A point near the wall, which the centre sees over the table's
    edge, gets a distance: EM the centre's in the ray's direction (the ceiling 1.85 m above the
    centre), DIT the traced one (2 m up to the ceiling; its 10 search and 4 secant steps land
    within 10 % from this far off the centre)."""
    mi = mitsuba()
    impostor, centre = room_with_table()
    query = EnvironmentMapQuery(impostor) if method == "em" else ImpostorTracer(impostor)
    origins = np.array([[2.0, 0.0, 2.5], [2.0, 1.0, 4.9]])
    up = np.array([[0.0, 1.0, 0.0], [0.0, 1.0, 0.0]])
    distance = np.asarray(query.query(device_arrays.points(origins), device_arrays.vectors(up), mi.Float(0.0)).distance)
    assert distance[0] == 0.0
    if method == "em":
        assert distance[1] == pytest.approx(ROOM[1] - centre[1], rel=0.02)
    else:
        assert distance[1] == pytest.approx(ROOM[1] - origins[1, 1], rel=0.1)


def sphere_mesh(radius: float, subdivisions: int = 3) -> TriangleMesh:
    return TriangleMesh.from_trimesh(trimesh.creation.icosphere(subdivisions, radius))


def nearest_triangle_hits(origins: np.ndarray, directions: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Brute force (Moller-Trumbore, every ray against every triangle): the nearest hit's t, inf if none."""
    a, e1, e2 = triangles[:, 0], triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0]
    p = np.cross(directions[:, None], e2[None])
    det = np.sum(e1[None] * p, axis=2)
    inverse = 1.0 / np.where(np.abs(det) > 1e-12, det, np.inf)
    s = origins[:, None] - a[None]
    q = np.cross(s, e1[None])
    u, v = np.sum(s * p, axis=2) * inverse, np.sum(directions[:, None] * q, axis=2) * inverse
    t = np.sum(e2[None] * q, axis=2) * inverse
    return np.where((u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0), t, np.inf).min(axis=1)


@pytest.mark.parametrize("eye", [(0.0, 0.3, 2.0), (0.8, 0.3, 0.6), (0.05, 0.3, 0.25), (3.0, 0.3, 0.0)])
def test_primary_visibility_matches_brute_force_ray_casting(eye):
    """The object's pixels (jittered centres, hidden where the real depth is nearer) are those
    whose rays meet one of its triangles before the real surface, by brute force over every
    pixel and triangle: near the object, far, at an image border, and from inside its box."""
    obj = VirtualObject(sphere_mesh(0.3, 2), [0.0, 0.0, 0.0])
    camera, jitter = PinholeCamera(80, 60, 70.0, 70.0, 39.5, 29.5), (0.3, -0.2)
    pose = look_at(eye, [0.4, 0.3, 0.0], up=(0, -1, 0))
    origins, directions, _ = camera_rays(camera, pose, pixel_grid(80, 60) + jitter)
    t = nearest_triangle_hits(origins, directions, obj.world_mesh.to_trimesh().triangles)
    z = t * (directions @ invert(pose)[2, :3])
    real = np.where(np.arange(80) < 40, 0.0, np.median(z[np.isfinite(z)]))[None].repeat(60, 0)
    hits = obj.primary(camera, pose, real, jitter)
    expected = np.isfinite(t) & ((real.ravel() <= 0) | (z < real.ravel()))
    assert expected.any()
    np.testing.assert_array_equal(hits.mask.ravel(), expected)
    np.testing.assert_allclose(hits.position, origins[expected] + directions[expected] * t[expected, None], atol=1e-4)


def test_solid_voxelisation_has_the_sphere_volume_even_with_a_hole():
    sphere = trimesh.creation.icosphere(3, 0.1)
    holed = sphere.copy()
    holed.update_faces(np.arange(len(holed.faces)) != 0)  # one triangle removed: not watertight
    for mesh, open_edges in ((sphere, 0), (holed, 3)):
        obj = VirtualObject(TriangleMesh.from_trimesh(mesh), (0, 0, 0), volume_resolution=(40, 40, 40))
        volume = obj.volume
        measured = volume.occupancy.sum() * np.prod(volume.size)
        assert volume.boundary_edges == open_edges
        assert measured == pytest.approx(mesh.convex_hull.volume, rel=0.05)


def furnace(radiance: float = 1.0):
    cloud = box_room(0.03, uniform=radiance)
    grid = HashGrid.from_cloud(cloud, cell_size=0.01)
    centre = np.array([2.0, 0.6, 2.5])
    impostor = DistanceImpostor.build(grid, centre, 128)
    return cloud, impostor, centre


def test_material_estimation_recovers_albedo_in_a_white_furnace():
    cloud, impostor, _ = furnace(2.0)
    rng = np.random.default_rng(0)
    count = 200
    positions = np.column_stack([rng.uniform(0.5, 3.5, count), np.zeros(count), rng.uniform(0.5, 4.5, count)])
    normals = np.tile([0.0, 1.0, 0.0], (count, 1))
    albedo = rng.uniform(0.1, 0.9, (count, 3))
    # cones leak a little through coarse voxels, rays on the impostor do not
    for query, tolerance in ((ImpostorTracer(impostor), 0.01), (VoxelConeTracer(SceneVolume.build(cloud, 128)), 0.06)):
        rho = estimate_reflectance(positions, normals, albedo * 2.0, query, 64)
        np.testing.assert_allclose(rho, albedo, rtol=tolerance)


def test_lane_streams_are_independent_of_their_neighbours_and_of_the_next_seed():
    """Neighbouring lanes' first numbers, as pairs, fill the unit square uniformly (chi^2 of a
    10 x 10 histogram of 50k pairs), and seeds 5 and 6 give uncorrelated numbers (each of the
    first four draws, within 4.5 standard errors over 100k lanes). PCG32 seeded with the seed as
    state and the lane as stream fails both (chi^2 204, correlation -0.026)."""
    lanes = 100_000
    draws = {seed: np.stack([np.asarray(rng.next_float32()) for rng in [lane_rng(lanes, seed)] for _ in range(4)])
             for seed in (5, 6)}
    counts, _, _ = np.histogram2d(draws[5][0, 0::2], draws[5][0, 1::2], bins=10, range=[[0, 1], [0, 1]])
    assert stats.chisquare(counts.ravel()).pvalue > 1e-3
    for k in range(4):
        assert abs(np.corrcoef(draws[5][k], draws[6][k])[0, 1]) < 4.5 / np.sqrt(lanes)


@pytest.mark.parametrize("horizon", [None, 1.0, 0.5])
def test_surface_cones_stay_above_the_horizon(horizon):
    """A cone's half-angle (from its solid angle, 2 pi (1 - cos h)) never exceeds ``horizon``
    times its elevation above the tangent plane, and cones well above it (all cones, without a
    horizon) keep the filtered importance sampling aperture 1 / (N pdf), pdf = cos(theta) / pi."""
    rng = np.random.default_rng(3)
    normals = rng.normal(size=(50, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    samples = 16
    directions, solid_angle = surface_cone(device_arrays.vectors(np.repeat(normals, samples, axis=0)),
                                           lane_rng(50 * samples, 4), samples, horizon)
    w, omega = np.asarray(directions).T, np.asarray(solid_angle)
    cosine = np.sum(w * np.repeat(normals, samples, axis=0), axis=1)
    elevation = np.arcsin(np.clip(cosine, 0.0, 1.0))
    half_angle = np.arccos(1.0 - omega / (2.0 * np.pi))
    fis = np.pi / (samples * np.maximum(cosine, 1e-6))
    if horizon is None:
        np.testing.assert_allclose(omega, fis, rtol=1e-4)
        return
    assert np.all(half_angle <= horizon * elevation + 1e-4)
    open_ = np.arccos(np.clip(1.0 - fis / (2.0 * np.pi), -1.0, 1.0)) < horizon * elevation - 1e-3
    assert open_.mean() > 0.5
    np.testing.assert_allclose(omega[open_], fis[open_], rtol=1e-4)


def test_convex_object_in_a_white_furnace_reflects_its_albedo():
    _, impostor, centre = furnace(1.0)
    obj = VirtualObject(sphere_mesh(0.2), centre - [0, 0.2, 0], material=ObjectMaterial("lambert", (0.6, 0.5, 0.4)))
    rng = np.random.default_rng(1)
    normal = rng.normal(size=(300, 3))
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    hits = PrimaryHits(np.ones(300, bool), obj.centre + 0.2 * normal, normal, normal)
    for self_shadow in ("none", "visibility"):
        radiance = shade_object(obj, hits, EnvironmentMapQuery(impostor), 64, self_shadow)
        # a convex object never shadows itself: any darkening is self-intersection acne
        np.testing.assert_allclose(radiance.mean(axis=0), [0.6, 0.5, 0.4], rtol=0.05)


def test_a_march_reports_the_surface_it_touches():
    """Rays marched at a sphere of one albedo touch it within a voxel of its surface, with its
    outward normal and its albedo (the occupancy-weighted albedo over the occupancy, both read
    alike: reading the albedo of the nearest voxel over the trilinear occupancy made it up to
    twice the material's)."""
    mi = mitsuba()
    albedo, radius = np.array([0.6, 0.5, 0.4]), 0.2
    obj = VirtualObject(sphere_mesh(radius), (0, 0, 0), material=ObjectMaterial("lambert", tuple(albedo)),
                        volume_resolution=(32, 32, 32))
    rng = np.random.default_rng(2)
    directions = rng.normal(size=(4096, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    targets = obj.centre + rng.uniform(-0.5, 0.5, (4096, 3)) * radius
    origins = targets - directions
    hit = obj.volume.march(device_arrays.points(origins), device_arrays.vectors(directions), mi.Float(0.0))
    touched = np.asarray(hit.transmittance) < 0.5
    position, normal = device_arrays.host(hit.position)[touched], device_arrays.host(hit.normal)[touched]
    assert touched.mean() > 0.9
    np.testing.assert_allclose(device_arrays.host(hit.albedo)[touched], np.tile(albedo, (touched.sum(), 1)), rtol=1e-3)
    outward = (position - obj.centre) / np.linalg.norm(position - obj.centre, axis=1, keepdims=True)
    assert np.abs(np.linalg.norm(position - obj.centre, axis=1) - radius).max() < 2 * obj.volume.voxel
    assert np.median(np.sum(normal * outward, axis=1)) > 0.95


@pytest.mark.parametrize("cone", [0.0, 0.02])
def test_stepping_over_empty_blocks_changes_no_march(cone):
    """A march that steps over the blocks no occupancy reaches gives what one stepping through
    them does (the volume's blocks all marked occupied), for rays and for cones (which step over
    nothing once they read coarser levels), from outside the box and from inside it."""
    mi = mitsuba()
    obj = VirtualObject(sphere_mesh(0.2), (0, 0, 0), volume_resolution=(32, 32, 32))
    rng = np.random.default_rng(8)
    directions = rng.normal(size=(4096, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    origins = obj.centre + rng.uniform(-0.35, 0.35, (4096, 3))
    origins[:2048] -= directions[:2048] * 0.6
    stepped = obj.volume.march(device_arrays.points(origins), device_arrays.vectors(directions), mi.Float(cone))
    blocks, shape = obj.volume._occupied_blocks()
    assert 0.1 < np.mean(np.asarray(blocks)) < 0.9  # the sphere's box has empty corners to step over
    full = copy.copy(obj.volume)
    full._blocks = (mi.Float(np.ones(int(np.prod(shape)), np.float32)), shape)
    marched = full.march(device_arrays.points(origins), device_arrays.vectors(directions), mi.Float(cone))
    touched = np.asarray(marched.transmittance) < 1.0
    assert 0.2 < touched.mean() < 0.9
    np.testing.assert_allclose(np.asarray(stepped.transmittance), np.asarray(marched.transmittance), atol=1e-4)
    for name in ("position", "normal", "albedo"):
        np.testing.assert_allclose(device_arrays.host(getattr(stepped, name))[touched],
                                   device_arrays.host(getattr(marched, name))[touched], atol=1e-4)


def black_sphere_over_floor(height: float, radius: float):
    cloud, impostor, _ = furnace(1.0)
    floor_point = np.array([2.0, 0.0, 2.5])
    obj = VirtualObject(sphere_mesh(radius), floor_point + [0, height - radius, 0],
                        material=ObjectMaterial("lambert", (0.0, 0.0, 0.0)), volume_resolution=(48, 48, 48))
    return impostor, obj, floor_point


def test_differential_shadow_of_a_sphere_matches_its_view_factor():
    """A black sphere of radius r centred h above a floor point under uniform light L hides the
    fraction (r / h)^2 of the cosine-weighted hemisphere: Delta L = -rho L (r / h)^2 (h less the
    1 cm the rays start above the floor)."""
    height, radius, offset = 0.5, 0.2, 0.01
    impostor, obj, floor_point = black_sphere_over_floor(height, radius)
    expected = -0.5 * (radius / (height - offset)) ** 2
    for samples, count in ((16, 4096), (1024, 64)):  # wide cones (the med preset) and narrow ones
        positions = np.tile(floor_point, (count, 1))
        normals = np.tile([0.0, 1.0, 0.0], (count, 1))
        plan = DifferentialPlan.draw(positions, normals, obj.volume, samples, samples, seed=5, offset=offset)
        delta = plan.trace(np.full((count, 3), 0.5), obj.volume, ImpostorTracer(impostor), seed=6)
        assert delta[:, 0].mean() == pytest.approx(expected, rel=0.05)


def split_furnace():
    """The white furnace (radiance 1) with walls facing inwards, split at a quarter of its
    radiance (:class:`ExtractedLights`): (lights, the room's tracer, the dimmed room's tracer)."""
    from arlight.nei.lights.sampled_lights import ExtractedLights

    cloud = box_room(0.03, uniform=1.0)
    walls = np.isclose(cloud.positions, 0.0, atol=1e-6) | np.isclose(cloud.positions, ROOM, atol=1e-6)
    inward = np.where(np.isclose(cloud.positions, 0.0, atol=1e-6), 1.0, -1.0) * walls
    cloud = PointCloud(cloud.positions, inward.astype(np.float32), cloud.radiance, cloud.confidence)
    lights, dimmed = ExtractedLights.split(cloud, threshold=0.25)
    centre = np.array([2.0, 0.6, 2.5])

    def tracer(c):
        return ImpostorTracer(DistanceImpostor.build(HashGrid.from_cloud(c, cell_size=0.01), centre, 128))

    return lights, tracer(cloud), tracer(dimmed), dimmed


def test_extracted_lights_and_the_dimmed_room_keep_the_shadow_of_a_sphere():
    """The white furnace split at a quarter of its radiance: the cones read a room of 1/4 and
    the shadow rays to the lights hold the other 3/4, so each gives its share of the view
    factor's shadow (see the test above) and together the whole."""
    from arlight.nei.lights.sampled_lights import DeviceLights, LightShadowPlan

    height, radius, offset = 0.5, 0.2, 0.01
    lights, full, hidden, dimmed = split_furnace()
    np.testing.assert_allclose(dimmed.radiance, 0.25, rtol=1e-5)  # grey stays grey
    assert len(lights) == len(dimmed) and np.allclose(lights.radiance, 0.75, rtol=1e-5)
    area = 2 * (ROOM[0] * ROOM[1] + ROOM[1] * ROOM[2] + ROOM[0] * ROOM[2])
    assert lights.area.sum() == pytest.approx(area, rel=0.1)  # the density's areas cover the walls
    _, obj, floor_point = black_sphere_over_floor(height, radius)
    count = 16384
    positions, normals = np.tile(floor_point, (count, 1)), np.tile([0.0, 1.0, 0.0], (count, 1))
    rho = np.full((count, 3), 0.5)
    expected = -0.5 * (radius / (height - offset)) ** 2
    plan = DifferentialPlan.draw(positions, normals, obj.volume, 16, 16, seed=5, offset=offset)
    cones = plan.trace(rho, obj.volume, full, seed=6, hidden=hidden)[:, 0]
    device_lights = DeviceLights(lights)
    shadow = LightShadowPlan.draw(positions, normals, device_lights, obj.volume, 16, seed=7, offset=offset)
    rays = shadow.trace(rho, device_lights, obj.volume, hidden)[:, 0]
    assert shadow.hits.sum() > 1000  # enough rays met the sphere's box for the figure below
    for estimate, share in ((cones, 0.25), (rays, 0.75), (cones + rays, 1.0)):
        error = estimate.std() / np.sqrt(count)
        assert abs(estimate.mean() - share * expected) < 4 * error + 0.05 * share * abs(expected)


@pytest.mark.parametrize("material", [ObjectMaterial("lambert", (0.6, 0.5, 0.4)),
                                      ObjectMaterial("phong", (0.3, 0.2, 0.1), specular=0.5, exponent=40.0)])
def test_an_object_lit_by_lights_sampled_apart_reflects_what_the_whole_furnace_gives(material):
    """The split furnace: cones into the dimmed room (1/4) plus shadow rays to the lights (3/4)
    shade a sphere's top as the whole furnace does, its directional albedo, with and without the
    self-shadow march (a convex object never shadows itself)."""
    from arlight.nei.lights.sampled_lights import DeviceLights, SampledLights

    lights, full, hidden, _ = split_furnace()
    sampled = SampledLights(DeviceLights(lights), hidden, full)
    centre = np.array([2.0, 0.6, 2.5])
    obj = VirtualObject(sphere_mesh(0.2), centre - [0, 0.2, 0], material=material)
    pixels = 8000
    normal = np.tile([0.0, 1.0, 0.0], (pixels, 1))
    hits = PrimaryHits(np.ones(pixels, bool), np.tile(obj.centre + [0.0, 0.2, 0.0], (pixels, 1)), normal, normal)
    expected = directional_albedo_at_normal_incidence(reference_brdf(material))
    for self_shadow in ("none", "visibility"):
        radiance = shade_object(obj, hits, full, 16, self_shadow, seed=3, lights=sampled).mean(axis=0)
        np.testing.assert_allclose(radiance, expected, rtol=0.05)



def test_more_shadow_rays_per_object_pixel_keep_its_radiance_and_lower_its_noise():
    """The sphere's top in the split furnace, 16 BRDF samples a pixel: 64 shadow rays to the
    lights instead of one per BRDF sample give the same mean, the directional albedo, and
    spread less from pixel to pixel (the lights hold 3/4 of the furnace's light)."""
    from arlight.nei.lights.sampled_lights import DeviceLights, SampledLights

    lights, full, hidden, _ = split_furnace()
    sampled = SampledLights(DeviceLights(lights), hidden, full)
    material = ObjectMaterial("lambert", (0.6, 0.5, 0.4))
    obj = VirtualObject(sphere_mesh(0.2), np.array([2.0, 0.4, 2.5]), material=material)
    pixels = 8000
    normal = np.tile([0.0, 1.0, 0.0], (pixels, 1))
    hits = PrimaryHits(np.ones(pixels, bool), np.tile(obj.centre + [0.0, 0.2, 0.0], (pixels, 1)), normal, normal)
    spread = {}
    for light_samples in (0, 64):
        radiance = shade_object(obj, hits, full, 16, "visibility", seed=3, lights=sampled, light_samples=light_samples)
        np.testing.assert_allclose(radiance.mean(axis=0), directional_albedo_at_normal_incidence(reference_brdf(material)),
                                   rtol=0.05)
        spread[light_samples] = radiance[:, 0].std()
    assert spread[64] < 0.75 * spread[0]

def test_the_objects_bounce_with_lights_sampled_apart_is_shaded_by_its_own_body():
    """The parallel plates of the test below in the split furnace: the lights' shadow rays from
    the lower plate's inner face pass through the upper plate as its cones do, so the bounce
    still keeps albedo L (1 - F), and the outer face albedo times the dimmed room's 1/4 plus the
    irradiance / pi of every light summed in NumPy (nothing hides them from it: the room is
    convex and the plates above), which the density's areas make 3.7 % more than 3/4."""
    from arlight.nei.lights.sampled_lights import DeviceLights, SampledLights

    lights, full, hidden, _ = split_furnace()
    sampled = SampledLights(DeviceLights(lights), hidden, full)
    obj, bottom, centre, view_factor = parallel_plates()
    # one light a lane drawn by power over the whole room is a noisy estimate of a point's
    # irradiance: on the outer face, which only the lights below it reach, 7.9 relative standard
    # deviation a lane, 0.8 % for the mean of 2^20 lanes
    lanes = 1 << 20
    inner = plate_bounce(obj, full, np.array([centre[0], bottom + 0.03, centre[2]]), np.array([0, 1.0, 0]), sampled,
                         lanes)
    outer_point, down = np.array([centre[0], bottom, centre[2]]), np.array([0, -1.0, 0])
    outer = plate_bounce(obj, full, outer_point, down, sampled, lanes)
    to_light = lights.positions - (outer_point + down * obj.volume.voxel)
    distance = np.linalg.norm(to_light, axis=1)
    cosines = np.maximum(to_light @ down / distance, 0.0) * np.abs(np.sum(lights.normals * to_light, axis=1)) / distance
    irradiance = np.sum(lights.radiance[:, 0] * lights.area * cosines / distance**2)
    assert inner[0] == pytest.approx(0.5 * (1 - view_factor), rel=0.08)
    assert outer[0] == pytest.approx(0.5 * (0.25 + irradiance / np.pi), rel=0.025)


def test_lights_drawn_towards_a_focus_keep_the_irradiance_and_lower_its_noise():
    """A point 4 cm above the split furnace's floor, facing it: its lights' irradiance from one
    light a lane, drawn by power, by power over max(d^2, r^2) around the point (r = 10 cm), or
    half and half, against the sum over every light in NumPy; the focused and the mixed draws'
    lanes spread at most half as much (the floor's lights under the point dominate and power
    alone rarely draws them)."""
    from arlight.nei.lights.sampled_lights import DeviceLights

    lights, _, hidden, _ = split_furnace()
    point, down = np.array([2.0, 0.04, 2.5]), np.array([0.0, -1.0, 0.0])
    to_light = lights.positions - point
    distance = np.linalg.norm(to_light, axis=1)
    cosines = np.maximum(to_light @ down / distance, 0.0) * np.abs(np.sum(lights.normals * to_light, axis=1)) / distance
    exact = np.sum(lights.radiance[:, 0] * lights.area * cosines / distance**2)
    lanes = 1 << 20
    origins, normals = device_arrays.points(np.tile(point, (lanes, 1))), device_arrays.vectors(np.tile(down, (lanes, 1)))
    spread = {}
    for name, focus, share in (("power", None, 1.0), ("focus", (point, 0.1), 1.0), ("mixture", (point, 0.1), 0.5)):
        device = DeviceLights(lights, focus, share)
        received = device.drawn(origins, normals, lane_rng(lanes, 5).next_uint32(), hidden).received
        values = device_arrays.host(received)[:, 0]
        assert values.mean() == pytest.approx(exact, rel=4 * values.std() / np.sqrt(lanes) / exact + 0.01)
        spread[name] = values.std()
    assert spread["focus"] < 0.5 * spread["power"]
    assert spread["mixture"] < 0.5 * spread["power"]  # half the draws focused: at most twice the focus's variance
    # the same lights drawn otherwise share their device positions and draw as if made afresh
    by_power = DeviceLights(lights)
    focused = by_power.drawn_otherwise((point, 0.1), 0.5)
    fresh = DeviceLights(lights, (point, 0.1), 0.5)
    assert focused.positions is by_power.positions and focused.normals is by_power.normals
    np.testing.assert_array_equal(focused.table.pmf(), fresh.table.pmf())
    np.testing.assert_array_equal(device_arrays.host(focused.weight), device_arrays.host(fresh.weight))
    assert not np.array_equal(by_power.table.pmf(), fresh.table.pmf())


def test_sample_cache_keeps_the_mean_of_the_plain_estimator():
    impostor, obj, floor_point = black_sphere_over_floor(0.6, 0.2)
    positions = np.tile(floor_point + [0.3, 0, 0], (4000, 1))
    normals = np.tile([0.0, 1.0, 0.0], (4000, 1))
    rho = np.full((4000, 3), 0.5)
    environment = ImpostorTracer(impostor)
    estimates = {}
    for cache in (2, 16):
        plan = DifferentialPlan.draw(positions, normals, obj.volume, 16, cache, seed=11)
        estimates[cache] = plan.trace(rho, obj.volume, environment, seed=12)[:, 0]
        if cache == 2:
            assert plan.hits.max() > 2  # the cache really drops samples
    cached, plain = estimates[2], estimates[16]
    error = np.sqrt(cached.var() / len(cached) + plain.var() / len(plain))
    assert abs(cached.mean() - plain.mean()) < 4 * error
    assert plain.mean() < -0.01  # a real shadow, not two zeros
    assert cached.var() > plain.var()  # fewer traced samples: noisier, not biased


def test_device_round_trip():
    mi = mitsuba()
    values = np.arange(12, dtype=np.float64).reshape(4, 3)
    np.testing.assert_array_equal(device_arrays.host(device_arrays.points(values)), values)
    assert isinstance(device_arrays.floats(np.ones(3)), mi.Float)


def directional_albedo_at_normal_incidence(reflectance) -> np.ndarray:
    """Integral of f cos over the hemisphere for wo = n, by a midpoint rule in (cos theta, phi)."""
    cos_theta, phi = np.meshgrid((np.arange(400) + 0.5) / 400, (np.arange(200) + 0.5) / 200 * 2 * np.pi,
                                 indexing="ij")
    sin_theta = np.sqrt(1 - cos_theta**2)
    wi = np.stack([sin_theta * np.cos(phi), sin_theta * np.sin(phi), cos_theta], -1).reshape(-1, 3)
    wo = np.tile([0.0, 0.0, 1.0], (len(wi), 1))
    values = reflectance.eval(wi, wo) * wi[:, 2:3]
    return values.mean(axis=0) * 2 * np.pi  # d omega = d cos theta d phi over [0, 1] x [0, 2 pi]


@pytest.mark.parametrize("material", [ObjectMaterial("phong", (0.3, 0.2, 0.1), specular=0.5, exponent=40.0),
                                      ObjectMaterial("metal", exponent=60.0)])
def test_glossy_objects_in_a_white_furnace_reflect_their_directional_albedo(material):
    _, impostor, centre = furnace(1.0)
    obj = VirtualObject(sphere_mesh(0.2), centre - [0, 0.2, 0], material=material)
    normal = np.tile([0.0, 1.0, 0.0], (400, 1))
    hits = PrimaryHits(np.ones(400, bool), np.tile(obj.centre + [0.0, 0.2, 0.0], (400, 1)), normal, normal)
    radiance = shade_object(obj, hits, EnvironmentMapQuery(impostor), 64, "none").mean(axis=0)
    np.testing.assert_allclose(radiance, directional_albedo_at_normal_incidence(reference_brdf(material)), rtol=0.03)


def plate_bounce(obj: VirtualObject, environment, point: np.ndarray, normal: np.ndarray, lights=None,
                 count: int = 8192):
    """Mean radiance of the object's diffuse bounce from ``count`` lanes at one surface point, the
    object's own volume shading it; ``environment`` a query (or an impostor to trace)."""
    from arlight.nei.object.bounce import diffuse_bounce
    from arlight.nei.object.volume import ObjectHit

    mi = mitsuba()
    hit = ObjectHit(mi.Float(np.zeros(count, np.float32)), mi.Float(np.zeros(count, np.float32)),
                    device_arrays.points(np.tile(point, (count, 1))), device_arrays.vectors(np.tile(normal, (count, 1))),
                    mi.Color3f(0.5, 0.5, 0.5))
    if isinstance(environment, DistanceImpostor):
        environment = ImpostorTracer(environment)
    return device_arrays.host(diffuse_bounce(hit, environment, obj.volume.voxel, 3, obj.volume, lights)).mean(axis=0)


def parallel_plates():
    """Two parallel square plates (half side b) a gap g = b apart, centred in the furnace room:
    (the object, the lower plate's bottom y, the room's centre, the view factor F =
    (4 / pi) A / sqrt(1 + A^2) atan(A / sqrt(1 + A^2)) between them, A = b / g = 1)."""
    centre = np.array([2.0, 0.6, 2.5])
    plates = trimesh.util.concatenate([trimesh.creation.box((0.4, 0.03, 0.4)),
                                       trimesh.creation.box((0.4, 0.03, 0.4)).apply_translation((0, 0.23, 0))])
    obj = VirtualObject(TriangleMesh.from_trimesh(plates), centre - [0, 0.2, 0], volume_resolution=(64, 64, 64),
                        material=ObjectMaterial("lambert", (0.5, 0.5, 0.5)))
    return obj, centre[1] - 0.2, centre, 4 / np.pi / np.sqrt(2) * np.arctan(1 / np.sqrt(2))


def test_the_objects_bounce_is_shaded_by_its_own_body():
    """Parallel plates in a white furnace (:func:`parallel_plates`): the lower plate's inner face
    sees its partner over the view factor F; its bounce keeps albedo L (1 - F). Its outer face
    sees only the room: albedo L (no self-shadowing acne)."""
    _, impostor, _ = furnace(1.0)
    obj, bottom, centre, view_factor = parallel_plates()
    inner = plate_bounce(obj, impostor, np.array([centre[0], bottom + 0.03, centre[2]]), np.array([0, 1.0, 0]))
    outer = plate_bounce(obj, impostor, np.array([centre[0], bottom, centre[2]]), np.array([0, -1.0, 0]))
    assert inner[0] == pytest.approx(0.5 * (1 - view_factor), rel=0.08)
    assert outer[0] == pytest.approx(0.5, rel=0.03)


def test_object_normals_face_the_camera_and_out_of_the_body_at_silhouettes():
    """A coarse sphere (80 triangles) with smooth vertex normals seen whole: near its silhouette
    some interpolated normals face away from the camera while their triangles face it. Every
    hit's normal faces the camera and points out of the sphere (a normal turned into the body
    put every self-shadow ray inside it and left the pixel black), and away from the silhouette
    the normals are the shading normals, the sphere's radial direction to 3 degrees."""
    obj = VirtualObject(sphere_mesh(0.3, 1), [0.0, 0.0, 0.0])
    camera = PinholeCamera(320, 240, 280.0, 280.0, 159.5, 119.5)
    pose = look_at((0.0, 0.3, 1.6), [0.0, 0.3, 0.0], up=(0, -1, 0))
    hits = obj.primary(camera, pose, np.zeros((240, 320)))
    centre = obj.world_mesh.centre
    outward = hits.position - centre
    outward /= np.linalg.norm(outward, axis=1, keepdims=True)
    assert len(hits.normal) > 5000
    assert (np.einsum("ij,ij->i", hits.normal, hits.to_camera) > 0).all()
    assert (np.einsum("ij,ij->i", hits.normal, outward) > 0.5).all()
    frontal = np.einsum("ij,ij->i", outward, hits.to_camera) > 0.3
    assert np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", hits.normal, outward)[frontal], -1, 1))).max() < 3.0
