"""The acquisition pipeline of natural environment illumination (thesis sections 7.1 to 7.3,
table 7.1): per frame, splat the point cloud into the G-buffer (the reference image), estimate
the colour compensation C_t, correct the frame, and on depth frames estimate normals and add
environment samples to the hash grid, removing those the camera now sees through.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from arlight.capture.frame import Frame
from arlight.core.cameras import PinholeCamera
from arlight.core.colour import channel_extremes, gamma_to_linear, linear_to_gamma
from arlight.core.pose import transform_directions, transform_points
from arlight.core.timing import StepTimer
from arlight.nei.acquisition.compensation import (
    ColourCompensator,
    CompensationSettings,
    FrameCompensation,
    apply_transform,
)
from arlight.nei.acquisition.hash_grid import HashGrid
from arlight.nei.acquisition.normals import NormalSettings, bin_samples, fit_normals
from arlight.nei.acquisition.splatting import SplatBuffer, splat

SPARSE_NORMALS = NormalSettings(radius=12.0, k=64)  # sparse depth: wider disks, more neighbours
DENSE_NORMALS = NormalSettings(radius=4.5, k=64)


@dataclass(frozen=True)
class AcquisitionSettings:
    """gbuffer: (width, height) of the G-buffer; sparse_normals / dense_normals: neighbourhoods
    for sparse samples (at the depth image's resolution) and for dense depth (resampled to the
    G-buffer, then every ``dense_stride``-th pixel in each direction, about as many samples as a
    Tango frame); capacity, cell_size: the hash grid; removal_margin: metres; gamma: the assumed
    camera response; reference_blur: box width in capture pixels that the input is blurred by
    before the pair selection (see :func:`selection_input`)."""

    gbuffer: tuple[int, int] = (320, 180)
    sparse_normals: NormalSettings = SPARSE_NORMALS
    dense_normals: NormalSettings = DENSE_NORMALS
    dense_stride: int = 2
    capacity: int = 1 << 22
    cell_size: float = 0.005
    removal_margin: float = 0.05
    gamma: float = 2.2
    reference_blur: int = 5
    compensation: CompensationSettings = field(default_factory=CompensationSettings)


def selection_input(ldr: np.ndarray, linear: np.ndarray, size: tuple[int, int], blur: int, gamma: float
                    ) -> np.ndarray:
    """The input the pair selection compares with the reference: the frame (H, W, 3), encoded
    ``ldr`` and its ``linear`` colours, box-blurred by ``blur`` pixels, resized to ``size`` (W, H)
    and encoded again; pixels with a clipped value within the box are set to 1 (clipped).

    The reference is low-pass: the samples' colours are 3x3 averages and each G-buffer pixel
    averages the samples splatted into it. Against the sharp input, every textured pair then
    carries a blur error, and the selection's filters and weights turn those errors into a bias
    that each frame hands on to the samples it adds. Blurring the input alike removes that bias
    (docs/design-notes.md)."""
    if blur <= 1:
        return linear_to_gamma(cv2.resize(linear, size, interpolation=cv2.INTER_AREA), gamma)
    blurred = cv2.resize(cv2.blur(linear, (blur, blur)), size, interpolation=cv2.INTER_AREA)
    encoded = linear_to_gamma(blurred, gamma)
    encoded[clipped_near(ldr, blur, size, dark=True)] = 1.0  # the selection rejects clipped input
    return encoded


def clipped_near(ldr: np.ndarray, box: int, size: tuple[int, int], dark: bool = False) -> np.ndarray:
    """(H', W') bool at ``size`` (W', H'): a pixel of the encoded frame ``ldr`` (H, W, 3) within a
    ``box`` x ``box`` window has a channel at 255 (or, with ``dark``, at 0)."""
    darkest, brightest = channel_extremes(ldr)
    clipped = (brightest >= 254.5 / 255) | ((darkest <= 0.5 / 255) if dark else False)
    near = cv2.dilate(clipped.astype(np.uint8), np.ones((box, box), np.uint8))
    return cv2.resize(near, size, interpolation=cv2.INTER_NEAREST) > 0


@dataclass
class FrameResult:
    """What one frame produced: its compensation, the G-buffer (filled), the point cloud as the
    user sees it in the camera's colours (C_t^-1 applied: the feedback view) and sample counts."""

    compensation: FrameCompensation
    gbuffer: SplatBuffer
    feedback: np.ndarray | None = None
    added: int = 0
    removed: int = 0
    normals_found: int = 0
    samples_in: int = 0


