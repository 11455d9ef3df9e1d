"""Whether a stream keeps real time: the growth of its frames' lateness over a run."""

from __future__ import annotations

import numpy as np


def lateness_growth(lateness: np.ndarray) -> float:
    """Seconds by which the lateness of a stream's frames `(frames,)`, in seconds and in frame
    order, grew from its first quarter of frames to its last (mean against mean). A stream that
    keeps real time stays near 0; one that falls behind grows with the run's length."""
    quarter = max(1, lateness.shape[0] // 4)
    return float(lateness[-quarter:].mean() - lateness[:quarter].mean())


def fell_behind(lateness: np.ndarray, behind_s: float) -> bool:
    """True when the lateness `(frames,)` (s) grew by more than `behind_s` seconds over the run."""
    return lateness.shape[0] > 0 and lateness_growth(lateness) > behind_s
