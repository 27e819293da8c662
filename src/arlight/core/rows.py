"""Selecting and assigning rows of (N, C) arrays faster than NumPy's advanced indexing.

NumPy indexes a 2-D array by a 1-D index through its generic subspace loop, element by element
of each short row, several times slower than its 1-D path for G-buffer-sized images.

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
