"""The capture data model: :class:`Frame`, the lazy :class:`Capture`, and per-frame errors.

Readers list :class:`FrameSource` records (paths and metadata, nothing decoded); the capture
decodes a frame when it is asked for one. Iterating a capture skips corrupt frames with a
warning and counts them in :attr:`Capture.skipped`; a capture with no usable frame is an error.
"""

from __future__ import annotations

import functools
import logging
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from arlight.capture.depth import DepthError, read_confidence, read_depth, resample_depth
from arlight.core.cameras import PinholeCamera
from arlight.core.image_io import ImageError, image_size, read_image
from arlight.core.pose import is_rigid
from arlight.core.video import VideoFrames

log = logging.getLogger(__name__)


class CaptureError(ValueError):
    """A capture cannot be read at all (missing index file, no usable frame); names the file."""


class FrameError(ValueError):
    """One frame of a capture is corrupt; names the file and what is wrong."""


@dataclass
class Frame:
    """One RGB-D frame.

    colour_ldr: (H, W, 3) float32 in [0, 1], the camera's values as captured (unknown exposure,
        white balance and transfer function). depth: (H, W) float32 metres along the optical
        axis, 0 where unknown, or None. sparse_depth: (N, 3) float32 rows (x pixel, y pixel,
        depth metres), or None. world_from_camera: (4, 4) float64, OpenCV camera axes.
        timestamp: seconds. index: position in the capture's own numbering.
    """

    index: int
    timestamp: float
    colour_ldr: np.ndarray
    world_from_camera: np.ndarray
    camera: PinholeCamera
    depth: np.ndarray | None = None
    sparse_depth: np.ndarray | None = None
    name: str = ""

    @property
    def has_depth(self) -> bool:
        return self.depth is not None or self.sparse_depth is not None

    def depth_coverage(self) -> float:
        """Fraction of pixels with a depth value (dense), or samples per pixel (sparse); 0 without depth."""
        if self.depth is not None:
            return float(np.mean(self.depth > 0))
        if self.sparse_depth is not None:
            return len(self.sparse_depth) / (self.camera.width * self.camera.height)
        return 0.0


@dataclass
class FrameSource:
    """What a reader knows about one frame before decoding it.

    Attributes:
        index, timestamp: the frame's number in the capture's own numbering, and seconds.
        colour_path: its colour image, or the video holding it (with ``colour_frame``).
        camera: the colour camera.
        pose: (4, 4) world_from_camera, or the path of a text file holding it (7-Scenes, ScanNet).
        depth_path: a depth map (:func:`arlight.capture.depth.read_depth`), or None.
        depth_scale: metres per stored integer unit of the depth map.
        sparse_depth_path: an (N, 3) ``.npy`` of sparse depth samples, or None.
        invalid_depth: stored integers meaning "no depth".
        depth_camera: the depth map's camera where it is not the colour camera at the colour
            size (None: the colour camera, scaled to the depth map's size if that differs);
            registered to the colour camera, so depth is resampled into it.
        confidence_path: a per-pixel confidence map at the depth map's size, or None.
        min_confidence: depth whose confidence is below this is dropped.
        colour_frame: the frame's index in the video ``colour_path`` (None: an image file).
    """

    index: int
    timestamp: float
    colour_path: Path
    camera: PinholeCamera
    pose: np.ndarray | Path
    depth_path: Path | None = None
    depth_scale: float = 1e-3
    sparse_depth_path: Path | None = None
    invalid_depth: tuple[int, ...] = (0,)
    depth_camera: PinholeCamera | None = None
    confidence_path: Path | None = None
    min_confidence: int = 0
    colour_frame: int | None = None

    def load_pose(self) -> np.ndarray:
        """The 4x4 pose, read from its file if need be; FrameError if missing, non-finite or not rigid."""
        if isinstance(self.pose, Path):
            try:
                pose = np.loadtxt(self.pose, dtype=np.float64)
            except (OSError, ValueError) as error:
                raise FrameError(f"{self.pose}: cannot read pose ({error})") from error
            where = self.pose
        else:
            pose, where = np.asarray(self.pose, np.float64), self.colour_path
        if pose.shape != (4, 4):
            raise FrameError(f"{where}: pose has shape {pose.shape}, expected 4x4")
        if not np.all(np.isfinite(pose)):
            raise FrameError(f"{where}: pose has non-finite values")
        if not is_rigid(pose):
            raise FrameError(f"{where}: pose is not a rigid transform")
        return pose

    def load(self) -> Frame:
        """Decode colour, depth and pose; raises FrameError naming the file that is wrong."""
        pose = self.load_pose()
        try:
            colour = (read_image(self.colour_path) if self.colour_frame is None
                      else _video(self.colour_path).frame(self.colour_frame))
        except (ImageError, ValueError) as error:
            raise FrameError(str(error)) from error
        if colour.shape[2] not in (3, 4):
            raise FrameError(f"{self.colour_path}: expected a colour image, got {colour.shape[2]} channel(s)")
        colour = np.ascontiguousarray(colour[..., :3])
        expected = (self.camera.height, self.camera.width)
        if colour.shape[:2] != expected:
            raise FrameError(f"{self.colour_path}: image is {colour.shape[1]}x{colour.shape[0]}, "
                             f"the camera is {expected[1]}x{expected[0]}")
        name = self.colour_path.name if self.colour_frame is None else f"{self.colour_path.name}#{self.colour_frame}"
        return Frame(self.index, self.timestamp, colour, pose, self.camera,
                     depth=self._load_dense_depth(expected), sparse_depth=self._load_sparse_depth(), name=name)

    def _load_dense_depth(self, expected: tuple[int, int]) -> np.ndarray | None:
        if self.depth_path is None:
            return None
        try:
            depth = read_depth(self.depth_path, self.depth_scale, self.invalid_depth)
            if self.confidence_path is not None:
                confidence = read_confidence(self.confidence_path)
                if confidence.shape != depth.shape:
                    raise FrameError(f"{self.confidence_path}: confidence map is {confidence.shape[1]}x"
                                     f"{confidence.shape[0]}, its depth map {depth.shape[1]}x{depth.shape[0]}")
                depth[confidence < self.min_confidence] = 0.0
        except DepthError as error:
            raise FrameError(str(error)) from error
        if self.depth_camera is None and depth.shape == expected:
            return depth
        camera = self.depth_camera or self.camera.scaled(depth.shape[1], depth.shape[0])
        if depth.shape != (camera.height, camera.width):
            raise FrameError(f"{self.depth_path}: depth image is {depth.shape[1]}x{depth.shape[0]}, its camera "
                             f"{camera.width}x{camera.height}")
        return resample_depth(depth, camera, self.camera)

    def _load_sparse_depth(self) -> np.ndarray | None:
        if self.sparse_depth_path is None:
            return None
        try:
            samples = np.load(self.sparse_depth_path, allow_pickle=False)
        except (OSError, ValueError) as error:
            raise FrameError(f"{self.sparse_depth_path}: cannot read sparse depth ({error})") from error
        if samples.ndim != 2 or samples.shape[1] != 3 or not np.all(np.isfinite(samples)):
            raise FrameError(f"{self.sparse_depth_path}: sparse depth must be a finite (N, 3) array")
        return samples.astype(np.float32)


