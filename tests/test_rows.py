"""core.rows against NumPy's own advanced indexing on the same arrays."""

import numpy as np
import pytest

from arlight.core import rows


@pytest.mark.parametrize("dtype", [np.float64, np.float32, np.int64])
@pytest.mark.parametrize("by", ["index", "mask"])
@pytest.mark.parametrize("layout", ["contiguous", "strided", "one_dimensional"])
def test_rows_match_advanced_indexing(dtype, by, layout):
    rng = np.random.default_rng(7)
    base = (rng.normal(size=(101, 4)) * 10).astype(dtype)
    array = {"contiguous": base[:, :3].copy(), "strided": base[:, :3], "one_dimensional": base[:, 0].copy()}[layout]
    mask = rng.uniform(size=len(array)) < 0.6
    index = mask if by == "mask" else rng.permutation(np.flatnonzero(mask))  # any order, no repeats
    values = (rng.normal(size=(int(mask.sum()),) + array.shape[1:]) * 10).astype(dtype)

    np.testing.assert_array_equal(rows.take(array, index), array[index])

    expected = array.copy()
    expected[index] = values
    rows.put(array, index, values)
    np.testing.assert_array_equal(array, expected)

    expected[index] += values
    rows.add(array, index, values)
    np.testing.assert_array_equal(array, expected)


def test_put_broadcasts_one_row_and_converts_its_type():
    array = np.zeros((5, 3))
    rows.put(array, np.array([1, 3]), np.array([1, 2, 3], np.float32))
    np.testing.assert_array_equal(array[[1, 3]], [[1, 2, 3], [1, 2, 3]])
    assert not array[[0, 2, 4]].any()


def test_empty_selections_leave_the_array_as_it_is():
    array = np.arange(12.0).reshape(4, 3)
    assert rows.take(array, np.zeros(4, bool)).shape == (0, 3)
    rows.add(array, np.array([], np.int64), np.zeros((0, 3)))
    np.testing.assert_array_equal(array, np.arange(12.0).reshape(4, 3))
