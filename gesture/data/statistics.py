"""Per-column mean and standard deviation in one streaming pass over blocks of frames.

Each block (one sentence's frames) is summed in float64 on its own: its frame count, column means
and sums of squared deviations from them. Blocks merge by the pairwise update of Chan, Golub and
LeVeque (1979), which stays as accurate as a two-pass computation over the concatenated frames,
so memory holds one block at a time instead of the whole split.
"""

from __future__ import annotations

import numpy as np


class ColumnMoments:
    """Running frame count, per-column mean and sum of squared deviations (float64).

    `add(block)` takes a (frames, columns) array of any float dtype; `mean` and `std` (the
    population std, numpy's default `ddof=0`) are (columns,) float64 arrays of every frame added.
    """

    def __init__(self) -> None:
        self.count = 0
        self._mean: np.ndarray | None = None
        self._squares: np.ndarray | None = None

    def add(self, block: np.ndarray) -> None:
        """Fold the frames of `block` (frames, columns) into the totals."""
        frames = len(block)
        if frames == 0:
            return
        values = np.asarray(block, dtype=np.float64)
        mean = values.mean(0)
        squares = ((values - mean) ** 2).sum(0)
        if self._mean is None:
            self.count, self._mean, self._squares = frames, mean, squares
            return
        total = self.count + frames
        delta = mean - self._mean
        self._mean = self._mean + delta * (frames / total)
        self._squares = self._squares + squares + delta**2 * (self.count * frames / total)
        self.count = total

    @property
    def mean(self) -> np.ndarray:
        if self._mean is None:
            raise ValueError("no frames were added")
        return self._mean

    @property
    def std(self) -> np.ndarray:
        if self._squares is None:
            raise ValueError("no frames were added")
        return np.sqrt(self._squares / self.count)
