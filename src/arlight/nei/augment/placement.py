"""Placing the virtual object without knowing coordinates: the room's up direction found from the
reconstruction, the real surface seen at a pixel, and the largest upward-facing support in view.

- **Up** (gravity): a handheld camera is held roughly upright, so the mean of the cameras' own
  up axes (minus OpenCV's y) points roughly up; the reconstruction's horizontal surfaces (floor,
  tables, ceiling) then give it exactly: the normals within :data:`HORIZONTAL_DEG` of that rough
  guess, or of its opposite, averaged with their signs turned towards it, and again about that
  average until it settles (a mean shift: the cameras' pitch leaves the guess tens of degrees
  off). A format that records
  gravity (ARKit's y-up world) gives it instead.
- **A pixel**: the first reconstructed surface along the pixel's ray (the nearest sample within
  a few millimetres of the ray, nearest along it), with the normal of a plane fitted to the
  samples around that point (turned towards the camera).
- **Auto**: of the samples the first frame sees (a z-buffer of the cloud) whose normals face up, grouped into horizontal
  layers (2 cm of height) and connected patches (5 cm cells), the patch that covers the most of
  the image; the object stands on its sample nearest the patch's centroid.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from arlight.capture.frame import Capture
from arlight.core.cameras import PinholeCamera
from arlight.core.pointcloud_io import PointCloud
from arlight.core.pose import invert, transform_points

HORIZONTAL_DEG = 20.0
"""How far a normal may lean from the rough up guess and still count as a horizontal surface."""
ITERATIONS = 8
"""Mean-shift steps from a starting direction to the normals' mode near it."""
GUESS_DEG = 60.0
"""How far up may lie from the cameras' mean up axis (handheld cameras pitch, but not that far)."""
ROLL_DEG = 20.0
"""How far the cameras' x axes may lean from horizontal on average (handheld cameras hardly roll)."""
RAY_RADIUS = 0.01
"""Metres a sample may lie off a pixel's ray and still be the surface it sees."""
PLANE_RADIUS = 0.05
"""Metres around the chosen point whose samples the surface's plane is fitted to."""
LAYER = 0.02
"""Metres of height one horizontal layer spans (auto placement)."""
CELL = 0.05
"""Metres of a cell of the grid the layers' patches are connected on (auto placement)."""


class PlacementError(ValueError):
    """No surface to place the object on where it was asked for; says why."""


@dataclass(frozen=True)
class Placement:
    """Where the object goes.

    Attributes:
        position: (3,) metres, where the bottom centre of the object's box goes.
        up: (3,) unit, the direction its +y turns to (the surface's normal, or gravity).
        how: what chose it (``auto``, ``FRAME:U,V`` or ``at``), for the output's JSON.
    """

    position: np.ndarray
    up: np.ndarray
    how: str

    def to_json(self, scale: float) -> dict:
        """The placement as ``arlight augment --at X,Y,Z --up X,Y,Z --scale S`` would repeat it."""
        return {"how": self.how, "at": [round(float(v), 4) for v in self.position],
                "up": [round(float(v), 4) for v in self.up], "scale": scale}


def estimate_up(cloud: PointCloud, poses: np.ndarray) -> np.ndarray:
    """Gravity's opposite from the reconstruction and the camera path (see the module).

    The candidates are the dominant directions of the cloud's normals (mean shifts started from
    the cameras' mean up axis and from the principal axes of the normals' scatter): in a room,
    the horizontal surfaces' normal and the walls'. Of those within :data:`GUESS_DEG` of the
    cameras' mean up axis and across which the cameras hardly roll (their x axes within
    :data:`ROLL_DEG` of perpendicular on average), the one most normals support is up.

    Args:
        cloud: the reconstruction's point cloud (unit normals).
        poses: (K, 4, 4) world_from_camera of the capture's frames, OpenCV camera axes.

    Returns:
        (3,) unit vector, world coordinates.
    """
    poses = np.asarray(poses, np.float64)
    guess = -poses[:, :3, 1].mean(axis=0)
    if np.linalg.norm(guess) < 1e-6:
        raise PlacementError("the cameras' up axes cancel out: give the up direction with --up")
    guess /= np.linalg.norm(guess)
    normals = np.asarray(cloud.normals, np.float64)
    x_axes = poses[:, :3, 0]
    candidates = []
    for start in (guess, *np.linalg.eigh(normals.T @ normals)[1].T):
        mode, support = _mean_shift(normals, start)
        if mode is None:
            continue
        mode = mode if mode @ guess >= 0 else -mode
        level = np.mean(np.abs(x_axes @ mode)) <= np.sin(np.radians(ROLL_DEG))
        if mode @ guess >= np.cos(np.radians(GUESS_DEG)):
            candidates.append((level, support, mode))
    if not candidates:
        return guess
    return max(candidates, key=lambda c: (c[0], c[1]))[2]