def nearest_resample(image: np.ndarray, width: int, height: int) -> np.ndarray:
    """Nearest-neighbour resampling with pixel centres aligned ((x + 0.5) * scale - 0.5), unlike
    OpenCV's INTER_NEAREST, which floors and so shifts the image by up to half a source pixel."""
    src_h, src_w = image.shape[:2]
    columns = np.clip(np.round((np.arange(width) + 0.5) * src_w / width - 0.5).astype(int), 0, src_w - 1)
    rows = np.clip(np.round((np.arange(height) + 0.5) * src_h / height - 0.5).astype(int), 0, src_h - 1)
    return image[rows[:, None], columns[None, :]]


class AcquisitionPipeline:
    """Stateful: feed frames in capture order with :meth:`process`."""

    def __init__(self, camera: PinholeCamera, settings: AcquisitionSettings = AcquisitionSettings(),
                 timer: StepTimer | None = None) -> None:
        self.camera, self.settings = camera, settings
        self.gcamera = camera.scaled(*settings.gbuffer)
        self.grid = HashGrid(settings.capacity, settings.cell_size)
        # splat spatially ordered samples: it pays only where the grid stays the same from frame
        # to frame (augmentation), since every change costs a sort (HashGrid.samples)
        self.spatially_ordered = False
        self.compensator = ColourCompensator(settings.compensation)
        self.timer = timer or StepTimer()
        self.last_corrected: np.ndarray | None = None  # the latest frame in reference space, G-buffer size

    @classmethod
    def against(cls, cloud, camera: PinholeCamera, settings: AcquisitionSettings = AcquisitionSettings(),
                timer: StepTimer | None = None) -> "AcquisitionPipeline":
        """A pipeline that compensates frames against the fixed ``cloud`` (a reconstruction's,
        reference space; :meth:`compensate` only): its samples splat spatially ordered, and C
        starts from the identity."""
        pipeline = cls(camera, settings, timer)
        pipeline.grid = HashGrid.from_cloud(cloud, cell_size=settings.cell_size)
        pipeline.spatially_ordered = True  # the cloud stays as it is
        pipeline.compensator.start_from(np.eye(3))
        return pipeline

    def _samples(self, frame: Frame) -> tuple[PinholeCamera, np.ndarray, NormalSettings]:
        """Depth samples (x, y, depth) and the camera and neighbourhood they are expressed in."""
        if frame.sparse_depth is not None:
            return frame.camera, frame.sparse_depth, self.settings.sparse_normals
        w, h = self.settings.gbuffer
        depth = nearest_resample(frame.depth, w, h)
        stride = self.settings.dense_stride
        sparse = np.zeros_like(depth)
        sparse[::stride, ::stride] = depth[::stride, ::stride]
        rows, columns = np.nonzero(sparse > 0)
        return self.gcamera, np.column_stack([columns, rows, depth[rows, columns]]).astype(np.float32), \
            self.settings.dense_normals

    def compensate(self, frame: Frame) -> tuple[FrameCompensation, SplatBuffer, np.ndarray, np.ndarray, np.ndarray]:
        """The colour steps of one frame: splat the cloud into the G-buffer, fill it, estimate C_t
        and correct the frame. Returns (compensation, filled G-buffer, the frame's linear colours
        at capture and at G-buffer resolution, and corrected into reference space (H, W, 3) at
        G-buffer resolution)."""
        t, s = self.timer, self.settings
        with t.step("get_colour_image"):
            # average in linear light (averaging encoded values would bias dark, and the bias compounds
            # from frame to frame through the reference), then re-encode for the pair selection
            full = gamma_to_linear(frame.colour_ldr, s.gamma)
            linear = cv2.resize(full, s.gbuffer, interpolation=cv2.INTER_AREA)
            small = selection_input(frame.colour_ldr, full, s.gbuffer, s.reference_blur, s.gamma)
        with t.step("gbuffer_splat"):
            buffer = splat(self.gcamera, frame.world_from_camera, self.grid.samples(self.spatially_ordered))
        with t.step("push_pull"):
            filled = buffer.filled()
        with t.step("update_ct"):
            compensation = self.compensator.update(frame.index, small, filled.radiance, filled.coverage)
        with t.step("apply_ct"):
            corrected = apply_transform(linear, compensation.C)
        self.last_corrected = corrected
        return compensation, filled, full, linear, corrected

    def process(self, frame: Frame) -> FrameResult:
        """Run the pipeline on one frame (timed step by step into :attr:`timer`)."""
        compensation, filled, full, linear, _ = self.compensate(frame)
        result = FrameResult(compensation, filled)
        if frame.has_depth and compensation.status == "ok":
            self._fuse(frame, result, full, linear)
        with self.timer.step("apply_ct_inverse"):
            result.feedback = apply_transform(filled.radiance, compensation.C_inverse)
        return result

    def _fuse(self, frame: Frame, result: FrameResult, full: np.ndarray, linear: np.ndarray) -> None:
        """Add the frame's depth samples; ``full`` and ``linear`` are its linear colours at capture
        and at G-buffer resolution."""
        t, s = self.timer, self.settings
        camera, samples, normal_settings = self._samples(frame)
        result.samples_in = len(samples)
        if len(samples) < 3:
            return
        with t.step("nearest_neighbours"):
            bins = bin_samples(camera, samples, normal_settings)
        with t.step("normal_estimation"):
            normals = fit_normals(bins, normal_settings)
        with t.step("add_samples"):
            good = normals.valid
            rays = camera.unproject(samples[good, :2])
            points = rays / rays[:, 2:3] * normals.depth[good, None]
            world = transform_points(frame.world_from_camera, points).astype(np.float32)
            world_normals = transform_directions(frame.world_from_camera, normals.normals[good]).astype(np.float32)
            # a sample's colour: the linear frame at the samples' resolution, box-filtered over 3x3
            # pixels (a single pixel's noise would make the next frames' reference noisy, and the pair
            # selection's filters turn a noisy reference into a biased one)
            source = linear if camera is self.gcamera else full
            if source.shape[:2] != (camera.height, camera.width):
                source = cv2.resize(source, (camera.width, camera.height), interpolation=cv2.INTER_AREA)
            source = cv2.blur(source, (3, 3))
            at = np.clip(np.round(samples[good, :2]).astype(np.int64), 0, [camera.width - 1, camera.height - 1])
            radiance = apply_transform(source[at[:, 1], at[:, 0]], result.compensation.C)
            # a colour with a saturated pixel in its box is only a lower bound of the radiance
            clipped = clipped_near(frame.colour_ldr, 3, (camera.width, camera.height))[at[:, 1], at[:, 0]]
            facing = np.abs(np.sum(normals.normals[good] * rays, axis=1))
            confidence = (normals.neighbours[good] / normal_settings.k * facing).astype(np.float32)
            result.added = self.grid.add(world, world_normals, radiance, confidence, clipped)
            result.normals_found = int(good.sum())
        with t.step("remove_samples"):
            w, h = s.gbuffer
            depth_image = np.zeros((h, w), np.float32)
            gpix = np.clip(np.round(samples[good, :2] * [w / camera.width, h / camera.height]).astype(np.int64), 0,
                           [w - 1, h - 1])
            depth_image[gpix[:, 1], gpix[:, 0]] = normals.depth[good]
            result.removed = self.grid.remove_in_front(self.gcamera, frame.world_from_camera, depth_image,
                                                       s.removal_margin)


__all__ = ["AcquisitionPipeline", "AcquisitionSettings", "FrameResult"]
