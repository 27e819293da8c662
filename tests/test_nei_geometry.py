"""Normals, the hash grid, splatting and push-pull against analytic geometry and brute force."""

import numpy as np
import pytest

from arlight.core.cameras import PinholeCamera
from arlight.core.pose import look_at
from arlight.nei.acquisition.hash_grid import ORDER_CELL, HashGrid
from arlight.nei.acquisition.normals import NormalSettings, estimate_normals
from arlight.nei.acquisition.push_pull import push_pull
from arlight.nei.acquisition.splatting import splat

CAMERA = PinholeCamera(160, 120, 130.0, 130.0, 79.5, 59.5)


def plane_samples(rng, normal, point, count, noise=0.0):
    """Sparse samples (x, y, depth) of the plane n . (p - point) = 0 seen by CAMERA at the origin."""
    xy = rng.uniform([0, 0], [159, 119], (count, 2))
    rays = CAMERA.unproject(xy)
    rays /= rays[:, 2:3]
    t = np.dot(point, normal) / (rays @ normal)
    depth = t + noise * rng.standard_normal(count)
    return np.column_stack([xy, depth]).astype(np.float32), t


def angle_deg(a, b):
    return np.degrees(np.arccos(np.clip(np.abs(np.sum(a * b, 1)), 0, 1)))


def brute_force_normal(points, mask):
    """The thesis's fit written out: normal equations for n_z = 1, n_y = 1 and n_x = 1 solved by
    NumPy, keeping the case with the largest determinant."""
    p = points[mask] - points[mask].mean(0)
    best, normal = -1.0, None
    for axis in range(3):
        others = [a for a in range(3) if a != axis]
        matrix = p[:, others].T @ p[:, others]
        det = np.linalg.det(matrix)
        if det > best:
            solution = np.linalg.solve(matrix, -p[:, others].T @ p[:, axis])
            n = np.ones(3)
            n[others] = solution
            best, normal = det, n / np.linalg.norm(n)
    return normal


def test_kernel_matches_a_brute_force_fit(rng):
    samples = np.column_stack([rng.uniform(0, 159, 800), rng.uniform(0, 119, 800),
                               2.0 + 0.3 * np.sin(rng.uniform(0, 6, 800)) + 0.02 * rng.standard_normal(800)])
    settings = NormalSettings(radius=9.0, k=1000, max_depth_gap=0.25)
    result = estimate_normals(CAMERA, samples, settings)
    rays = CAMERA.unproject(samples[:, :2])
    points = rays / rays[:, 2:3] * samples[:, 2:3]
    for i in range(0, 800, 23):
        near = (np.linalg.norm(samples[:, :2] - samples[i, :2], axis=1) <= 9.0) & \
            (np.abs(samples[:, 2] - samples[i, 2]) <= 0.25)
        assert result.neighbours[i] == near.sum()
        if near.sum() >= 3 and result.valid[i]:
            assert abs(np.dot(result.normals[i], brute_force_normal(points, near))) > 0.9999


def test_planar_samples_give_exact_normals(rng):
    normal = np.array([0.2, -0.5, -0.84])
    normal /= np.linalg.norm(normal)
    samples, _ = plane_samples(rng, normal, np.array([0.0, 0.0, 2.5]), 2000)
    result = estimate_normals(CAMERA, samples, NormalSettings(radius=8))
    assert result.valid.mean() > 0.95
    assert np.percentile(angle_deg(result.normals[result.valid], normal[None]), 99) < 0.05


def test_distorted_camera_normals_and_undistorted_disks(rng):
    camera = PinholeCamera(160, 120, 130.0, 130.0, 79.5, 59.5, (-0.28, 0.09, 0.0012, -0.0008, -0.012))
    normal = np.array([0.2, -0.5, -0.84])
    normal /= np.linalg.norm(normal)
    xy = rng.uniform([0, 0], [159, 119], (2000, 2))
    rays = camera.unproject(xy)
    rays /= rays[:, 2:3]
    depth = np.dot([0.0, 0.0, 2.5], normal) / (rays @ normal)
    samples = np.column_stack([xy, depth]).astype(np.float32)
    settings = NormalSettings(radius=8, k=1000)
    result = estimate_normals(camera, samples, settings)
    assert result.valid.mean() > 0.95
    assert np.percentile(angle_deg(result.normals[result.valid], normal[None]), 99) < 0.05
    undistorted = rays[:, :2] * [camera.fx, camera.fy] + [camera.cx, camera.cy]  # the pinhole image
    for i in range(0, 2000, 97):
        near = (np.linalg.norm(undistorted - undistorted[i], axis=1) <= 8) & (np.abs(depth - depth[i]) <= 0.1)
        assert abs(int(result.neighbours[i]) - int(near.sum())) <= 1  # float32 ties at the rim


