"""ChainedArray (vtt_ros.train.chained): reading rows of parts as if they were one concatenated array."""

from __future__ import annotations

import numpy as np
import pytest

from vtt_ros.train.chained import ChainedArray


@pytest.fixture
def parts() -> list[np.ndarray]:
    rng = np.random.default_rng(0)
    return [rng.integers(0, 255, (n, 3, 2), dtype=np.uint8) for n in (4, 1, 6)]


def test_rows_read_like_the_concatenated_array(parts):
    chained, whole = ChainedArray(parts), np.concatenate(parts)
    assert len(chained) == 11 and chained.shape == (11, 3, 2) and chained.dtype == np.uint8 and chained.ndim == 3
    for index in (0, 4, 5, 10, -1, np.int64(7), [10, 0, 4, 4, 5], np.array([3, 9, 1]), whole[:, 0, 0] > 100,
                  slice(None, None, 2), slice(8, 2, -1), (slice(None), 1), (6, 2, 1), ([1, 7], slice(None), 0),
                  (whole[:, 0, 0] > 100, 0)):
        np.testing.assert_array_equal(chained[index], whole[index], err_msg=str(index))
    np.testing.assert_array_equal(np.asarray(chained), whole)
    assert chained[[]].shape == (0, 3, 2)


def test_a_plain_slice_stays_lazy_and_chains_the_right_views(parts):
    chained, whole = ChainedArray(parts), np.concatenate(parts)
    for start, stop in ((0, 11), (2, 9), (4, 5), (5, 11), (3, 3), (0, 100)):
        piece = chained[start:stop]
        assert isinstance(piece, ChainedArray) and len(piece) == len(whole[start:stop])
        np.testing.assert_array_equal(np.asarray(piece), whole[start:stop])
    assert len(chained[2:9].parts) == 3 and len(chained[5:11].parts) == 1


def test_bad_indices_and_parts_are_refused(parts):
    chained = ChainedArray(parts)
    for index in (11, -12, [0, 11], np.ones(5, bool)):
        with pytest.raises(IndexError):
            chained[index]
    with pytest.raises(ValueError):
        ChainedArray([parts[0], parts[1][:, :2]])
    with pytest.raises(ValueError):
        ChainedArray([parts[0], parts[1].astype(np.float32)])
    with pytest.raises(ValueError):
        ChainedArray([])
