"""Normal estimation from sparse or dense depth (thesis section 7.3, figures 7.4 and 7.5).

Every depth sample spans a disk of ``radius`` pixels; a sample's neighbourhood is the set of up
to ``k`` samples whose disks cover it. Samples farther than ``max_depth_gap`` (0.1 m) in depth
from the sample itself (its own nearest sample) are discarded. The plane through the
neighbourhood's mean is fitted by the normal equations for the three cases n_z = 1, n_y = 1,
n_x = 1, solved by Cramer's rule, keeping the case with the largest determinant; fewer than three
samples or a determinant that is small against the spread give no normal. The view ray through
the sample's pixel meets the plane at the refined depth. Dense depth is the special case of one
sample per pixel.

The thesis rasterises the disks into per-pixel lists on the GPU. Here the samples are binned on
the host into a grid of cells one radius wide (:func:`bin_samples`, the "nearest neighbours"
step), and one Dr.Jit kernel (:func:`fit_normals`) visits each sample's 3x3 cells, accumulates
the moments of the samples within the radius and solves for the plane.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from arlight.core import device_arrays
from arlight.core.backend import mitsuba
from arlight.core.cameras import PinholeCamera


@dataclass(frozen=True)
class NormalSettings:
    """radius: disk radius in pixels (device specific: sparse Tango-like depth at 320x240 wants
    about 10, dense depth sampled every 2nd pixel about 4.5); k: the most samples a neighbourhood
    takes (in the order of the cells visited); max_depth_gap: metres; min_condition: the smallest
    accepted determinant relative to the square of the neighbourhood's spread."""

    radius: float = 10.0
    k: int = 64
    max_depth_gap: float = 0.1
    min_condition: float = 1e-3


@dataclass
class NormalResult:
    """normals: (N, 3) unit camera-space normals facing the camera (NaN where none was found);
    depth: (N,) refined depth in metres (the input depth where no normal was found);
    neighbours: (N,) number of samples used (k-hat); valid: (N,) bool."""

    normals: np.ndarray
    depth: np.ndarray
    neighbours: np.ndarray
    valid: np.ndarray


@dataclass
class SampleBins:
    """Samples sorted by grid cell, as device arrays: image positions, camera-space points and
    depths; ``starts`` (cells + 1) the first sorted index of each cell; ``order`` (N,) the sorted
    position of each input sample; grid size in cells."""

    xy: object
    points: object
    depth: object
    starts: object
    order: np.ndarray
    grid: tuple[int, int]
    count: int


def _bucket(n: int) -> int:
    """Lanes for n samples: a multiple of 1024, at least 2048, so that a capture's frames fall
    into a few sizes, each with its own frozen kernel (:func:`fit_normals`)."""
    return int(np.ceil(max(n, 2048) / 1024) * 1024)


def bin_samples(camera: PinholeCamera, samples: np.ndarray, settings: NormalSettings) -> SampleBins:
    """Back-project samples (N, 3) rows (x pixel, y pixel, depth metres) and sort them into cells."""
    mi = mitsuba()
    samples = np.asarray(samples, np.float32)
    xy, depth = samples[:, :2], samples[:, 2]
    if camera.is_distorted:
        rays = camera.unproject(xy.astype(np.float64))
        points = (rays / rays[:, 2:3] * depth[:, None]).astype(np.float32)
    else:  # the pinhole's own inverse, without normalising rays only to divide by z again
        points = np.stack([(xy[:, 0] - camera.cx) / camera.fx * depth, (xy[:, 1] - camera.cy) / camera.fy * depth,
                           depth], axis=1).astype(np.float32)
    width = int(np.ceil(camera.width / settings.radius)) + 1
    height = int(np.ceil(camera.height / settings.radius)) + 1
    cell = (np.clip((xy[:, 1] / settings.radius).astype(np.int64), 0, height - 1) * width
            + np.clip((xy[:, 0] / settings.radius).astype(np.int64), 0, width - 1))
    # a stable sort of 16-bit keys is NumPy's radix sort, several times faster than on int64
    order = np.argsort(cell.astype(np.uint16) if width * height <= 1 << 16 else cell, kind="stable")
    starts = np.searchsorted(cell[order], np.arange(width * height + 1)).astype(np.uint32)
    return SampleBins(mi.Point2f(*xy[order].T), mi.Point3f(*points[order].T), mi.Float(depth[order]),
                      mi.UInt32(starts), order, (width, height), len(samples))


