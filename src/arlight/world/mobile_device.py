"""A simulated mobile RGB-D camera: auto exposure, auto white balance, response curve, sensor
noise, vignetting, 8-bit output; dense or sparse (Tango-like) depth; optional pose noise.

The colour pipeline per frame t, on linear radiance L (H, W, 3):

    s = clip(e_t * w_t * v * L + noise, 0, 1)        exposure e_t, white-balance gains w_t (3,), vignetting v
    ldr = round(255 * encode(s)) / 255               encode: optional contrast S-curve after gamma 2.2

so between frames i and j the true colour transform of linear values is diag(e_j w_j / (e_i w_i)).
:meth:`MobileDevice.to_radiance` inverts the pipeline given the frame's true state.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from arlight.core.cameras import PinholeCamera, pixel_grid
from arlight.core.colour import gamma_to_linear, linear_to_gamma, luminance


@dataclass(frozen=True)
class DeviceSettings:
    """Parameters of the simulated device (defaults resemble a phone camera with a Tango-like sensor).

    key: metered grey level after exposure; exposure_lag / wb_lag: fraction of the way to the new
    target taken per frame (1 = no smoothing); wb_drift: per-frame random walk of the white
    balance in log units; contrast: strength in [0, 1) of the S-curve after gamma; shot_noise:
    variance per unit signal; read_noise: standard deviation; vignetting: strength of the cos^4
    fall-off in [0, 1]; depth: "dense" or "sparse"; sparse_every: a sparse depth frame every Nth
    frame; sparse_count: (min, max) samples; depth_noise: (a, b) for sigma(z) = a z^2 + b, metres;
    pose_noise: (metres, degrees) standard deviations added to the written poses.
    """

    key: float = 0.18
    exposure_lag: float = 0.35
    wb_lag: float = 0.15
    wb_drift: float = 0.01
    contrast: float = 0.0
    gamma: float = 2.2
    shot_noise: float = 2e-4
    read_noise: float = 1e-3
    vignetting: float = 0.0
    depth: str = "dense"
    sparse_every: int = 5
    sparse_count: tuple[int, int] = (3000, 14000)
    depth_noise: tuple[float, float] = (0.0012, 0.001)
    pose_noise: tuple[float, float] = (0.0, 0.0)
    seed: int = 0

    def to_json(self) -> dict:
        return asdict(self)


@dataclass
class FrameState:
    """The truth of one captured frame: exposure scale e_t and white-balance gains w_t (3,)."""

    exposure: float
    white_balance: np.ndarray

    def gains(self) -> np.ndarray:
        """Per-channel linear gains e_t * w_t, (3,)."""
        return self.exposure * np.asarray(self.white_balance, np.float64)


def true_colour_transform(source: FrameState, target: FrameState) -> np.ndarray:
    """The 3x3 linear colour transform from frame ``source``'s values to frame ``target``'s."""
    return np.diag(target.gains() / source.gains())


@dataclass
class MobileDevice:
    """Stateful device: call :meth:`capture_colour` once per frame, in order."""

    camera: PinholeCamera
    settings: DeviceSettings = field(default_factory=DeviceSettings)

    def __post_init__(self) -> None:
        self._rng = np.random.default_rng(self.settings.seed)
        self._log_exposure: float | None = None
        self._log_wb: np.ndarray | None = None
        self._drift = np.zeros(3)
        self.vignette = self._vignette()
        curve_x = np.linspace(0.0, 1.0, 4097)
        self._curve = (curve_x, self._contrast(curve_x))

    # -- the response curve ------------------------------------------------------------------
    def _contrast(self, x: np.ndarray) -> np.ndarray:
        k = self.settings.contrast
        return (1 - k) * x + k * x * x * (3 - 2 * x)

    def encode(self, signal: np.ndarray) -> np.ndarray:
        """Linear sensor signal in [0, 1] -> encoded value in [0, 1] (gamma, then contrast)."""
        return self._contrast(linear_to_gamma(np.clip(signal, 0.0, 1.0), self.settings.gamma))

    def decode(self, encoded: np.ndarray) -> np.ndarray:
        """Inverse of :meth:`encode`."""
        x, y = self._curve
        return gamma_to_linear(np.interp(encoded, y, x), self.settings.gamma)

    def _vignette(self) -> np.ndarray:
        rays = self.camera.unproject(pixel_grid(self.camera.width, self.camera.height))
        cos4 = rays[:, 2] ** 4
        v = 1.0 - self.settings.vignetting * (1.0 - cos4)
        return v.reshape(self.camera.height, self.camera.width, 1).astype(np.float32)

    # -- auto exposure and white balance ---------------------------------------------------
    def _meter(self, radiance: np.ndarray) -> tuple[float, np.ndarray]:
        """Centre-weighted log-average luminance and grey-world gains of a frame."""
        h, w = radiance.shape[:2]
        yy, xx = np.mgrid[0:h, 0:w]
        weight = np.exp(-(((xx - w / 2) / (0.35 * w)) ** 2 + ((yy - h / 2) / (0.35 * h)) ** 2))
        lum = np.maximum(luminance(radiance), 1e-6)
        log_average = float(np.exp((np.log(lum) * weight).sum() / weight.sum()))
        means = np.maximum((radiance * weight[..., None]).sum((0, 1)) / weight.sum(), 1e-6)
        return log_average, means[1] / means

    def advance(self, radiance: np.ndarray) -> FrameState:
        """Update auto exposure and white balance for a new frame of linear radiance (H, W, 3)."""
        s = self.settings
        metered, grey_world = self._meter(radiance)
        target_exposure, target_wb = np.log(s.key / metered), np.log(grey_world)
        if self._log_exposure is None:
            self._log_exposure, self._log_wb = target_exposure, target_wb.copy()
        else:
            self._log_exposure += s.exposure_lag * (target_exposure - self._log_exposure)
            self._log_wb += s.wb_lag * (target_wb - self._log_wb)
        self._drift += self._rng.normal(0.0, s.wb_drift, 3)
        self._drift[1] = 0.0
        wb = np.exp(self._log_wb + self._drift)
        return FrameState(float(np.exp(self._log_exposure)), wb / wb[1])

    def capture_colour(self, radiance: np.ndarray, state: FrameState | None = None,
                       noise: bool = True) -> tuple[np.ndarray, FrameState]:
        """The 8-bit frame (H, W, 3) float32 in [0, 1] for linear radiance, and the state used.

        ``state`` None advances auto exposure and white balance; ``noise`` False gives the
        noise-free output (for references).
        """
        if state is None:
            state = self.advance(radiance)
        signal = radiance * state.gains().astype(np.float32) * self.vignette
        if noise:
            sigma = np.sqrt(self.settings.shot_noise * np.clip(signal, 0, None) + self.settings.read_noise**2)
            signal = signal + sigma * self._rng.standard_normal(signal.shape)
        encoded = self.encode(signal)
        return (np.round(encoded * 255.0) / 255.0).astype(np.float32), state

    def to_radiance(self, ldr: np.ndarray, state: FrameState) -> np.ndarray:
        """Invert the colour pipeline with the frame's true state: linear radiance (H, W, 3).

        Exact up to quantisation, noise and clipping (pixels at 0 or 1 stay clipped)."""
        return (self.decode(ldr) / (state.gains().astype(np.float32) * self.vignette)).astype(np.float32)

    # -- depth and pose -------------------------------------------------------------------------
    def _depth_sigma(self, z: np.ndarray) -> np.ndarray:
        a, b = self.settings.depth_noise
        return a * z * z + b

    def dense_depth(self, depth: np.ndarray) -> np.ndarray:
        """Noisy dense depth (H, W) metres from the true z-depth (0 stays 0)."""
        noisy = depth + self._depth_sigma(depth) * self._rng.standard_normal(depth.shape)
        return np.where(depth > 0, np.maximum(noisy, 1e-3), 0.0).astype(np.float32)

    def sparse_depth(self, depth: np.ndarray, albedo: np.ndarray, glossy: np.ndarray) -> np.ndarray:
        """Tango-like samples (N, 3): (x pixel, y pixel, metres), with dropouts on dark and glossy
        surfaces and where nothing was hit; N is drawn from ``sparse_count`` before dropouts."""
        low, high = self.settings.sparse_count
        count = int(self._rng.integers(low, high + 1))
        h, w = depth.shape
        xy = self._rng.uniform([-0.5, -0.5], [w - 0.5, h - 0.5], (count, 2))
        column, row = np.clip(np.round(xy).astype(int), 0, [w - 1, h - 1]).T
        z = depth[row, column]
        darkness = np.clip(1.0 - luminance(albedo[row, column]) / 0.08, 0.0, 1.0)
        drop = (z <= 0) | (self._rng.uniform(size=count) < np.maximum(darkness, 0.9 * glossy[row, column]))
        z = z + self._depth_sigma(z) * self._rng.standard_normal(count)
        keep = ~drop & (z > 0)
        return np.column_stack([xy[keep], z[keep]]).astype(np.float32)

    def is_depth_frame(self, index: int) -> bool:
        return self.settings.depth == "dense" or index % self.settings.sparse_every == 0

    def noisy_pose(self, pose: np.ndarray) -> np.ndarray:
        """The pose as the device's tracker reports it (with the configured noise)."""
        metres, degrees = self.settings.pose_noise
        if metres == 0 and degrees == 0:
            return pose
        noisy = pose.copy()
        noisy[:3, :3] = Rotation.from_rotvec(np.radians(degrees) * self._rng.standard_normal(3)).as_matrix() @ pose[:3, :3]
        noisy[:3, 3] += metres * self._rng.standard_normal(3)
        return noisy