def test_isolated_samples_get_no_normal():
    samples = np.array([[10, 10, 2.0], [60, 60, 2.0], [61, 60, 2.0], [150, 110, 2.0]], np.float32)
    result = estimate_normals(CAMERA, samples, NormalSettings(radius=5))
    assert not result.valid.any() and np.isnan(result.normals).all()
    np.testing.assert_array_equal(result.neighbours, [1, 2, 2, 1])
    np.testing.assert_array_equal(result.depth, samples[:, 2])  # unrefined


def test_sparse_plane_normals_and_refined_depth(rng):
    normal = np.array([0.3, -0.8, -0.5])
    normal /= np.linalg.norm(normal)
    samples, true_depth = plane_samples(rng, normal, np.array([0.0, 0.4, 2.0]), 3000, noise=0.004)
    result = estimate_normals(CAMERA, samples, NormalSettings(radius=7))
    assert result.valid.mean() > 0.8  # a steep plane: the 0.1 m depth gate thins some neighbourhoods
    assert np.median(angle_deg(result.normals[result.valid], normal[None])) < 2.0
    assert np.all(np.sum(result.normals[result.valid] * [0, 0, 1], 1) < 0)  # facing the camera
    refined, raw = result.depth[result.valid] - true_depth[result.valid], samples[result.valid, 2] - true_depth[
        result.valid]
    assert np.std(refined) < 0.6 * np.std(raw)  # plane fitting removes depth noise


def test_depth_discontinuities_are_not_bridged(rng):
    near, near_depth = plane_samples(rng, np.array([0, 0, -1.0]), np.array([0, 0, 1.0]), 1500)
    far, _ = plane_samples(rng, np.array([0, 0, -1.0]), np.array([0, 0, 1.6]), 1500)
    left = near[:, 0] < 80
    samples = np.concatenate([near[left], far[~(far[:, 0] < 80)]])
    result = estimate_normals(CAMERA, samples, NormalSettings(radius=7))
    assert np.percentile(angle_deg(result.normals[result.valid], np.array([[0, 0, 1.0]])), 99) < 1.0


def test_hash_grid_replacement_keeps_each_sample_with_equal_probability():
    survivors = []
    for seed in range(300):
        grid = HashGrid(capacity=1024, seed=seed)
        for k in range(4):  # four samples in the same 5 mm cell
            grid.add(np.array([[0.001, 0.001, 0.001]], np.float32), np.zeros((1, 3), np.float32),
                     np.full((1, 3), float(k), np.float32), np.ones(1, np.float32))
        survivors.append(grid.cloud().radiance[0, 0])
    counts = np.bincount(np.asarray(survivors, int), minlength=4)
    assert len(grid) == 1 and counts.min() > 45  # about 75 each: reservoir sampling


def test_samples_in_front_of_the_depth_image_are_removed():
    grid = HashGrid(capacity=1 << 16)
    pose = look_at([0, 0, 0], [0, 0, 1], up=(0, -1, 0))
    points = np.array([[0, 0, 1.0], [0.1, 0, 2.0], [0, 0.1, 3.2]], np.float32)
    grid.add(points, np.zeros_like(points), np.ones_like(points), np.ones(3, np.float32))
    depth = np.full((120, 160), 3.0, np.float32)
    removed = grid.remove_in_front(CAMERA, pose, depth, margin=0.05)
    assert removed == 2 and len(grid) == 1
    np.testing.assert_allclose(grid.cloud().positions, points[2:])