def _plane_kernel(xy, points, depth, starts, lane, active, width: int, height: int, radius: float, gap: float,
                  k: float, min_condition: float):
    """The device part of :func:`fit_normals`: (normal, valid, count, refined depth) per lane;
    lanes not ``active`` (padding) skip the neighbour loop."""
    mi = mitsuba()
    import drjit as dr

    own_xy = dr.gather(mi.Point2f, xy, lane)
    own = dr.gather(mi.Point3f, points, lane)
    own_depth = dr.gather(mi.Float, depth, lane)
    cell_x = mi.Int32(dr.clip(dr.floor(own_xy.x / radius), 0, width - 1))
    cell_y = mi.Int32(dr.clip(dr.floor(own_xy.y / radius), 0, height - 1))
    moments = [dr.zeros(mi.Float, dr.width(lane)) for _ in range(10)]  # count, sum d, sum d d^T; d = q - own

    def body(j, end, count, x, y, z, xx, xy_, xz, yy, yz, zz):
        near = (dr.squared_norm(dr.gather(mi.Point2f, xy, j) - own_xy) <= radius * radius) & \
            (dr.abs(dr.gather(mi.Float, depth, j) - own_depth) <= gap) & (count < k)
        w = dr.select(near, 1.0, 0.0)
        d = dr.gather(mi.Point3f, points, j) - own
        return (j + 1, end, count + w, x + w * d.x, y + w * d.y, z + w * d.z, xx + w * d.x * d.x,
                xy_ + w * d.x * d.y, xz + w * d.x * d.z, yy + w * d.y * d.y, yz + w * d.y * d.z, zz + w * d.z * d.z)

    def cell_range(c):
        """Sample range [begin, end) of neighbour cell c (0..8, row-major over dy, dx) of each lane."""
        qx, qy = cell_x + mi.Int32(c % 3) - 1, cell_y + mi.Int32(c // 3) - 1
        inside = (qx >= 0) & (qx < width) & (qy >= 0) & (qy < height)
        cell = mi.UInt32(dr.select(inside, qy * width + qx, 0))
        begin = dr.gather(mi.UInt32, starts, cell, inside)
        return begin, dr.select(inside, dr.gather(mi.UInt32, starts, cell + 1, inside), begin)

    def advance(c, j, end, *rest):
        """One sample of the current cell, or on to the next cell when it is done (one loop for
        all nine cells: tracing nine loops cost more than running them)."""
        done = j >= end
        following = dr.minimum(c + 1, 8)
        next_begin, next_end = cell_range(following)
        moved = body(dr.select(done, 0, j), end, *rest)  # a finished cell's j may point past the samples
        c_out = dr.select(done, c + 1, c)
        j_out = dr.select(done, next_begin, moved[0])
        end_out = dr.select(done, next_end, end)
        rest_out = [dr.select(done, old, new) for old, new in zip(rest, moved[2:])]
        return (c_out, j_out, end_out, *rest_out)

    first_begin, first_end = cell_range(mi.UInt32(0))
    state = dr.while_loop((dr.select(active, mi.UInt32(0), mi.UInt32(9)), first_begin, first_end, *moments),
                          lambda c, j, end, *rest: (c < 9) & ((j < end) | (c < 8)), advance)
    moments = list(state[3:])
    count, sx, sy, sz, sxx, sxy, sxz, syy, syz, szz = moments
    inverse = dr.rcp(dr.maximum(count, 1.0))
    mx, my, mz = sx * inverse, sy * inverse, sz * inverse
    cxx, cxy, cxz = sxx - count * mx * mx, sxy - count * mx * my, sxz - count * mx * mz
    cyy, cyz, czz = syy - count * my * my, syz - count * my * mz, szz - count * mz * mz
    det_x, det_y, det_z = cyy * czz - cyz * cyz, cxx * czz - cxz * cxz, cxx * cyy - cxy * cxy
    normal_x = mi.Vector3f(det_x, cxz * cyz - cxy * czz, cxy * cyz - cxz * cyy)  # n_x = 1 (Cramer), times det_x
    normal_y = mi.Vector3f(cxz * cyz - cxy * czz, det_y, cxy * cxz - cyz * cxx)  # n_y = 1
    normal_z = mi.Vector3f(cxy * cyz - cxz * cyy, cxy * cxz - cyz * cxx, det_z)  # n_z = 1
    use_x = (det_x >= det_y) & (det_x >= det_z)
    use_y = ~use_x & (det_y >= det_z)
    normal = dr.normalize(dr.select(use_x, normal_x, dr.select(use_y, normal_y, normal_z)))
    largest = dr.maximum(det_x, dr.maximum(det_y, det_z))
    spread = (cxx + cyy + czz) * 0.5
    valid = (count >= 3) & (largest > min_condition * spread * spread) & (largest > 0)
    ray = mi.Vector3f(own.x / own.z, own.y / own.z, 1.0)  # the view ray, z = 1
    normal = dr.select(dr.dot(normal, ray) > 0, -normal, normal)
    # refine: the ray t * ray meets the plane through the centroid c = own + mean d at t = n.c / n.ray
    denominator = dr.dot(normal, ray)
    refined = dr.select(dr.abs(denominator) > 1e-6,
                        dr.dot(normal, own + mi.Vector3f(mx, my, mz)) / denominator, own_depth)
    refined = dr.select(valid & (dr.abs(refined - own_depth) <= gap), refined, own_depth)
    return normal, valid, count, refined


_FROZEN: dict[tuple, object] = {}


def _frozen_plane_kernel(key: tuple):
    """The plane kernel as a frozen Dr.Jit function, recorded once and then replayed without
    tracing. There is one per lane count, grid and settings, because a frozen function bakes
    these in and must never see others."""
    if key not in _FROZEN:
        import drjit as dr

        mi = mitsuba()
        _, _, width, height, radius, gap, k, min_condition = key

        def plane(xy, points, depth, starts, count):
            index = dr.arange(mi.UInt32, dr.width(xy))
            return _plane_kernel(xy, points, depth, starts, dr.minimum(index, count - 1), index < count, width, height,
                                 radius, gap, k, min_condition)

        _FROZEN[key] = dr.freeze(plane)
    return _FROZEN[key]


def fit_normals(bins: SampleBins, settings: NormalSettings) -> NormalResult:
    """Fit a plane per sample on the device (see the module docstring); results in input order.

    At a few thousand samples, Python tracing the kernel took most of the time. The samples are
    now padded to a lane count in steps of 1024, and the kernel is a frozen function for each
    count, so a frame replays kernels that were already recorded.
    """
    mi = mitsuba()
    import drjit as dr

    n = bins.count
    width, height = bins.grid
    lanes = _bucket(n)
    key = (lanes, dr.width(bins.starts), width, height, float(settings.radius), float(settings.max_depth_gap),
           float(settings.k), float(settings.min_condition))
    pad = dr.minimum(dr.arange(mi.UInt32, lanes), n - 1)
    normal, valid, count, refined = _frozen_plane_kernel(key)(
        dr.gather(mi.Point2f, bins.xy, pad), dr.gather(mi.Point3f, bins.points, pad),
        dr.gather(mi.Float, bins.depth, pad), bins.starts, dr.opaque(mi.UInt32, n))
    dr.eval(normal, valid, count, refined)
    unsort = np.empty(n, np.int64)
    unsort[bins.order] = np.arange(n)
    valid_np = np.asarray(valid)[:n][unsort]
    normals = device_arrays.host(normal, np.float32)[:n][unsort]
    normals[~valid_np] = np.nan
    return NormalResult(normals, np.asarray(refined)[:n][unsort].astype(np.float32),
                        np.asarray(count)[:n][unsort].astype(np.int32), valid_np)


def estimate_normals(camera: PinholeCamera, samples: np.ndarray, settings: NormalSettings = NormalSettings()
                     ) -> NormalResult:
    """Normals and refined depth at depth samples (N, 3) rows (x pixel, y pixel, depth metres)."""
    return fit_normals(bin_samples(camera, samples, settings), settings)
