"""Environment samples in a probabilistic hash grid (thesis section 7.3, after [HJ10]).

A sample (position, normal, radiance in reference space, confidence) goes to the slot of its
virtual 5 mm cell's hash. An occupied slot is replaced with probability 1 / collisions, a
counter per slot tracking how many samples have landed there. Samples that lie in front of the
current depth image are removed: the camera sees through them, so they are not there (any more).

Beyond the thesis: a colour the camera clipped (a saturated pixel in its box) is only a lower
bound of the radiance. It never replaces an unclipped sample, replaces a clipped one only when it
is brighter (so a light seen at several exposures keeps its best bound instead of a random
one), and any unclipped sample replaces it.

The samples live in Dr.Jit arrays (on the GPU with the CUDA backend) so that splatting and
removal run as device kernels; the hash, the collision counters and an occupancy mirror stay on
the host, where the insertion decisions of a few thousand samples a frame are cheap.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from arlight.core import device_arrays
from arlight.core.backend import dr, mi
from arlight.core.cameras import PinholeCamera
from arlight.core.pointcloud_io import PointCloud
from arlight.nei.acquisition.device_projection import project_to_pixels

_PRIMES = np.array([73856093, 19349663, 83492791], np.int64)  # Teschner et al. 2003 spatial hash
ORDER_CELL = 0.05  # metres: the cells that spatially ordered samples are sorted by


@dataclass(frozen=True)
class GridSamples:
    """The stored samples, compacted: positions (mi.Point3f), normals (mi.Vector3f), radiance
    (mi.Color3f), N lanes each; cell_size: metres of the grid's cells."""

    positions: object
    normals: object
    radiance: object
    cell_size: float

    def __len__(self) -> int:

        return dr.width(self.positions.x)