def _mean_shift(normals: np.ndarray, start: np.ndarray) -> tuple[np.ndarray | None, int]:
    """The axis (sign free) the normals within HORIZONTAL_DEG of it average to, from ``start``,
    and how many normals support it; (None, 0) where too few do."""
    axis = start / np.linalg.norm(start)
    support = 0
    for _ in range(ITERATIONS):
        along = normals @ axis
        near = np.abs(along) >= np.cos(np.radians(HORIZONTAL_DEG))
        support = int(near.sum())
        if support < 100:
            return None, 0
        axis = (normals[near] * np.sign(along[near])[:, None]).sum(axis=0)
        axis /= np.linalg.norm(axis)
    return axis, support


def surface_at_pixel(cloud: PointCloud, camera: PinholeCamera, world_from_camera: np.ndarray,
                     pixel: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    """The reconstructed surface seen at ``pixel`` (u, v) of a frame.

    Args:
        cloud: the reconstruction's point cloud.
        camera: the frame's camera.
        world_from_camera: (4, 4) the frame's pose.
        pixel: (u, v) pixel coordinates (OpenCV: pixel centres at integers).

    Returns:
        (point (3,) metres, unit normal (3,) facing the camera), world coordinates.
    """
    u, v = pixel
    if not (0 <= u < camera.width and 0 <= v < camera.height):
        raise PlacementError(f"pixel ({u:g}, {v:g}) lies outside the {camera.width}x{camera.height} frame")
    local = transform_points(invert(world_from_camera), cloud.positions.astype(np.float64))
    ray = camera.unproject(np.array([[u, v]], np.float64))[0]
    along = local @ ray
    off = np.linalg.norm(local - along[:, None] * ray, axis=1)
    near = np.flatnonzero((along > 0) & (off < RAY_RADIUS + 0.002 * along))
    if len(near) == 0:
        raise PlacementError(f"no reconstructed surface is seen at pixel ({u:g}, {v:g})")
    point = cloud.positions[near[np.argmin(along[near])]].astype(np.float64)
    eye = world_from_camera[:3, 3]
    return point, _plane_normal(cloud, point, eye - point)


def _plane_normal(cloud: PointCloud, point: np.ndarray, facing: np.ndarray) -> np.ndarray:
    """The unit normal of the plane through the samples within PLANE_RADIUS of ``point``, turned
    to ``facing``'s side."""
    # one query: a distance test over the cloud costs less than building a k-d tree for it
    index = np.flatnonzero(np.linalg.norm(cloud.positions - point, axis=1) <= PLANE_RADIUS)
    if len(index) < 3:
        normal = np.asarray(cloud.normals[index].mean(axis=0) if len(index) else facing, np.float64)
    else:
        neighbours = cloud.positions[index].astype(np.float64)
        _, _, vt = np.linalg.svd(neighbours - neighbours.mean(axis=0), full_matrices=False)
        normal = vt[-1]
    normal = normal / np.linalg.norm(normal)
    return normal if normal @ facing >= 0 else -normal


def visible(cloud: PointCloud, camera: PinholeCamera, world_from_camera: np.ndarray, step: int = 4,
            tolerance: float = 0.03) -> tuple[np.ndarray, np.ndarray]:
    """Which samples a frame sees: those in its image that lie within ``tolerance`` (relative) of
    the nearest sample in their cell of ``step`` x ``step`` pixels (a z-buffer of the cloud).
    Returns (seen (N,) bool, each sample's image cell (N,) int)."""
    local = transform_points(invert(world_from_camera), cloud.positions.astype(np.float64))
    pixels, valid = camera.project(local)
    inside = valid & (pixels[:, 0] >= 0) & (pixels[:, 0] < camera.width) & (pixels[:, 1] >= 0) & \
        (pixels[:, 1] < camera.height)
    columns = -(-camera.width // step)
    cell = np.where(inside, (pixels[:, 1] // step).astype(np.int64) * columns + (pixels[:, 0] // step).astype(np.int64),
                    0)
    nearest = np.full(columns * -(-camera.height // step), np.inf)
    np.minimum.at(nearest, cell[inside], local[inside, 2])
    return inside & (local[:, 2] <= nearest[cell] * (1.0 + tolerance) + 0.01), cell


def largest_support(cloud: PointCloud, camera: PinholeCamera, world_from_camera: np.ndarray,
                    up: np.ndarray) -> np.ndarray:
    """The point the object stands on with ``--place auto`` (see the module).

    Args:
        cloud: the reconstruction's point cloud (unit normals).
        camera: the first frame's camera.
        world_from_camera: (4, 4) its pose.
        up: (3,) unit, the room's up direction.

    Returns:
        (3,) metres, a sample of the largest upward-facing patch the frame sees.
    """
    seen, image_cell = visible(cloud, camera, world_from_camera)
    upward = seen & (cloud.normals.astype(np.float64) @ up >= np.cos(np.radians(HORIZONTAL_DEG)))
    if upward.sum() < 10:
        raise PlacementError("the first frame sees no upward-facing surface to stand the object on")
    points, image_cell = cloud.positions[upward].astype(np.float64), image_cell[upward]
    tangent = np.linalg.svd(np.eye(3) - np.outer(up, up))[0][:, :2]  # two axes across up
    height = np.floor(points @ up / LAYER).astype(np.int64)
    grid = np.floor(points @ tangent / CELL).astype(np.int64)
    best, best_size = None, 0
    for layer in np.unique(height):
        members = np.flatnonzero(np.abs(height - layer) <= 1)  # a layer and its neighbours: slight tilt
        cells = grid[members] - grid[members].min(axis=0)
        occupied = np.zeros(cells.max(axis=0) + 1, bool)
        occupied[cells[:, 0], cells[:, 1]] = True
        labels, count = ndimage.label(occupied)
        if count == 0:
            continue
        patch = labels[cells[:, 0], cells[:, 1]]
        # each patch's area in the image: the z-buffer cells its samples are seen in
        pairs = np.unique(np.stack([patch, image_cell[members]], axis=1), axis=0)
        sizes = np.bincount(pairs[:, 0], minlength=count + 1)
        if sizes.max() > best_size:
            best_size, best = int(sizes.max()), members[patch == sizes.argmax()]
    chosen = points[best]
    return chosen[np.argmin(np.linalg.norm(chosen - chosen.mean(axis=0), axis=1))]


def choose_placement(cloud: PointCloud, capture: Capture, at: tuple[float, float, float] | None = None,
                     place: str | None = None, up: tuple[float, float, float] | None = None) -> Placement:
    """Where ``arlight augment`` puts the object, from exactly one of ``at`` and ``place``.

    Args:
        cloud: the reconstruction's point cloud.
        capture: its capture (cameras, poses, and gravity where the format records it).
        at: (3,) metres, the bottom centre's position given outright.
        place: ``auto`` (:func:`largest_support` in the first frame), or ``FRAME:U,V`` (the
            surface seen at pixel (U, V) of that frame, the object standing along its normal).
        up: (3,) the room's up direction given outright (None: the capture's gravity, or
            :func:`estimate_up`).
    """
    if (at is None) == (place is None):
        raise PlacementError("give the object's place with exactly one of --at X,Y,Z and --place auto|FRAME:U,V")
    if place is not None and place != "auto":  # the surface's own normal is up: gravity is not needed
        frame, pixel = parse_place(place)
        sources = {s.index: s for s in capture.sources}
        if frame not in sources:
            raise PlacementError(f"--place {place}: the capture has no frame {frame}")
        source = sources[frame]
        point, normal = surface_at_pixel(cloud, source.camera, source.load_pose(), pixel)
        return Placement(point, normal, place)
    if up is not None:
        gravity = np.asarray(up, np.float64)
    elif capture.up is not None:
        gravity = np.asarray(capture.up, np.float64)
    else:
        gravity = estimate_up(cloud, capture.poses()[0])
    gravity = gravity / np.linalg.norm(gravity)
    if at is not None:
        return Placement(np.asarray(at, np.float64), gravity, "at")
    source = capture.sources[0]
    return Placement(largest_support(cloud, source.camera, source.load_pose(), gravity), gravity, "auto")


def parse_place(text: str) -> tuple[int, tuple[float, float]]:
    """``FRAME:U,V`` -> (frame, (u, v)); PlacementError naming the text otherwise."""
    try:
        frame, uv = text.split(":")
        u, v = (float(value) for value in uv.split(","))
        return int(frame), (u, v)
    except ValueError as error:
        raise PlacementError(f"--place {text!r}: expected auto or FRAME:U,V, e.g. 0:320,400") from error
