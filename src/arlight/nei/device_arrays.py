"""Moving arrays between NumPy (host) and the active Dr.Jit variant (device).

Arrays sent to the device are copied into memory Dr.Jit allocated, and evaluated. Dr.Jit maps
NumPy's memory where it can, and a kernel reading memory that is not 64-byte aligned is
compiled with unaligned loads: a different kernel, so that a frame's kernels came out in
many variants, each compiled anew (a Dr.Jit "cache miss" of 50 to 600 ms)."""

from __future__ import annotations

import numpy as np

from arlight.core.backend import mitsuba


def _owned(column: np.ndarray):
    """A 1D float32 array in memory Dr.Jit allocated (a gather from the mapped NumPy memory)."""
    mi = mitsuba()
    import drjit as dr

    mapped = mi.Float(np.ascontiguousarray(column, np.float32))
    owned = dr.gather(mi.Float, mapped, dr.arange(mi.UInt32, len(column)))
    dr.eval(owned)
    return owned


def points(array: np.ndarray):
    """(N, 3) -> mi.Point3f."""
    return mitsuba().Point3f(*[_owned(c) for c in np.asarray(array).T])


def vectors(array: np.ndarray):
    """(N, 3) -> mi.Vector3f."""
    return mitsuba().Vector3f(*[_owned(c) for c in np.asarray(array).T])


def floats(array: np.ndarray):
    """(N,) -> mi.Float."""
    return _owned(np.asarray(array))


def host(value) -> np.ndarray:
    """A Dr.Jit array back on the host: (N, 3) for 3-vectors and colours, (N,) for scalars, float64."""
    array = np.asarray(value, np.float64)
    return array.T.copy() if array.ndim == 2 else array


def take(value, index):
    """Lanes ``index`` (mi.UInt32) of a device array: Float, or a 3-vector type gathered per component."""
    import drjit as dr

    if dr.depth_v(value) == 1:
        return dr.gather(type(value), value, index)
    return type(value)(*[dr.gather(type(component), component, index) for component in value])