@pytest.mark.parametrize("spatially_ordered", [False, True])
def test_splat_keeps_the_nearest_surface(rng, spatially_ordered):
    grid = HashGrid(capacity=1 << 18)
    pose = look_at([0, 0, 0], [0, 0, 1], up=(0, -1, 0))  # the camera frame is the world frame here
    for z, value in ((2.0, 0.2), (3.0, 0.9)):
        n = 40000
        xy = rng.uniform(-1.5, 1.5, (n, 2)) * z / 2
        points = np.column_stack([xy, np.full(n, z)]).astype(np.float32)
        grid.add(points, np.tile([0, 0, -1.0], (n, 1)).astype(np.float32), np.full((n, 3), value, np.float32),
                 np.ones(n, np.float32))
    stored = grid.cloud()  # what survived the probabilistic hash grid
    layers = {}
    for z in (2.0, 3.0):
        pixels, _ = CAMERA.project(stored.positions[np.isclose(stored.positions[:, 2], z)])
        pixels = np.round(pixels).astype(int)
        inside = (pixels >= 0).all(1) & (pixels[:, 0] < 160) & (pixels[:, 1] < 120)
        layers[z] = pixels[inside]
    buffer = splat(CAMERA, pose, grid.samples(spatially_ordered))
    near = np.zeros((120, 160), bool)
    near[layers[2.0][:, 1], layers[2.0][:, 0]] = True
    np.testing.assert_allclose(buffer.depth[near], 2.0, atol=1e-5)  # the far layer never wins over the near
    np.testing.assert_allclose(buffer.radiance[near], 0.2, atol=1e-6)
    only_far = buffer.coverage & ~near
    assert only_far.any()
    np.testing.assert_allclose(buffer.depth[only_far], 3.0, atol=1e-5)
    assert not buffer.coverage[~near & ~np.isin(np.arange(120 * 160).reshape(120, 160),
                                                 layers[3.0][:, 1] * 160 + layers[3.0][:, 0])].any()


def test_splat_sums_do_not_depend_on_the_samples_order(rng):
    """Many samples of random radiance per pixel, splatted in two orders: the same buffer to the
    bit (the threads' float adds gave sums that differed in their last bits from run to run), and
    each pixel's mean radiance that of its samples (fixed point, within 1e-7)."""
    from arlight.core import device_arrays
    from arlight.nei.acquisition.hash_grid import GridSamples

    pose = look_at([0, 0, 0], [0, 0, 1], up=(0, -1, 0))
    n = 200_000
    points = np.column_stack([rng.uniform(-0.2, 0.2, (n, 2)), np.full(n, 2.0)])
    normals = np.tile([0.0, 0.0, -1.0], (n, 1))
    radiance = rng.uniform(0.0, 50.0, (n, 3)) ** 2 / 50.0  # HDR: most dim, a few bright

    def buffer(order):
        return splat(CAMERA, pose, GridSamples(device_arrays.points(points[order]), device_arrays.vectors(normals[order]),
                                               device_arrays.vectors(radiance[order]), 0.005))

    first, second = buffer(np.arange(n)), buffer(rng.permutation(n))
    np.testing.assert_array_equal(first.radiance, second.radiance)
    np.testing.assert_array_equal(first.normal, second.normal)
    pixels, _ = CAMERA.project(points)
    index = np.round(pixels[:, 1]).astype(int) * 160 + np.round(pixels[:, 0]).astype(int)
    counts = np.bincount(index, minlength=160 * 120)
    mean = np.stack([np.bincount(index, radiance[:, c], minlength=160 * 120) for c in range(3)], axis=1)
    seen = counts > 0
    np.testing.assert_allclose(first.radiance.reshape(-1, 3)[seen], (mean[seen] / counts[seen, None]), rtol=1e-6)


def test_grid_samples_follow_changes_in_either_order(rng):
    """The compacted samples are cached, but an addition or removal shows in them; spatial
    ordering permutes the same samples so that each ORDER_CELL cell's are contiguous."""
    grid = HashGrid(capacity=1 << 16)
    points = rng.uniform(-1, 1, (500, 3)).astype(np.float32)
    grid.add(points[:300], points[:300], points[:300], np.ones(300, np.float32))

    def rows(ordered):
        return np.asarray(grid.samples(ordered).positions).T

    def as_set(array):
        return array[np.lexsort(array.T)]

    first = rows(False)
    assert len(first) == len(grid)
    np.testing.assert_array_equal(as_set(rows(True)), as_set(first))
    cells = np.floor((rows(True) - rows(True).min(axis=0)) / ORDER_CELL).astype(int)
    runs = 1 + np.count_nonzero(np.any(np.diff(cells, axis=0) != 0, axis=1))
    assert runs == len(np.unique(cells, axis=0))  # each cell one contiguous run
    grid.add(points[300:], points[300:], points[300:], np.ones(200, np.float32))
    assert len(rows(True)) == len(rows(False)) == len(grid) > len(first)
    pose = look_at([0, 0, -5], [0, 0, 0], up=(0, -1, 0))
    removed = grid.remove_in_front(CAMERA, pose, np.full((120, 160), 5.0, np.float32), margin=0.05)
    assert removed > 0 and len(rows(True)) == len(grid)


