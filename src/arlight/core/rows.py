"""Selecting and assigning rows of (N, C) arrays, 3 to 12x faster than NumPy's advanced indexing.

NumPy indexes a 2-D array by a 1-D index through its generic subspace loop, element by element
of each short row. On a (57600, 3) float64 image (a 320x180 G-buffer), for 95 % of the rows
(NumPy 2.4, 2-core Xeon @ 2.0 GHz):

| operation | ``a[index]`` | here |
|---|---|---|
| gather by integer index | 2.5 ms | 0.5 ms (``np.take``) |
| gather by boolean mask | 3.3 ms | 0.25 ms |
| assign by integer index | 2.2 ms | 0.76 ms |
| assign by boolean mask | 3.2 ms | 0.26 ms |

The row functions see a C-contiguous array as a 1-D array of opaque C-element items, which
NumPy's fast 1-D path moves whole. One-dimensional and non-contiguous arrays fall back to
plain indexing.
"""

from __future__ import annotations

import numpy as np


def _as_items(array: np.ndarray) -> np.ndarray | None:
    """A C-contiguous (N, C) array seen as (N,) opaque items of C elements (sharing its memory),
    or None where that view does not exist."""
    if array.ndim != 2 or not array.flags.c_contiguous:
        return None
    return array.view(np.dtype((np.void, array.dtype.itemsize * array.shape[1]))).reshape(len(array))


def take(array: np.ndarray, index: np.ndarray) -> np.ndarray:
    """``array[index]`` for an integer index (K,) or a boolean mask (N,): (K, C), a copy."""
    index = np.asarray(index)
    if array.ndim != 2:
        return array[index]
    if index.dtype != bool:
        return np.take(array, index, axis=0)
    items = _as_items(array)
    if items is None:
        return np.compress(index, array, axis=0)
    return items[index].view(array.dtype).reshape(-1, array.shape[1])


def put(array: np.ndarray, index: np.ndarray, values: np.ndarray) -> None:
    """``array[index] = values`` in place, for an integer index (K,) without repeats or a boolean
    mask (N,), and ``values`` (K, C) (converted to the array's type)."""
    index = np.asarray(index)
    items = _as_items(array)
    if items is None:
        array[index] = values
        return
    count = int(np.count_nonzero(index)) if index.dtype == bool else len(index)
    items[index] = _as_items(np.ascontiguousarray(np.broadcast_to(values, (count, array.shape[1])), array.dtype))


def add(array: np.ndarray, index: np.ndarray, values: np.ndarray) -> None:
    """``array[index] += values`` in place (an index without repeats, or a boolean mask)."""
    put(array, index, take(array, index) + values)
