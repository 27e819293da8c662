"""Moving arrays between NumPy (host) and the active Dr.Jit variant (device).

A Dr.Jit kernel reading memory that is not 64-byte aligned is compiled with unaligned loads,
which makes it a different kernel: a frame's kernels came out in many variants, each compiled
anew (a Dr.Jit "cache miss"). Dr.Jit maps NumPy's memory (16-byte aligned)
where it can, so arrays sent to the device are copied into memory Dr.Jit allocated; and
3-vectors come back component by component (see :func:`host`)."""

from __future__ import annotations

import numpy as np

from arlight.core.backend import dr, mi


def _owned(column: np.ndarray):
    """A 1D float32 array in memory Dr.Jit allocated: the mapped NumPy memory times an opaque 1
    (dr.copy and an identity gather are optimised away and leave the mapped memory in place)."""
    column = np.ascontiguousarray(column, np.float32)
    if column.size == 0:  # nothing to align, and a width-1 factor cannot meet width 0
        return mi.Float()
    owned = mi.Float(column) * dr.opaque(mi.Float, 1.0)
    dr.eval(owned)
    return owned


def uints(array: np.ndarray):
    """(N,) -> mi.UInt32 in memory Dr.Jit allocated (the mapped NumPy memory plus an opaque 0)."""
    array = np.ascontiguousarray(array, np.uint32)
    if array.size == 0:
        return mi.UInt32()
    owned = mi.UInt32(array) + dr.opaque(mi.UInt32, 0)
    dr.eval(owned)
    return owned


def points(array: np.ndarray):
    """(N, 3) -> mi.Point3f."""
    return mi.Point3f(*[_owned(c) for c in np.asarray(array).T])


def vectors(array: np.ndarray):
    """(N, 3) -> mi.Vector3f."""
    return mi.Vector3f(*[_owned(c) for c in np.asarray(array).T])


def rays(origins: np.ndarray, directions: np.ndarray):
    """(N, 3) origins and directions -> mi.Ray3f."""
    return mi.Ray3f(points(origins), vectors(directions))


def floats(array: np.ndarray):
    """(N,) -> mi.Float."""
    return _owned(np.asarray(array))


FIXED_POINT = float(1 << 26)
"""Units per 1 of :func:`exact_sums`: 1.5e-8 steps, and sums up to 1.4e11 in an int64."""


def exact_sums(values, index, active, slots: int) -> np.ndarray:
    """Sums ``(slots, V)`` (float64) of V per-lane values (mi.Float each) into the slots ``index``
    (mi.UInt32, one per lane) of the ``active`` lanes, the same in any order: each value is
    rounded to 1 / FIXED_POINT and added as an int64. The threads' float adds gave sums that
    differed in their last bits from run to run (the same capture reconstructed twice differed
    from its 6th frame on, and the caches keyed by the cloud's hash missed)."""
    count = len(values)
    sums = dr.zeros(mi.Int64, slots * count)
    base = index * count
    for k, value in enumerate(values):
        dr.scatter_reduce(dr.ReduceOp.Add, sums, mi.Int64(dr.round(value * FIXED_POINT)), base + k, active)
    dr.eval(sums)
    return np.asarray(sums).reshape(slots, count) / FIXED_POINT


def host(value, dtype=np.float64) -> np.ndarray:
    """A Dr.Jit array back on the host: (N, 3) for 3-vectors and colours, (N,) for scalars.

    Evaluated first and read component by component: converting a 3-vector whole fuses a scatter
    into one packed buffer (offsets N and 2N compiled in as literals) into the kernel that
    computes it, which made that kernel different for every lane count."""
    dr.eval(value)
    if dr.depth_v(value) == 1:
        return np.asarray(value, dtype)
    return np.stack([np.asarray(component, dtype) for component in value], axis=1)


def block_means(value, block: int) -> np.ndarray:
    """Means over consecutive runs of ``block`` lanes of a device Float or 3-vector, on the host:
    (N / block,) or (N / block, 3) float64. Summed on the device, so 1 / block of the data comes
    back; NumPy's mean over the middle axis of an (N, block, 3) array was the slowest step of the
    NEI material estimation. All components are evaluated together first (read one by one, a ray
    query behind them would run once per component)."""
    dr.eval(value)
    if dr.depth_v(value) == 1:
        return np.asarray(dr.block_sum(value, block), np.float64) / block
    return np.stack([np.asarray(dr.block_sum(component, block), np.float64) for component in value], axis=1) / block


def take(value, index):
    """Lanes ``index`` (mi.UInt32) of a device array: Float, or a 3-vector type gathered per component."""
    if dr.depth_v(value) == 1:
        return dr.gather(type(value), value, index)
    return type(value)(*[dr.gather(type(component), component, index) for component in value])
