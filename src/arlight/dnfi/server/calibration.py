"""Photometric calibration of the server's HDR cameras (thesis 5.1.1): the camera response from
an exposure stack (OpenCV's photo module, Debevec and Malik 1997), merging a stack into HDR
radiance, and a 3x3 colour matrix fitted to a ColorChecker's reference values (colour-science).

OpenCV's triangle weights are not zero at 0 and 255 (opencv issue 24966), so clipped pixels
would leak into its MergeDebevec; :func:`merge_hdr` uses weights that vanish at both ends.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

os.environ.setdefault("COLOUR_SCIENCE__FILTER_USAGE_WARNINGS", "True")

import colour  # noqa: E402

from arlight.core.image_io import read_raw  # noqa: E402


class CalibrationError(ValueError):
    """An exposure stack or its list is unusable; the message names the file."""


def read_exposure_list(path: str | Path) -> list[tuple[Path, float]]:
    """Parse an HDRShop-style list, ``name 1/shutter [...]`` per line (``#`` comments):
    returns (image path, exposure time in seconds), in file order."""
    path = Path(path)
    entries = []
    for number, line in enumerate(path.read_text().splitlines(), start=1):
        fields = line.split("#")[0].split()
        if len(fields) < 2:
            continue
        try:
            inverse_shutter = float(fields[1])
        except ValueError as error:
            raise CalibrationError(f"{path}:{number}: {fields[1]!r} is not a number") from error
        if inverse_shutter <= 0:
            raise CalibrationError(f"{path}:{number}: exposure must be positive")
        entries.append((path.parent / fields[0], 1.0 / inverse_shutter))
    if len(entries) < 2:
        raise CalibrationError(f"{path}: a stack needs at least two exposures")
    return entries


def exif_exposure_time(path: str | Path) -> float:
    """Exposure time in seconds from a JPEG's EXIF (tag 33434); CalibrationError if absent."""
    from PIL import Image

    with Image.open(path) as image:
        value = image.getexif().get_ifd(0x8769).get(33434)
    if value is None or float(value) <= 0:
        raise CalibrationError(f"{path}: no exposure time in the EXIF data")
    return float(value)


def patch_colours(image: np.ndarray, centres: np.ndarray, half: int = 1) -> np.ndarray:
    """Mean colour (N, 3) of (2 half + 1)^2 pixel windows at patch centres (N, 2) (x, y)."""
    out = []
    for x, y in np.round(np.asarray(centres)).astype(int):
        out.append(image[y - half:y + half + 1, x - half:x + half + 1].reshape(-1, image.shape[2]).mean(axis=0))
    return np.asarray(out, np.float32)


def load_stack(entries: list[tuple[Path, float]]) -> tuple[list[np.ndarray], np.ndarray]:
    """8-bit RGB images (H, W, 3) uint8 and exposure times (N,) float32 of a stack."""
    images = []
    for image_path, _ in entries:
        image = read_raw(image_path)
        if image.dtype != np.uint8 or image.ndim != 3:
            raise CalibrationError(f"{image_path}: expected an 8-bit colour image")
        images.append(np.ascontiguousarray(image[..., :3]))
    if len({i.shape for i in images}) != 1:
        raise CalibrationError("the images of a stack must have one size")
    return images, np.array([t for _, t in entries], np.float32)


def recover_response(images: list[np.ndarray], times: np.ndarray, samples: int = 70,
                     smoothness: float = 10.0) -> np.ndarray:
    """The inverse response: relative exposure for each 8-bit value, (256, 3) float32 (OpenCV's
    CalibrateDebevec; RGB channel order)."""
    calibrate = cv2.createCalibrateDebevec(samples=samples, lambda_=smoothness, random=False)
    bgr = [np.ascontiguousarray(i[..., ::-1]) for i in images]
    return calibrate.process(bgr, np.asarray(times, np.float32))[:, 0, ::-1].copy()


def hat_weights(low: int = 2, high: int = 253) -> np.ndarray:
    """Per-value weights (256,): a hat that is zero at and below ``low`` and at and above ``high``."""
    z = np.arange(256, dtype=np.float32)
    return np.clip(np.minimum(z - low, high - z), 0.0, None)


def merge_hdr(images: list[np.ndarray], times: np.ndarray, response: np.ndarray, low: int = 2,
              high: int = 253) -> np.ndarray:
    """Relative radiance (H, W, 3) float32: the weighted mean of response[z] / t over the stack.

    Pixels clipped in every exposure take the shortest exposure's value if bright, the longest's
    if dark."""
    weights = hat_weights(low, high)
    total = np.zeros(images[0].shape, np.float64)
    weight_sum = np.zeros(images[0].shape, np.float64)
    channel = np.arange(3)
    for image, t in zip(images, times):
        w = weights[image]
        total += w * response[image, channel] / t
        weight_sum += w
    shortest, longest = int(np.argmin(times)), int(np.argmax(times))
    fallback = np.where(images[shortest] >= high, response[images[shortest], channel] / times[shortest],
                        response[images[longest], channel] / times[longest])
    return np.where(weight_sum > 0, total / np.maximum(weight_sum, 1e-12), fallback).astype(np.float32)


def colour_checker_reference(name: str = "ColorChecker24 - After November 2014") -> np.ndarray:
    """The 24 patches as linear sRGB (D65, chromatically adapted with CAT02): (24, 3) float32."""
    checker = colour.CCS_COLOURCHECKERS[name]
    xyy = np.array(list(checker.data.values()))
    xyz = colour.xyY_to_XYZ(xyy)
    rgb = colour.XYZ_to_RGB(xyz, "sRGB", illuminant=checker.illuminant, chromatic_adaptation_transform="CAT02")
    return np.asarray(rgb, np.float32)


def fit_colour_matrix(measured: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """The 3x3 matrix M with reference ~ M measured (least squares over patches (N, 3))."""
    measured, reference = np.asarray(measured, np.float64), np.asarray(reference, np.float64)
    if measured.shape != reference.shape or measured.shape[0] < 3:
        raise CalibrationError("need at least three patches, measured and reference alike")
    solution, *_ = np.linalg.lstsq(measured, reference, rcond=None)
    return solution.T


def stack_entries(source: str | Path) -> list[tuple[Path, float]]:
    """An exposure stack: an HDRShop-style list file, or a folder of JPEGs whose EXIF gives the
    exposure times (sorted by time)."""
    source = Path(source)
    if source.is_file():
        return read_exposure_list(source)
    if not source.is_dir():
        raise CalibrationError(f"{source}: no such exposure list or folder")
    images = sorted(p for p in source.iterdir() if p.suffix.lower() in (".jpg", ".jpeg"))
    if len(images) < 2:
        raise CalibrationError(f"{source}: a stack needs at least two JPEGs with EXIF exposure times")
    return sorted(((p, exif_exposure_time(p)) for p in images), key=lambda entry: entry[1])


def checker_centres(first: tuple[float, float], last: tuple[float, float], columns: int = 6,
                    rows: int = 4) -> np.ndarray:
    """Patch centres (rows * columns, 2) (x, y) of an axis-aligned ColorChecker from the centres
    of its first (dark skin) and last (black) patch, in reading order."""
    xs = np.linspace(first[0], last[0], columns)
    ys = np.linspace(first[1], last[1], rows)
    return np.stack(np.meshgrid(xs, ys), axis=-1).reshape(-1, 2)


@dataclass
class Calibration:
    """A camera's photometric calibration: the inverse response (256, 3) (relative exposure per
    8-bit value) and the colour matrix (3, 3) from its linear RGB to linear sRGB; ``error``: the
    median patch residual relative to the white patch."""

    response: np.ndarray
    colour_matrix: np.ndarray
    error: float

    def to_json(self) -> dict:
        return {"format": "arlight-calibration", "version": 1, "response": self.response.tolist(),
                "colour_matrix": self.colour_matrix.tolist(), "median_patch_error": self.error}

    @classmethod
    def read(cls, path: str | Path) -> Calibration:
        """Read a calibration file; raises :class:`CalibrationError` naming the file and key."""
        path = Path(path)
        try:
            data = json.loads(path.read_text())
            response = np.asarray(data["response"], np.float32)
            matrix = np.asarray(data["colour_matrix"], np.float64)
        except FileNotFoundError as error:
            raise CalibrationError(f"{path}: no such file") from error
        except (KeyError, TypeError, ValueError) as error:
            raise CalibrationError(f"{path}: malformed ({type(error).__name__}: {error})") from error
        if response.shape != (256, 3) or matrix.shape != (3, 3) or not np.all(np.isfinite(matrix)):
            raise CalibrationError(f"{path}: needs a (256, 3) response and a finite 3x3 colour_matrix")
        return cls(response, matrix, float(data.get("median_patch_error", float("nan"))))


def calibrate(entries: list[tuple[Path, float]], centres: np.ndarray) -> tuple[Calibration, np.ndarray]:
    """Response, merged HDR image (H, W, 3) and colour matrix of a stack showing a ColorChecker
    whose 24 patch centres (24, 2) are given."""
    images, times = load_stack(entries)
    response = recover_response(images, times)
    hdr = merge_hdr(images, times, response)
    measured = patch_colours(hdr, centres)
    reference = colour_checker_reference()
    matrix = fit_colour_matrix(measured, reference)
    error = np.linalg.norm(measured @ matrix.T - reference, axis=1) / np.linalg.norm(reference[18])
    return Calibration(response, matrix, float(np.median(error))), hdr
