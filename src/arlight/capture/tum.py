"""TUM RGB-D benchmark layout: ``rgb.txt``, ``depth.txt``, ``groundtruth.txt`` and image folders.

Each list has lines ``timestamp path`` (groundtruth: ``timestamp tx ty tz qx qy qz qw``, the
camera's optical centre and orientation in the world, OpenCV camera axes); ``#`` starts a
comment. Colour frames are associated with the nearest depth frame and the nearest pose within
``max_difference`` seconds, greedily by smallest gap, as TUM's ``associate.py`` does. Depth
PNGs store 5000 units per metre. Intrinsics follow the sequence name (freiburg1/2/3, TUM's
published calibration) or ROS's default 525/319.5/239.5 for others.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from arlight.capture.frame import Capture, CaptureError, FrameSource, camera_at_image_size
from arlight.core.cameras import PinholeCamera
from arlight.core.pose import quaternion_to_matrix, world_from_camera

DEPTH_SCALE = 1.0 / 5000.0
INTRINSICS = {  # fx, fy, cx, cy from the TUM RGB-D benchmark's camera calibration page
    "freiburg1": (517.3, 516.5, 318.6, 255.3),
    "freiburg2": (520.9, 521.0, 325.1, 249.7),
    "freiburg3": (535.4, 539.2, 320.1, 247.6),
}
DEFAULT_INTRINSICS = (525.0, 525.0, 319.5, 239.5)


def looks_like_tum(root: Path) -> bool:
    return (root / "rgb.txt").is_file() and (root / "depth.txt").is_file()


def read_list(path: Path) -> list[tuple[float, list[str]]]:
    """Parse a TUM list file into (timestamp, fields) rows; CaptureError naming the line if malformed."""
    if not path.is_file():
        raise CaptureError(f"{path}: no such file")
    rows = []
    for number, line in enumerate(path.read_text().splitlines(), start=1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        fields = line.replace(",", " ").split()
        try:
            rows.append((float(fields[0]), fields[1:]))
        except ValueError as error:
            raise CaptureError(f"{path}:{number}: timestamp {fields[0]!r} is not a number") from error
    return rows


def associate(first: np.ndarray, second: np.ndarray, max_difference: float = 0.02) -> list[tuple[int, int]]:
    """Match timestamps ``first`` (N,) to ``second`` (M,): unique pairs, greedily by smallest gap.

    Returns (i, j) index pairs sorted by i; unmatched entries are left out.
    """
    order = np.argsort(second)
    ordered = np.asarray(second)[order]
    candidates = []
    for i, t in enumerate(first):
        low, high = np.searchsorted(ordered, [t - max_difference, t + max_difference], side="left")
        for k in range(low, min(high + 1, len(ordered))):
            gap = abs(ordered[k] - t)
            if gap <= max_difference:
                candidates.append((gap, i, int(order[k])))
    used_first, used_second, pairs = set(), set(), []
    for _, i, j in sorted(candidates):
        if i not in used_first and j not in used_second:
            used_first.add(i)
            used_second.add(j)
            pairs.append((i, j))
    return sorted(pairs)


def camera_for(root: Path, width: int = 640, height: int = 480) -> PinholeCamera:
    name = str(root.resolve()).lower()
    fx, fy, cx, cy = next((v for k, v in INTRINSICS.items() if k in name), DEFAULT_INTRINSICS)
    return PinholeCamera(width, height, fx, fy, cx, cy)


def read_tum(root: str | Path, max_difference: float = 0.02, camera: PinholeCamera | None = None) -> Capture:
    """Index a TUM RGB-D sequence folder; colour frames without a depth or pose match are left out (noted)."""
    root = Path(root)
    colour = read_list(root / "rgb.txt")
    depth = read_list(root / "depth.txt")
    truth = read_list(root / "groundtruth.txt")
    for path, rows, width in ((root / "rgb.txt", colour, 1), (root / "depth.txt", depth, 1),
                              (root / "groundtruth.txt", truth, 7)):
        bad = next((t for t, fields in rows if len(fields) < width), None)
        if bad is not None:
            raise CaptureError(f"{path}: the line at timestamp {bad} has fewer than {width + 1} fields")
    notes: list[str] = []
    if camera is None and colour:
        camera = camera_at_image_size(camera_for(root), root / colour[0][1][0], notes)
    times = np.array([t for t, _ in colour])
    with_depth = dict(associate(times, np.array([t for t, _ in depth]), max_difference))
    with_pose = dict(associate(times, np.array([t for t, _ in truth]), max_difference))
    sources = []
    for i, (t, fields) in enumerate(colour):
        if i not in with_pose:
            notes.append(f"rgb {fields[0]} at {t:.6f}: no ground-truth pose within {max_difference} s, left out")
            continue
        values = truth[with_pose[i]][1]
        try:
            translation = np.array([float(v) for v in values[:3]])
            rotation = quaternion_to_matrix(np.array([float(v) for v in values[3:7]]))
            pose = world_from_camera(rotation, translation)
        except ValueError:
            pose = np.full((4, 4), np.nan)  # reported as a corrupt frame when loaded
        depth_path = root / depth[with_depth[i]][1][0] if i in with_depth else None
        sources.append(FrameSource(i, t, root / fields[0], camera, pose, depth_path=depth_path,
                                   depth_scale=DEPTH_SCALE))
    if not sources:
        raise CaptureError(f"{root}: no colour frame has a ground-truth pose within {max_difference} s")
    return Capture("tum", root, sources, notes)
