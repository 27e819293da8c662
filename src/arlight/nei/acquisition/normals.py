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
the host into a grid of cells a third of a radius wide (:func:`bin_samples`, the "nearest
neighbours" step), and one Dr.Jit kernel (:func:`fit_normals`) walks the seven rows of cells a
sample's disk can touch, each cut to the disk's chord, accumulates the moments of the samples
within the radius and solves for the plane. Disks are measured in the undistorted image.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from arlight.core import device_arrays
from arlight.core.backend import dr, mi
from arlight.core.cameras import PinholeCamera
from arlight.core.frozen import freeze


@dataclass(frozen=True)
class NormalSettings:
    """radius: disk radius in pixels (device specific: sparse Tango-like depth at 320x240 wants
    about 12, dense depth sampled every 2nd pixel about 4.5); k: the most samples a neighbourhood
    takes (the rows of cells nearest to the sample first); max_depth_gap: metres; min_condition:
    the smallest accepted determinant relative to the square of the neighbourhood's spread."""

    radius: float = 12.0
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


CELLS_PER_RADIUS = 3  # cells a third of a radius wide: 7 rows, each trimmed to the disk's chord


@dataclass
class SampleBins:
    """Samples sorted by grid cell (row-major, ``radius / CELLS_PER_RADIUS`` pixels wide): their
    camera-space points as a device array padded to ``lanes`` (z is the depth; a sample's pixel
    is the pinhole projection of its point, see :func:`bin_samples`); ``starts`` (cells + 1) the
    first sorted index of each cell; ``order`` (lanes,) device UInt32, the input index of each
    sorted sample (padding lanes map to themselves); grid size in cells; the pinhole intrinsics
    (fx, fy, cx, cy)."""

    points: object
    starts: object
    order: object
    grid: tuple[int, int]
    count: int
    lanes: int
    intrinsics: tuple[float, float, float, float]


def _bucket(n: int) -> int:
    """Lanes for n samples: a multiple of 1024, at least 2048, so that a capture's frames fall
    into a few sizes, each with its own frozen kernel (:func:`fit_normals`)."""
    return int(np.ceil(max(n, 2048) / 1024) * 1024)


def bin_samples(camera: PinholeCamera, samples: np.ndarray, settings: NormalSettings) -> SampleBins:
    """Back-project samples (N, 3) rows (x pixel, y pixel, depth metres) and sort them into cells.

    Disks are measured in the undistorted image: a sample's pixel is the pinhole projection
    (fx X / Z + cx, fy Y / Z + cy) of its point, which for an undistorted camera is its own pixel.
    The kernel recomputes it from the point, so it gathers 3 floats per neighbour instead of 5."""
    # NumPy on the (N, 3) rows' strided columns costs several times more than on contiguous ones
    x, y, depth = np.ascontiguousarray(np.asarray(samples, np.float32).T)
    n, lanes = len(depth), _bucket(len(depth))
    points = np.zeros((3, lanes), np.float32)  # padding lanes are never read as neighbours
    if camera.is_distorted:
        rays = camera.unproject(np.stack([x, y], axis=1).astype(np.float64))
        points[:, :n] = (rays / rays[:, 2:3] * depth[:, None]).T
        x = (camera.fx * points[0, :n] / depth + camera.cx).astype(np.float32)
        y = (camera.fy * points[1, :n] / depth + camera.cy).astype(np.float32)
    else:  # the pinhole's own inverse, without normalising rays only to divide by z again
        points[0, :n] = (x - camera.cx) * (depth / camera.fx)
        points[1, :n] = (y - camera.cy) * (depth / camera.fy)
        points[2, :n] = depth
    size = settings.radius / CELLS_PER_RADIUS
    width, height = int(np.ceil(camera.width / size)) + 1, int(np.ceil(camera.height / size)) + 1
    inverse = np.float32(1.0 / size)
    cell = (np.clip(y * inverse, 0, height - 1).astype(np.int32) * width  # floor, as clipped to >= 0
            + np.clip(x * inverse, 0, width - 1).astype(np.int32))
    # a stable sort of 16-bit keys is NumPy's radix sort, several times faster than on int64
    order = np.argsort(cell.astype(np.uint16) if width * height <= 1 << 16 else cell, kind="stable")
    starts = np.zeros(width * height + 1, np.uint32)
    np.cumsum(np.bincount(cell, minlength=width * height), out=starts[1:])
    points[:, :n] = np.take(points[:, :n], order, axis=1)
    padded_order = np.arange(lanes, dtype=np.uint32)
    padded_order[:n] = order
    return SampleBins(mi.Point3f(*points), mi.UInt32(starts), mi.UInt32(padded_order), (width, height), n, lanes,
                      (float(camera.fx), float(camera.fy), float(camera.cx), float(camera.cy)))


def _plane_kernel(points, starts, lane, active, width: int, height: int, radius: float, gap: float,
                  k: float, min_condition: float, intrinsics: tuple[float, float, float, float]):
    """The device part of :func:`fit_normals`: (normal or NaN, count, refined depth) per lane;
    lanes not ``active`` (padding) skip the neighbour loop.

    The cells a disk can touch form 2 CELLS_PER_RADIUS + 1 rows, each trimmed to the disk's chord,
    and a row's cells are contiguous in the sorted samples, so each row is one index range; one
    loop walks the rows' ranges end to end (no per-cell bookkeeping in the loop)."""
    fx, fy, cx, cy = intrinsics

    def pixel(p):
        inverse_z = dr.rcp(p.z)
        return mi.Point2f(dr.fma(fx * p.x, inverse_z, cx), dr.fma(fy * p.y, inverse_z, cy))

    own = dr.gather(mi.Point3f, points, lane)
    own_xy = pixel(own)
    size = radius / CELLS_PER_RADIUS
    cell_y = mi.Int32(dr.clip(dr.floor(own_xy.y / size), 0, height - 1))
    begins, ends = [], []  # walk steps i in [ends[r - 1], ends[r]) are the samples begins[r] + i of row r
    total = mi.UInt32(0)
    for dy in sorted(range(-CELLS_PER_RADIUS, CELLS_PER_RADIUS + 1), key=abs):  # centre rows first
        row = cell_y + dy
        # the disk's chord over this row of cells: half width at the row's nearest y
        gap_y = dr.maximum(dr.maximum(mi.Float(row) * size - own_xy.y, own_xy.y - mi.Float(row + 1) * size), 0.0)
        half = dr.safe_sqrt(radius * radius - gap_y * gap_y)
        first = mi.Int32(dr.clip(dr.floor((own_xy.x - half) / size), 0, width - 1))
        last = mi.Int32(dr.clip(dr.floor((own_xy.x + half) / size), 0, width - 1))
        inside = active & (row >= 0) & (row < height) & (gap_y <= radius)
        base = mi.UInt32(dr.select(inside, row * width, 0))
        begin = dr.gather(mi.UInt32, starts, base + mi.UInt32(first), inside)
        length = dr.select(inside, dr.gather(mi.UInt32, starts, base + mi.UInt32(last) + 1, inside) - begin, 0)
        begins.append(begin - total)  # sample index = begins[r] + i for i in row r's part of the walk
        total = total + length
        ends.append(total)
    moments = [dr.zeros(mi.Float, dr.width(lane)) for _ in range(10)]  # count, sum d, sum d d^T; d = q - own

    def body(i, count, x, y, z, xx, xy_, xz, yy, yz, zz):
        j = begins[0] + i
        for r in range(1, len(begins)):
            j = dr.select(i >= ends[r - 1], begins[r] + i, j)
        q = dr.gather(mi.Point3f, points, j)
        near = (dr.squared_norm(pixel(q) - own_xy) <= radius * radius) & (dr.abs(q.z - own.z) <= gap)
        w = dr.select(near, 1.0, 0.0)
        d = q - own
        return (i + 1, count + w, x + w * d.x, y + w * d.y, z + w * d.z, xx + w * d.x * d.x,
                xy_ + w * d.x * d.y, xz + w * d.x * d.z, yy + w * d.y * d.y, yz + w * d.y * d.z, zz + w * d.z * d.z)

    # a lane stops at k neighbours, visited centre rows first
    state = dr.while_loop((mi.UInt32(0), *moments), lambda i, count, *rest: (i < total) & (count < k), body)
    count, sx, sy, sz, sxx, sxy, sxz, syy, syz, szz = state[1:]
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
                        dr.dot(normal, own + mi.Vector3f(mx, my, mz)) / denominator, own.z)
    refined = dr.select(valid & (dr.abs(refined - own.z) <= gap), refined, own.z)
    return dr.select(valid, normal, dr.nan), count, refined


