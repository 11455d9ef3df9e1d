"""Streaming normalisation statistics against the concatenated ones."""

from __future__ import annotations

import numpy as np
import pytest

from gesture.data.statistics import ColumnMoments


def test_streaming_moments_equal_the_concatenated_ones():
    """Blocks of uneven length, a large offset (MFCC-like) and float32 input, as the cache holds."""
    rng = np.random.default_rng(0)
    blocks = [
        (300.0 + 12.0 * rng.normal(size=(int(n), 7))).astype(np.float32) for n in rng.integers(1, 400, 60)
    ]
    moments = ColumnMoments()
    for block in blocks:
        moments.add(block)
    joined = np.concatenate(blocks).astype(np.float64)
    assert moments.count == len(joined)
    np.testing.assert_allclose(moments.mean, joined.mean(0), rtol=1e-9, atol=0)
    np.testing.assert_allclose(moments.std, joined.std(0), rtol=1e-9, atol=0)


def test_empty_blocks_add_nothing_and_no_frames_is_an_error():
    moments = ColumnMoments()
    moments.add(np.zeros((0, 3)))
    with pytest.raises(ValueError, match="no frames"):
        _ = moments.mean
    moments.add(np.ones((2, 3)))
    np.testing.assert_array_equal(moments.std, np.zeros(3))
