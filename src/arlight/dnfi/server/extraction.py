"""``arlight dnfi extract``: run the server over a rig recording and write the LightModel stream.

``DIR/models.arlm`` holds one record per update: a u32 little-endian byte count, then the
message (docs/light-model.md). ``DIR/timing.json`` has the median ms per step (table 5.1).
"""

from __future__ import annotations

import json
import struct
from collections.abc import Callable, Iterator
from pathlib import Path

from arlight.dnfi.codec import decode, encode
from arlight.dnfi.light_model import LightModel
from arlight.dnfi.server.pipeline import LightServer, ServerSettings
from arlight.dnfi.server.recording import RigRecording

STREAM = "models.arlm"


def extract(recording: RigRecording, out: Path, settings: ServerSettings = ServerSettings(),
            on_frame: Callable[[], None] | None = None) -> tuple[list[LightModel], LightServer]:
    """One LightModel per time step of the recording, appended to ``out/models.arlm`` as it is made.
    A camera's unusable frame (``recording.skipped`` names it) lets its last frame stand; a time
    step before every camera has delivered a usable frame is skipped (and counted there)."""
    out.mkdir(parents=True, exist_ok=True)
    server = LightServer.for_recording(recording, settings)
    models = []
    with open(out / STREAM, "wb") as stream:
        for index in range(len(recording.frames)):
            images = recording.images(index)
            missing = server.missing_cameras(images)
            if missing:
                recording.skipped.append((index, missing[0], f"time step {index} left out: camera(s) "
                                          f"{', '.join(map(str, missing))} have no usable frame yet"))
                if on_frame is not None:
                    on_frame()
                continue
            model, _ = server.update(images, timestamp=float(index))
            message = encode(model)
            stream.write(struct.pack("<I", len(message)) + message)
            stream.flush()
            models.append(model)
            if on_frame is not None:
                on_frame()
    if not models:
        raise ValueError(f"{recording.root}: no time step had a usable frame from every camera "
                         f"({len(recording.skipped)} frames skipped; first: {recording.skipped[0][2]})")
    (out / "timing.json").write_text(json.dumps({"steps_ms": server.timer.medians_ms(), "skipped_frames": [
        {"time_step": i, "camera": k, "reason": reason} for i, k, reason in recording.skipped]}, indent=1))
    return models, server


def read_stream(path: str | Path, max_message: int = 1 << 20) -> Iterator[LightModel]:
    """The LightModels of a ``models.arlm`` stream (each record checked by the codec)."""
    data = Path(path).read_bytes()
    offset = 0
    while offset < len(data):
        if offset + 4 > len(data):
            raise ValueError(f"{path}: truncated record header at byte {offset}")
        (size,) = struct.unpack_from("<I", data, offset)
        if size > max_message or offset + 4 + size > len(data):
            raise ValueError(f"{path}: record at byte {offset} claims {size} bytes")
        yield decode(data[offset + 4:offset + 4 + size])
        offset += 4 + size