class HashGrid:
    """Fixed-capacity store of environment samples.

    capacity: slots (4M in the thesis); cell_size: metres of the virtual grid; seed: for the
    probabilistic replacement.
    """

    def __init__(self, capacity: int = 1 << 22, cell_size: float = 0.005, seed: int = 0) -> None:
        self.capacity, self.cell_size = capacity, cell_size
        self.positions = dr.zeros(mi.Point3f, capacity)
        self.normals = dr.zeros(mi.Vector3f, capacity)
        self.radiance = dr.zeros(mi.Color3f, capacity)
        self.confidence = dr.zeros(mi.Float, capacity)
        self._occupied = np.zeros(capacity, bool)  # on the host only: see _occupied_slots
        self._clipped = np.zeros(capacity, bool)
        self.collisions = np.zeros(capacity, np.int32)
        self._rng = np.random.default_rng(seed)
        self._index = None  # compacted occupied slots (host, device), valid until the next add or removal
        self._samples: dict[bool, GridSamples] = {}  # likewise, by spatial ordering

    @classmethod
    def from_cloud(cls, cloud: PointCloud, capacity: int = 1 << 22, cell_size: float = 0.005) -> "HashGrid":
        """A grid holding a stored point cloud (for example a reconstruction's ``points.ply``)."""
        grid = cls(max(capacity, 2 * len(cloud)), cell_size)
        if len(cloud):
            grid.add(cloud.positions, cloud.normals, cloud.radiance, cloud.confidence, cloud.clipped)
        return grid

    def __len__(self) -> int:
        return int(self._occupied.sum())

    def slots(self, positions: np.ndarray) -> np.ndarray:
        """Slot of each position (N, 3): hash of its integer cell coordinates, (N,) int64."""
        cells = np.floor(np.asarray(positions, np.float64) / self.cell_size).astype(np.int64)
        return np.bitwise_xor.reduce(cells * _PRIMES, axis=1) % self.capacity

    def add(self, positions: np.ndarray, normals: np.ndarray, radiance: np.ndarray,
            confidence: np.ndarray, clipped: np.ndarray | None = None) -> int:
        """Insert samples (N, 3), (N, 3), (N, 3), (N,), with ``clipped`` (N,) bool marking the
        colours the camera saturated (see the module docstring); returns how many were stored."""
        slots = self.slots(positions)
        clipped = np.zeros(len(slots), bool) if clipped is None else np.asarray(clipped, bool)
        hit, times = np.unique(slots, return_counts=True)  # faster than np.add.at
        self.collisions[hit] += times.astype(self.collisions.dtype)
        occupied, stored_clipped = self._occupied[slots], self._clipped[slots]
        accept = ~occupied | stored_clipped | (self._rng.uniform(size=len(slots)) * self.collisions[slots] < 1.0)
        bound = clipped & occupied
        if bound.any():  # a lower bound replaces only a lower bound, and only a smaller one
            accept[bound] = False
            rivals = np.flatnonzero(bound & stored_clipped)
            stored = np.asarray(dr.gather(mi.Color3f, self.radiance, mi.UInt32(slots[rivals].astype(np.uint32)))).T
            accept[rivals] = np.asarray(radiance, np.float32)[rivals].max(axis=1) > stored.max(axis=1)
        if not accept.any():
            return 0
        index = mi.UInt32(slots[accept].astype(np.uint32))
        dr.scatter(self.positions, mi.Point3f(*np.asarray(positions, np.float32)[accept].T), index)
        dr.scatter(self.normals, mi.Vector3f(*np.asarray(normals, np.float32)[accept].T), index)
        dr.scatter(self.radiance, mi.Color3f(*np.asarray(radiance, np.float32)[accept].T), index)
        dr.scatter(self.confidence, mi.Float(np.asarray(confidence, np.float32)[accept]), index)
        dr.eval(self.positions, self.normals, self.radiance, self.confidence)
        self._occupied[slots[accept]] = True
        self._clipped[slots[accept]] = clipped[accept]
        self._changed()
        return int(accept.sum())

    def _changed(self) -> None:
        self._index = None
        self._samples.clear()

    def samples(self, spatially_ordered: bool = False) -> GridSamples:
        """The stored samples, compacted (cached between changes).

        spatially_ordered: sorted by the ORDER_CELL cell they lie in, so that neighbouring lanes
        are neighbours in space. Splatting then scatters neighbouring lanes to neighbouring
        pixels, several times faster than in slot order (random: the hash scatters the
        samples). The sort costs about two splats, so it pays where the grid stays the same over
        frames, as in augmentation.
        """
        if spatially_ordered not in self._samples:
            index = self.occupied_indices()
            if spatially_ordered and dr.width(index):
                positions = np.asarray(dr.gather(mi.Point3f, self.positions, index)).T
                cells = np.floor((positions - positions.min(axis=0)) / ORDER_CELL).astype(np.int64)
                extent = cells.max(axis=0) + 1
                order = np.argsort((cells[:, 2] * extent[1] + cells[:, 1]) * extent[0] + cells[:, 0], kind="stable")
                index = dr.gather(mi.UInt32, index, mi.UInt32(order.astype(np.uint32)))
            arrays = self.gather(index)
            dr.eval(arrays)
            self._samples[spatially_ordered] = GridSamples(*arrays, self.cell_size)
        return self._samples[spatially_ordered]

    def occupied_indices(self):
        """Slots holding a sample, as a Dr.Jit UInt32 array (cached between changes)."""
        return self._occupied_slots()[1]

    def _occupied_slots(self) -> tuple[np.ndarray, object]:
        """The slots holding a sample, (S,) int64 on the host and mi.UInt32 on the device, in
        increasing order (cached between changes). From the host's occupancy, which is faster than
        ``dr.compress`` of a device mask of every slot."""
        if self._index is None:
            slots = np.flatnonzero(self._occupied)
            self._index = (slots, device_arrays.uints(slots))
        return self._index

    def gather(self, index):
        """(positions, normals, radiance) of the given slots, as Dr.Jit arrays."""
        return (dr.gather(mi.Point3f, self.positions, index), dr.gather(mi.Vector3f, self.normals, index),
                dr.gather(mi.Color3f, self.radiance, index))

    def remove_in_front(self, camera: PinholeCamera, world_from_camera: np.ndarray, depth: np.ndarray,
                        margin: float = 0.05) -> int:
        """Remove samples closer to the camera than the depth image (H, W) metres (0 = unknown)
        by more than ``margin`` metres; returns how many were removed."""
        slots, index = self._occupied_slots()
        if len(slots) == 0:
            return 0
        points = dr.gather(mi.Point3f, self.positions, index)
        pixel, z, inside = project_to_pixels(camera, world_from_camera, points)
        measured = dr.gather(mi.Float, mi.Float(np.asarray(depth, np.float32).ravel()), pixel, inside)
        remove = inside & (measured > 0) & (z < measured - margin)
        removed = slots[np.asarray(remove)]
        self._changed()
        self._occupied[removed] = False
        self._clipped[removed] = False
        self.collisions[removed] = 0
        return len(removed)

    def cloud(self) -> PointCloud:
        """The stored samples as a host point cloud."""
        slots, index = self._occupied_slots()
        if len(slots) == 0:
            empty = np.zeros((0, 3), np.float32)
            return PointCloud(empty, empty.copy(), empty.copy(), np.zeros(0, np.float32))
        samples = self.samples()
        positions, normals, radiance = samples.positions, samples.normals, samples.radiance
        confidence = dr.gather(mi.Float, self.confidence, index)
        return PointCloud(np.asarray(positions).T.copy(), np.asarray(normals).T.copy(), np.asarray(radiance).T.copy(),
                          np.asarray(confidence).copy(), self._clipped[slots])
