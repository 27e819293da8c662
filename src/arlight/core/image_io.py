"""Image files: LDR (PNG, JPEG) and HDR (OpenEXR, Radiance .hdr) with float values kept.

Images are ``(H, W, C)`` float32, row 0 at the top. LDR files are returned as stored (encoded
values scaled to [0, 1], no transfer function applied); HDR files as linear floats.
EXR goes through the ``openexr`` package (OpenCV 5 cannot write it); Radiance HDR through
OpenCV, which reads and writes RGBE as float32 (imageio would return 8-bit RGBE data).
"""

from __future__ import annotations

from pathlib import Path

import cv2
import imageio.v3 as iio
import numpy as np
import OpenEXR

LDR_SUFFIXES = {".png", ".jpg", ".jpeg"}
PNG_LEVEL = 1
"""zlib compression level of written PNGs (0 none to 9 smallest)."""


class ImageError(ValueError):
    """An image file could not be read or written; the message names the file."""


def read_image(path: str | Path) -> np.ndarray:
    """Read PNG/JPEG (-> [0, 1]), EXR or HDR (-> linear) as ``(H, W, C)`` float32.

    8-bit files are divided by 255, 16-bit PNGs by 65535. Grey images get C = 1.
    Raises :class:`ImageError` naming the file if it is missing, truncated or not an image.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if not path.is_file():
        raise ImageError(f"{path}: no such image file")
    try:
        if suffix == ".exr":
            return _read_exr(path)
        if suffix == ".hdr":
            data = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
            if data is None:
                raise ImageError(f"{path}: not a readable Radiance HDR file")
            return np.ascontiguousarray(data[..., ::-1], np.float32)
        data = iio.imread(path, plugin="pillow")
    except ImageError:
        raise
    except Exception as error:  # decoders raise OSError, ValueError, SyntaxError, ...
        raise ImageError(f"{path}: cannot decode image ({type(error).__name__}: {error})") from error
    return _to_float(path, data)


def read_raw(path: str | Path) -> np.ndarray:
    """Read an image's stored integer values unchanged (e.g. a uint16 depth PNG), ``(H, W[, C])``."""
    path = Path(path)
    if not path.is_file():
        raise ImageError(f"{path}: no such image file")
    try:
        return iio.imread(path, plugin="pillow")
    except Exception as error:
        raise ImageError(f"{path}: cannot decode image ({type(error).__name__}: {error})") from error


def image_size(path: str | Path) -> tuple[int, int]:
    """(width, height) of a PNG/JPEG from its header, without decoding the pixels."""
    from PIL import Image

    try:
        with Image.open(path) as image:
            return image.size
    except (OSError, ValueError) as error:
        raise ImageError(f"{path}: cannot read image header ({error})") from error


def _to_float(path: Path, data: np.ndarray) -> np.ndarray:
    if data.ndim == 2:
        data = data[..., None]
    if data.dtype == np.uint8:
        return data.astype(np.float32) / 255.0
    if data.dtype == np.uint16:
        return data.astype(np.float32) / 65535.0
    if np.issubdtype(data.dtype, np.floating):
        return data.astype(np.float32)
    raise ImageError(f"{path}: unsupported pixel type {data.dtype}")


def _read_exr(path: Path) -> np.ndarray:
    with OpenEXR.File(str(path)) as exr:
        channels = exr.channels()
        if "RGBA" in channels or "RGB" in channels:
            pixels = channels["RGBA" if "RGBA" in channels else "RGB"].pixels
        else:
            names = [n for n in ("R", "G", "B", "A", "Y", "Z") if n in channels] or sorted(channels)
            pixels = np.stack([channels[n].pixels for n in names], axis=-1)
    pixels = np.asarray(pixels, np.float32)
    return pixels[..., None] if pixels.ndim == 2 else pixels


def write_image(path: str | Path, image: np.ndarray) -> Path:
    """Write ``(H, W[, C])`` float data; the suffix picks the format.

    .exr: float32, channels R, G, B (A) or Y. .hdr: RGBE. .png/.jpg: values clipped to [0, 1]
    and quantised to 8 bits (encode with a transfer function first if the data is linear).
    Parent folders are created. Returns the path.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    image = np.asarray(image, np.float32)
    if image.ndim == 2:
        image = image[..., None]
    suffix = path.suffix.lower()
    if suffix == ".exr":
        names = {1: "Y", 3: "RGB", 4: "RGBA"}.get(image.shape[2])
        if names is None:
            raise ImageError(f"{path}: cannot store {image.shape[2]} channels in EXR (use 1, 3 or 4)")
        header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
        pixels = image[..., 0] if names == "Y" else image
        with OpenEXR.File(header, {names: np.ascontiguousarray(pixels)}) as exr:
            exr.write(str(path))
    elif suffix == ".hdr":
        rgb = np.repeat(image, 3, axis=2) if image.shape[2] == 1 else image[..., :3]
        if not cv2.imwrite(str(path), np.ascontiguousarray(rgb[..., ::-1])):
            raise ImageError(f"{path}: OpenCV could not write the HDR file")
    elif suffix in LDR_SUFFIXES:
        quantised = np.round(np.clip(image, 0.0, 1.0) * 255.0).astype(np.uint8)
        # PNG at zlib level 1: a few times faster to write than Pillow's default 6, for a
        # slightly larger file (frames are written every frame of a capture or an augmentation)
        options = {"compress_level": PNG_LEVEL} if suffix == ".png" else {}
        iio.imwrite(path, quantised[..., 0] if quantised.shape[2] == 1 else quantised, plugin="pillow", **options)
    else:
        raise ImageError(f"{path}: unknown image type {suffix!r} (use .png, .jpg, .exr or .hdr)")
    return path


def write_raw(path: str | Path, data: np.ndarray) -> Path:
    """Write integer data unchanged (e.g. a uint16 depth PNG)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    iio.imwrite(path, np.asarray(data), plugin="pillow")
    return path
