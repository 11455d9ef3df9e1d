"""Streams at another rate than the features': soxr's streaming resampler and the lag it adds.

`stream_resampler` is soxr's high-quality resampler, the one offline resampling uses
(`gesture.audio.resample_audio`, librosa's `soxr_hq`): fed a stream's chunks, it gives the same
samples as resampling the whole recording at once, bit for bit. It holds back part of its output
until it has seen the input its filter reads: `resampler_lag_s` is the most seconds of input that
have arrived beyond the output given so far, measured once per pair of rates by feeding silence
in `PROBE_CHUNK_S` chunks for `PROBE_S` seconds (its filter's state settles well within that).
"""

from __future__ import annotations

import functools

import numpy as np
import soxr

PROBE_CHUNK_S, PROBE_S = 0.001, 1.0
"""The chunks (s) and the length (s) of silence that `resampler_lag_s` measures the lag with: the lag
is largest for the smallest chunks; 1 ms chunks come within 0.1 ms of 1-sample chunks."""


def stream_resampler(from_rate: int, to_rate: int) -> soxr.ResampleStream:
    """A resampler of one mono float32 stream from `from_rate` to `to_rate` Hz."""
    return soxr.ResampleStream(from_rate, to_rate, 1, dtype="float32", quality="HQ")


@functools.cache
def resampler_lag_s(from_rate: int, to_rate: int) -> float:
    """The most seconds by which `stream_resampler`'s output trails its input (0 for equal rates)."""
    if from_rate == to_rate:
        return 0.0
    resampler = stream_resampler(from_rate, to_rate)
    chunk = max(1, round(from_rate * PROBE_CHUNK_S))
    silence = np.zeros(chunk, dtype=np.float32)
    given = lag = 0.0
    for taken in range(chunk, round(from_rate * PROBE_S) + 1, chunk):
        given += resampler.resample_chunk(silence).shape[0]
        lag = max(lag, taken / from_rate - given / to_rate)
    return lag
