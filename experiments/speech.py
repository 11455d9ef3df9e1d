"""Speech-like test audio for benchmarks and tests: noise in syllable-like bursts, with a pause."""

from __future__ import annotations

import numpy as np

SYLLABLE_HZ, PAUSE_S, AMPLITUDE = 3.0, (0.8, 1.1), 0.3
"""Bursts at 3 Hz (sin^2 envelope), digital silence from 0.8 to 1.1 s, noise of std 0.3 (full scale 1.0)."""


def speech_like(seconds: float, rate: int, seed: int = 0, extra_samples: int = 0) -> np.ndarray:
    """`int(seconds * rate) + extra_samples` samples of float32 mono audio at `rate` Hz."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(seconds * rate) + extra_samples) / rate
    audio = rng.standard_normal(t.shape[0]) * np.sin(2 * np.pi * SYLLABLE_HZ * t) ** 2 * AMPLITUDE
    audio[(t >= PAUSE_S[0]) & (t < PAUSE_S[1])] = 0.0
    return audio.astype(np.float32)
