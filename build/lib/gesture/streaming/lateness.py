"""Whether a stream keeps real time: the growth of its frames' lag behind their speech over a run."""

from __future__ import annotations

import numpy as np


def lateness_growth(lag: np.ndarray) -> float:
    """Seconds by which a stream's frames' lag `(frames,)` (seconds behind the speech each depicts,
    in frame order) grew from its first quarter of frames to its last (mean against mean). A stream
    that keeps real time stays near 0; one that falls behind grows with the run's length."""
    quarter = max(1, lag.shape[0] // 4)
    return float(lag[-quarter:].mean() - lag[:quarter].mean())