_FROZEN: dict[tuple, object] = {}


def _frozen_plane_kernel(key: tuple):
    """The plane kernel as a frozen Dr.Jit function, recorded once and then replayed without
    tracing. There is one per lane count, grid, settings and camera, because a frozen function bakes
    these in and must never see others."""
    if key not in _FROZEN:
        _, _, width, height, radius, gap, k, min_condition, intrinsics = key

        def plane(points, starts, order, count):
            """The kernel, its results scattered back into input order."""
            index = dr.arange(mi.UInt32, dr.width(points))
            results = _plane_kernel(points, starts, dr.minimum(index, count - 1), index < count, width, height,
                                    radius, gap, k, min_condition, intrinsics)
            unsorted = [dr.zeros(type(value), dr.width(points)) for value in results]
            for target, value in zip(unsorted, results):
                dr.scatter(target, value, order)
            return unsorted

        _FROZEN[key] = freeze(plane)
    return _FROZEN[key]


def fit_normals(bins: SampleBins, settings: NormalSettings) -> NormalResult:
    """Fit a plane per sample on the device (see the module docstring); results in input order.

    At a few thousand samples, Python tracing the kernel took most of the time. The samples are
    now padded to a lane count in steps of 1024, and the kernel is a frozen function for each
    count, so a frame replays kernels that were already recorded.
    """
    n = bins.count
    width, height = bins.grid
    key = (bins.lanes, dr.width(bins.starts), width, height, float(settings.radius), float(settings.max_depth_gap),
           float(settings.k), float(settings.min_condition), bins.intrinsics)
    normal, count, refined = _frozen_plane_kernel(key)(bins.points, bins.starts, bins.order,
                                                       dr.opaque(mi.UInt32, n))
    dr.eval(normal, count, refined)
    normals = device_arrays.host(normal, np.float32)[:n]
    return NormalResult(normals, np.asarray(refined)[:n], np.asarray(count)[:n].astype(np.int32),
                        ~np.isnan(normals[:, 0]))


def estimate_normals(camera: PinholeCamera, samples: np.ndarray, settings: NormalSettings = NormalSettings()
                     ) -> NormalResult:
    """Normals and refined depth at depth samples (N, 3) rows (x pixel, y pixel, depth metres)."""
    return fit_normals(bin_samples(camera, samples, settings), settings)
