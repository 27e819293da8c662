"""Writing videos that browsers play: H.264 (libx264) in an MP4 container through PyAV, 8-bit
4:2:0 (``yuv420p``, the profile every browser decodes), with the index at the front of the file
(``+faststart``) so a page can start playing before the whole file has arrived."""

from __future__ import annotations

from collections.abc import Iterable
from fractions import Fraction
from pathlib import Path

import av
import numpy as np


def write_mp4(path: Path, frames: Iterable[np.ndarray], fps: float = 10.0, crf: int = 18) -> int:
    """Encode ``frames`` into the MP4 file ``path``.

    Args:
        path: the file to write (its folder is created).
        frames: (H, W, 3) images of one size, uint8 or float in [0, 1] (sRGB-encoded RGB). An
            odd width or height is padded by one edge pixel (4:2:0 needs even sizes).
        fps: frames per second.
        crf: libx264's constant rate factor (0 lossless, 18 visually lossless, 23 its default).

    Returns:
        The number of frames written (0 writes no file).
    """
    path = Path(path)
    container, stream, count = None, None, 0
    try:
        for frame in frames:
            image = _to_uint8(frame)
            if container is None:
                path.parent.mkdir(parents=True, exist_ok=True)
                container = av.open(str(path), "w", options={"movflags": "+faststart"})
                stream = container.add_stream("libx264", rate=Fraction(fps).limit_denominator(1001),
                                              options={"crf": str(crf)})
                stream.height, stream.width = image.shape[0] + image.shape[0] % 2, image.shape[1] + image.shape[1] % 2
                stream.pix_fmt = "yuv420p"
            padded = np.pad(image, ((0, stream.height - image.shape[0]), (0, stream.width - image.shape[1]), (0, 0)),
                            mode="edge")
            for packet in stream.encode(av.VideoFrame.from_ndarray(padded, format="rgb24")):
                container.mux(packet)
            count += 1
        if container is not None:
            for packet in stream.encode():
                container.mux(packet)
    finally:
        if container is not None:
            container.close()
    return count


def _to_uint8(frame: np.ndarray) -> np.ndarray:
    image = np.asarray(frame)
    if image.ndim != 3 or image.shape[2] != 3:
        raise ValueError(f"a video frame is (H, W, 3), got shape {image.shape}")
    if image.dtype != np.uint8:
        image = np.round(np.clip(image, 0.0, 1.0) * 255.0).astype(np.uint8)
    return np.ascontiguousarray(image)


class VideoFrames:
    """Frames of a video file, decoded on demand (PyAV): reading them in order decodes the file
    once; going back restarts the decoder.

    Args:
        path: the video (any container and codec FFmpeg reads, e.g. a phone's H.264 or HEVC MP4).
    """

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self._container, self._frames, self._next = None, None, 0

    def frame(self, index: int) -> np.ndarray:
        """Frame ``index`` (0-based, in decoding order): (H, W, 3) float32 sRGB values in [0, 1];
        ValueError naming the file if it cannot be decoded or has fewer frames."""
        if self._frames is None or index < self._next:
            self._restart()
        try:
            while True:
                image = next(self._frames)
                self._next += 1
                if self._next - 1 == index:
                    return image.to_ndarray(format="rgb24").astype(np.float32) / 255.0
        except StopIteration:
            raise ValueError(f"{self.path}: has {self._next} frames, frame {index} asked for") from None
        except av.FFmpegError as error:
            raise ValueError(f"{self.path}: cannot decode frame {index} ({error})") from error

    def _restart(self) -> None:
        self.close()
        try:
            self._container = av.open(str(self.path))
            self._frames = self._container.decode(video=0)
        except (av.FFmpegError, OSError) as error:
            raise ValueError(f"{self.path}: cannot open video ({error})") from error
        self._next = 0

    def close(self) -> None:
        """Release the decoder (reopened by the next :meth:`frame`)."""
        if self._container is not None:
            self._container.close()
        self._container, self._frames = None, None
