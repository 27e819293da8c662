"""The LightModel wire format, version 1 (little-endian; documented in docs/light-model.md).

    header, 32 bytes:  magic "ARLM" | version u16 | flags u16 (0) | sequence u32 | timestamp f64 |
                       VAL count u16 | object count u16 | payload bytes u32 | CRC-32 u32
    per VAL, 32 bytes: position 3 x f32 | normal 2 x i16 (octahedral) | intensity 3 x f32 | area f32
    per object, 108 bytes: 9 x 3 f32 SH coefficients (radiance, coefficient-major, RGB inner)

The CRC-32 (zlib) covers the header with its CRC field zeroed and the payload. Decoding checks
sizes against the counts before it allocates anything, bounds the counts, and verifies the
CRC and the values, so malformed bytes raise :class:`LightModelError` and never more.
"""

from __future__ import annotations

import struct
import zlib

import numpy as np

from arlight.dnfi.light_model import LightModel

MAGIC = b"ARLM"
VERSION = 1
HEADER = struct.Struct("<4sHHIdHHII")
VAL_BYTES = 32
SH_BYTES = 9 * 3 * 4
MAX_VALS = 4096
MAX_OBJECTS = 256
_VAL = np.dtype([("position", "<f4", 3), ("normal", "<i2", 2), ("intensity", "<f4", 3), ("area", "<f4")])
assert HEADER.size == 32 and _VAL.itemsize == VAL_BYTES


class LightModelError(ValueError):
    """Bytes that are not a valid LightModel message; the message says what is wrong."""


def encoded_size(vals: int, objects: int) -> int:
    """Bytes of a message with ``vals`` VALs and ``objects`` SH sets."""
    return HEADER.size + VAL_BYTES * vals + SH_BYTES * objects


def octahedral_encode(normals: np.ndarray) -> np.ndarray:
    """Unit vectors (N, 3) -> (N, 2) int16 octahedral coordinates (Cigolle et al. 2014)."""
    n = np.asarray(normals, np.float64)
    n = n / np.maximum(np.abs(n).sum(axis=1, keepdims=True), 1e-12)
    xy = n[:, :2].copy()
    lower = n[:, 2] < 0
    flipped = (1.0 - np.abs(xy[:, ::-1])) * np.where(xy >= 0, 1.0, -1.0)
    xy[lower] = flipped[lower]
    return np.round(np.clip(xy, -1, 1) * 32767).astype("<i2")


def octahedral_decode(codes: np.ndarray) -> np.ndarray:
    """Inverse of :func:`octahedral_encode`: (N, 2) int16 -> (N, 3) float32 unit vectors.

    Clients decode every message, and for a few dozen VALs NumPy's per-call overhead is the cost,
    so the work runs on one contiguous (3, N) buffer (ops on strided views cost more)."""
    v = np.empty((3, len(codes)), np.float64)
    xy = v[:2]
    np.multiply(codes.T, 1.0 / 32767.0, out=xy)
    a = np.abs(xy)
    np.subtract(1.0, a[0], out=v[2])
    v[2] -= a[1]
    xy -= np.copysign(np.minimum(v[2], 0.0), xy)  # fold the lower hemisphere: sign(x) (1 - |y|)
    v *= 1.0 / np.sqrt(np.square(v).sum(axis=0))
    return v.T.astype(np.float32)


def encode(model: LightModel) -> bytes:
    """The model as one binary message."""
    if model.count > MAX_VALS or len(model.sh) > MAX_OBJECTS:
        raise LightModelError(f"at most {MAX_VALS} VALs and {MAX_OBJECTS} objects fit a message")
    vals = np.zeros(model.count, _VAL)
    vals["position"] = model.positions
    vals["normal"] = octahedral_encode(model.normals) if model.count else np.zeros((0, 2))
    vals["intensity"] = model.intensity
    vals["area"] = model.area
    payload = vals.tobytes() + np.ascontiguousarray(model.sh, "<f4").tobytes()
    header = HEADER.pack(MAGIC, VERSION, 0, model.sequence & 0xFFFFFFFF, float(model.timestamp), model.count,
                         len(model.sh), len(payload), 0)
    crc = zlib.crc32(payload, zlib.crc32(header))
    return header[:-4] + struct.pack("<I", crc) + payload


def decode(data: bytes | bytearray | memoryview) -> LightModel:
    """Parse a message; raises :class:`LightModelError` on anything malformed."""
    data = bytes(data)
    if len(data) < HEADER.size:
        raise LightModelError(f"message of {len(data)} bytes is shorter than the {HEADER.size}-byte header")
    magic, version, flags, sequence, timestamp, vals, objects, payload_size, crc = HEADER.unpack_from(data)
    if magic != MAGIC:
        raise LightModelError(f"bad magic {magic!r} (expected {MAGIC!r})")
    if version != VERSION:
        raise LightModelError(f"unsupported version {version} (this build reads version {VERSION})")
    if flags != 0:
        raise LightModelError(f"unknown flags {flags:#x}")
    if vals > MAX_VALS or objects > MAX_OBJECTS:
        raise LightModelError(f"{vals} VALs / {objects} objects exceed the limits {MAX_VALS} / {MAX_OBJECTS}")
    expected = VAL_BYTES * vals + SH_BYTES * objects
    if payload_size != expected or len(data) != HEADER.size + expected:
        raise LightModelError(f"payload is {len(data) - HEADER.size} bytes (header says {payload_size}); "
                              f"{vals} VALs and {objects} objects need {expected}")
    header = data[:HEADER.size - 4] + b"\0\0\0\0"
    if zlib.crc32(data[HEADER.size:], zlib.crc32(header)) != crc:
        raise LightModelError("checksum mismatch: the message is corrupt")
    # a VAL is 8 words: position in words 0-2, the int16 normal pair in word 3, intensity 4-6, area 7
    words = np.frombuffer(data, "<f4", count=8 * vals, offset=HEADER.size).reshape(vals, 8)
    positions, radiometry = words[:, :3].copy(), words[:, 4:].copy()
    coefficients = np.frombuffer(data, "<f4", count=objects * 27, offset=HEADER.size + VAL_BYTES * vals)
    if not (np.isfinite(positions).all() and np.isfinite(radiometry).all() and np.isfinite(coefficients).all()
            and np.isfinite(timestamp)):
        raise LightModelError("non-finite values in the message")
    if vals and radiometry.min() < 0:
        raise LightModelError("negative VAL area or intensity")
    codes = np.frombuffer(data, "<i2", count=16 * vals, offset=HEADER.size).reshape(vals, 16)[:, 6:8]
    return LightModel(positions, octahedral_decode(codes), radiometry[:, :3], radiometry[:, 3],
                      coefficients.reshape(objects, 9, 3).copy(), sequence, timestamp)
