"""Where speech is and where it pauses, from the audio alone (energy voice activity detection).

The one pause detector of the project: training data without a transcript cuts its sentences at
these pauses (`gesture.data.audio_sentences`), and any other user of pauses imports it from here.

`speech_spans(samples, sample_rate, ...)`: the audio's frame levels (RMS in dB over `window_s`
windows every `hop_s`) are compared with a threshold `threshold` of the way from the recording's
noise floor (the `floor_percentile` of its frame levels) to its loud speech (the `speech_percentile`),
so that it follows each recording's own gain and noise; frames above it are voiced. Runs of voiced
frames closer than `bridge_s` join (the stops inside a word), and runs shorter than `min_speech_s`
are dropped (clicks, breaths). What is left are the speech spans, `(start_s, end_s)` pairs in time
order; the pauses are the gaps between them.
"""

from __future__ import annotations

import numpy as np

_SILENCE_DB = -120.0
"""The level of digital silence (an all-zero window), dB: below any real noise floor."""
_MIN_RANGE_DB = 1.0
"""A recording whose loud frames are less than this above its noise floor holds no speech."""


def frame_levels_db(samples: np.ndarray, sample_rate: int, window_s: float, hop_s: float) -> np.ndarray:
    """`(frames,)` float64 RMS levels in dB (full scale 1.0) of `(samples,)` audio, one every `hop_s`
    seconds over windows of `window_s` centred on `k * hop_s`; ValueError for a non-positive
    window or hop."""
    if window_s <= 0 or hop_s <= 0:
        raise ValueError(f"window_s and hop_s must be positive, got {window_s} and {hop_s}")
    hop = max(1, round(hop_s * sample_rate))
    window = max(1, round(window_s * sample_rate))
    padded = np.pad(np.asarray(samples, dtype=np.float64), window // 2)
    frames = 1 + len(samples) // hop
    power = np.concatenate([[0.0], np.cumsum(padded**2)])
    starts = np.arange(frames) * hop
    ends = np.minimum(starts + window, len(padded))
    mean_power = (power[ends] - power[starts]) / np.maximum(ends - starts, 1)
    with np.errstate(divide="ignore"):
        return np.maximum(10.0 * np.log10(mean_power), _SILENCE_DB)


def speech_spans(
    samples: np.ndarray,
    sample_rate: int,
    window_s: float,
    hop_s: float,
    threshold: float,
    floor_percentile: float,
    speech_percentile: float,
    bridge_s: float,
    min_speech_s: float,
) -> list[tuple[float, float]]:
    """The speech spans `(start_s, end_s)` of `(samples,)` mono audio at `sample_rate` Hz, in time
    order (module docstring); empty for audio without speech (a level range under `_MIN_RANGE_DB`)."""
    levels = frame_levels_db(samples, sample_rate, window_s, hop_s)
    floor, loud = np.percentile(levels, [floor_percentile, speech_percentile])
    if loud - floor < _MIN_RANGE_DB:
        return []
    voiced = levels > floor + threshold * (loud - floor)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], voiced.astype(np.int8), [0]])))
    runs = [(int(start), int(end)) for start, end in zip(edges[::2], edges[1::2], strict=True)]
    joined: list[list[int]] = []
    for start, end in runs:
        if joined and (start - joined[-1][1]) * hop_s <= bridge_s:
            joined[-1][1] = end
        else:
            joined.append([start, end])
    duration_s = len(samples) / sample_rate
    return [
        (start * hop_s, min(end * hop_s, duration_s))
        for start, end in joined
        if (end - start) * hop_s >= min_speech_s
    ]
