"""Moving arrays between NumPy (host) and the active Dr.Jit variant (device)."""

from __future__ import annotations

import numpy as np

from arlight.core.backend import mitsuba


def points(array: np.ndarray):
    """(N, 3) -> mi.Point3f."""
    return mitsuba().Point3f(*np.asarray(array, np.float32).T)


def vectors(array: np.ndarray):
    """(N, 3) -> mi.Vector3f."""
    return mitsuba().Vector3f(*np.asarray(array, np.float32).T)


def floats(array: np.ndarray):
    """(N,) -> mi.Float."""
    return mitsuba().Float(np.asarray(array, np.float32))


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