def test_push_pull_fills_holes_from_neighbours(rng):
    values = np.full((37, 53, 2), [0.3, 2.0], np.float32)
    weights = (rng.uniform(size=(37, 53)) > 0.7).astype(np.float32)
    filled, filled_w = push_pull(values * weights[..., None], weights)
    np.testing.assert_allclose(filled, values, atol=1e-5)  # a constant stays constant
    assert filled_w.min() > 0
    ramp = np.linspace(0, 1, 53, dtype=np.float32)[None, :, None].repeat(37, 0)
    mask = np.ones((37, 53), np.float32)
    mask[10:20, 20:30] = 0
    filled, _ = push_pull(ramp, mask)
    assert np.abs(filled[10:20, 20:30, 0] - ramp[10:20, 20:30, 0]).max() < 0.1
    np.testing.assert_array_equal(filled[mask > 0], ramp[mask > 0])


def test_a_clipped_colour_is_a_lower_bound_in_the_hash_grid():
    def stored(*samples):
        grid = HashGrid(capacity=1024, seed=0)
        for value, clipped in samples:
            grid.add(np.array([[0.001, 0.001, 0.001]], np.float32), np.zeros((1, 3), np.float32),
                     np.full((1, 3), value, np.float32), np.ones(1, np.float32), np.array([clipped]))
        cloud = grid.cloud()
        # the stored cloud says which colour is a bound, and a grid made from it keeps that
        again = HashGrid.from_cloud(cloud).cloud()
        assert again.clipped[0] == cloud.clipped[0]
        return float(cloud.radiance[0, 0]), bool(cloud.clipped[0])

    assert stored((5.0, False), (1.0, True), (2.0, True)) == (5.0, False)  # clipped never replaces unclipped
    assert stored((1.0, True), (3.0, True), (2.0, True)) == (3.0, True)  # the brightest bound stays
    assert stored((3.0, True), (2.5, False)) == (2.5, False)  # an unclipped colour replaces a bound


def test_the_frames_own_depth_places_the_surface_where_it_measured_one():
    """SplatBuffer.surface with a measured depth: the measured z where it has one, the splatted
    z elsewhere, both on the pixels' rays (backproject_depth, moved by the pose, as reference)."""
    from arlight.core.cameras import backproject_depth, pixel_grid
    from arlight.nei.acquisition.splatting import SplatBuffer

    camera = PinholeCamera(8, 6, 7.0, 7.0, 3.5, 2.5)
    pose = look_at(np.array([1.0, 1.5, 2.0]), np.array([0.0, 0.5, -1.0]))
    splatted = np.full((6, 8), 2.0, np.float32)
    measured = np.zeros((6, 8), np.float32)
    measured[:, :4] = 1.5
    normal = np.tile(np.float32([0, 0, 1]), (6, 8, 1))
    buffer = SplatBuffer(splatted, normal, np.zeros((6, 8, 3), np.float32), np.ones((6, 8), bool))
    rays = camera.unproject(pixel_grid(8, 6))
    positions, _, _ = buffer.surface(pose, rays, measured)
    expected_z = np.where(measured > 0, measured, splatted)
    expected = backproject_depth(camera, expected_z).reshape(-1, 3) @ pose[:3, :3].T + pose[:3, 3]
    assert np.allclose(positions, expected, atol=1e-5)
    unchanged, _, _ = buffer.surface(pose, rays)
    expected = backproject_depth(camera, splatted).reshape(-1, 3) @ pose[:3, :3].T + pose[:3, 3]
    assert np.allclose(unchanged, expected, atol=1e-5)