@dataclass
class Capture(Sequence[Frame]):
    """A lazily decoded sequence of frames with metadata.

    format: reader name (``arlight``, ``tum``, ``7scenes``, ``nerfstudio``). root: its folder.
    sources: one :class:`FrameSource` per frame. notes: what the reader dropped while indexing
    (e.g. TUM frames with no pose), as text. skipped: (index, reason) for every frame that
    failed to decode during iteration. up: (3,) the world's up direction where the format
    records gravity (ARKit's y-up world), None where it does not.
    """

    format: str
    root: Path
    sources: list[FrameSource]
    notes: list[str] = field(default_factory=list)
    skipped: list[tuple[int, str]] = field(default_factory=list)
    up: tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        if not self.sources:
            raise CaptureError(f"{self.root}: the {self.format} capture lists no frames")

    def __len__(self) -> int:
        return len(self.sources)

    def __getitem__(self, item):  # type: ignore[override]
        if isinstance(item, slice):
            return [self.sources[i].load() for i in range(*item.indices(len(self)))]
        return self.sources[item].load()

    @property
    def camera(self) -> PinholeCamera:
        """The first frame's camera (readers share one camera unless the format says otherwise)."""
        return self.sources[0].camera

    def frames(self, on_frame: Callable[[], None] | None = None) -> Iterator[Frame]:
        """Iterate decodable frames, skipping (and counting) corrupt ones.

        on_frame: called after each frame, good or bad (e.g. to advance a progress bar).
        Raises CaptureError at the end if no frame could be decoded.
        """
        self.skipped.clear()
        delivered = 0
        for source in self.sources:
            try:
                frame = source.load()
            except FrameError as error:
                self.skipped.append((source.index, str(error)))
                log.warning("skipping frame %d: %s", source.index, error)
                frame = None
            if on_frame is not None:
                on_frame()
            if frame is not None:
                delivered += 1
                yield frame
        if delivered == 0:
            raise CaptureError(f"{self.root}: none of the {len(self)} frames could be read")

    def poses(self) -> tuple[np.ndarray, list[tuple[int, str]]]:
        """All readable poses ``(K, 4, 4)`` without decoding images, and (index, reason) for the others."""
        poses, bad = [], []
        for source in self.sources:
            try:
                poses.append(source.load_pose())
            except FrameError as error:
                bad.append((source.index, str(error)))
        return (np.stack(poses) if poses else np.zeros((0, 4, 4))), bad

    def skipped_summary(self) -> str:
        """One line: how many frames were skipped and why (first few reasons)."""
        if not self.skipped:
            return f"all {len(self)} frames read"
        reasons = "; ".join(reason for _, reason in self.skipped[:3])
        more = f" (and {len(self.skipped) - 3} more)" if len(self.skipped) > 3 else ""
        return f"skipped {len(self.skipped)} of {len(self)} frames: {reasons}{more}"


@functools.lru_cache(maxsize=4)
def _video(path: Path) -> VideoFrames:
    """One decoder per video file, kept while frames are read from it in order."""
    return VideoFrames(path)


def camera_at_image_size(nominal: PinholeCamera, first_image: Path, notes: list[str]) -> PinholeCamera:
    """The nominal camera, rescaled (with a note) if the capture's images have another resolution."""
    try:
        width, height = image_size(first_image)
    except ImageError:
        return nominal  # the frame itself will be reported as corrupt when loaded
    if (width, height) == (nominal.width, nominal.height):
        return nominal
    notes.append(f"images are {width}x{height}, intrinsics given for {nominal.width}x{nominal.height}: rescaled")
    return nominal.scaled(width, height)


def path_length(poses: np.ndarray) -> float:
    """Length of the camera path through the centres of ``poses`` ``(K, 4, 4)``, metres."""
    if len(poses) < 2:
        return 0.0
    return float(np.linalg.norm(np.diff(poses[:, :3, 3], axis=0), axis=1).sum())
