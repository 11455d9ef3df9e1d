"""Speech features aligned to the motion frames: librosa MFCC + delta, exactly ``fps`` per second.

Feature frame k is centred on time ``k / fps`` seconds, the time of motion frame k: the audio is
resampled to ``sample_rate`` (a multiple of ``fps``, e.g. 24000 Hz for 30 fps) and analysed by
librosa's centred STFT with hop ``sample_rate // fps``. A recording of ``num_samples`` at ``rate`` Hz
gives ``feature_frame_count(num_samples, rate, fps) = floor(num_samples * fps / rate)`` frames, as
many as the motion frames of the same span. Columns: ``n_mfcc`` MFCCs then their ``n_mfcc`` deltas
(``DELTA_WIDTH`` frames, edges repeated). Silence gives finite values. ``top_db`` floors the log-mel
power at the recording's loudest frame minus ``top_db`` dB (a whole-file statistic); ``None`` leaves
each frame on its own, as a stream needs.
"""

from __future__ import annotations

import functools
from pathlib import Path

import librosa
import numpy as np

from gesture.audio.loading import read_audio, resample_audio
from gesture.errors import InputError

DELTA_WIDTH = 9
"""Frames of the delta window (librosa's default): frame k's delta reads MFCC frames k-4..k+4."""


def audio_width(n_mfcc: int) -> int:
    """The width of the audio features: `n_mfcc` MFCCs, then their deltas."""
    return 2 * int(n_mfcc)


def feature_frame_count(num_samples: int, sample_rate: int, fps: int) -> int:
    """Feature (and motion) frames in ``num_samples`` of audio at ``sample_rate`` Hz:
    ``floor(num_samples * fps / sample_rate)``, in exact integer arithmetic."""
    return (num_samples * fps) // sample_rate


def extract_audio_features(
    path: Path | str,
    *,
    fps: int,
    sample_rate: int,
    n_mfcc: int,
    n_fft: int,
    fmax_hz: float | None = None,
    top_db: float | None,
) -> np.ndarray:
    """MFCC + delta features of an audio file, frame k centred on time k / fps.

    The file is read at its own rate, resampled to ``sample_rate`` Hz (a multiple of ``fps``) and
    analysed with windows of ``n_fft`` samples at that rate. ``fmax_hz`` caps the mel filterbank
    (None: ``sample_rate / 2``); a cap at or below the lowest input Nyquist frequency, e.g. 8000 Hz
    for 16 kHz material, makes the features independent of the input rate. ``top_db``: see the
    module docstring.

    Returns ``(feature_frame_count(samples, native rate, fps), 2 * n_mfcc)`` float32. Raises
    InputError (a ValueError) naming the file for unreadable audio, and for a rate that is not a
    multiple of fps.
    """
    _check_rates(sample_rate, fps)
    samples, native_rate = read_audio(path)
    frames = feature_frame_count(samples.shape[0], native_rate, fps)
    resampled = resample_audio(samples, native_rate, sample_rate)
    return _mfcc_with_delta(
        resampled, sample_rate, frames, fps=fps, n_mfcc=n_mfcc, n_fft=n_fft, fmax_hz=fmax_hz, top_db=top_db
    )


def audio_features_from_samples(
    samples: np.ndarray,
    sample_rate: int,
    *,
    fps: int,
    n_mfcc: int,
    n_fft: int,
    fmax_hz: float | None = None,
    top_db: float | None,
) -> np.ndarray:
    """MFCC + delta features of in-memory ``(samples,)`` mono audio at ``sample_rate`` Hz.

    ``sample_rate`` must be a multiple of ``fps`` (resample first with
    ``gesture.audio.loading.resample_audio``). Returns
    ``(feature_frame_count(len(samples), sample_rate, fps), 2 * n_mfcc)`` float32, frame k centred on
    time k / fps. Raises InputError for empty, non-1-D or non-finite samples.
    """
    _check_rates(sample_rate, fps)
    samples = np.asarray(samples, dtype=np.float32)
    if samples.ndim != 1 or samples.shape[0] == 0:
        raise InputError(f"expected non-empty (samples,) mono audio, got shape {samples.shape}")
    if not np.isfinite(samples).all():
        raise InputError("audio samples hold NaN or infinity")
    frames = feature_frame_count(samples.shape[0], sample_rate, fps)
    return _mfcc_with_delta(
        samples, sample_rate, frames, fps=fps, n_mfcc=n_mfcc, n_fft=n_fft, fmax_hz=fmax_hz, top_db=top_db
    )


def _check_rates(sample_rate: int, fps: int) -> None:
    if fps <= 0 or sample_rate <= 0 or sample_rate % fps != 0:
        suggestion = -(-max(sample_rate, 1) // max(fps, 1)) * max(fps, 1)
        raise InputError(
            f"sample_rate {sample_rate} Hz is not a positive multiple of fps {fps}: features would drift "
            f"against the motion frames (choose a multiple of fps, e.g. {suggestion} Hz)"
        )


def _mfcc_with_delta(
    samples: np.ndarray,
    sample_rate: int,
    frames: int,
    *,
    fps: int,
    n_mfcc: int,
    n_fft: int,
    fmax_hz: float | None,
    top_db: float | None,
) -> np.ndarray:
    """The first ``frames`` centred frames: ``(frames, 2 * n_mfcc)`` float32.

    librosa yields ``1 + len(samples) // hop`` frames, always more than ``frames`` (resampling rounds
    the length up). The deltas are computed before the cut, so the last frames keep their context.
    """
    mfcc = mfcc_frames(
        samples, sample_rate, fps=fps, n_mfcc=n_mfcc, n_fft=n_fft, fmax_hz=fmax_hz, top_db=top_db, center=True
    )
    delta = librosa.feature.delta(mfcc, width=DELTA_WIDTH, mode="nearest")
    return np.concatenate([mfcc, delta], axis=0).T[:frames].astype(np.float32)


def mfcc_frames(
    samples: np.ndarray,
    sample_rate: int,
    *,
    fps: int,
    n_mfcc: int,
    n_fft: int,
    fmax_hz: float | None,
    top_db: float | None,
    center: bool,
) -> np.ndarray:
    """librosa MFCCs ``(n_mfcc, frames)`` of ``(samples,)`` at hop ``sample_rate // fps``: with
    ``center``, frame k centred on sample ``k * hop`` (zero padding at both ends); without, frame k
    reads samples ``k * hop`` to ``k * hop + n_fft``. The arithmetic of ``librosa.feature.mfcc(y=...)``
    (128 mel bands, Slaney norm), with the filterbank built once per setting."""
    power = np.abs(librosa.stft(samples, n_fft=n_fft, hop_length=sample_rate // fps, center=center)) ** 2
    mel = np.einsum("...ft,mf->...mt", power, _mel_filterbank(sample_rate, n_fft, fmax_hz), optimize=True)
    return librosa.feature.mfcc(S=librosa.power_to_db(mel, top_db=top_db), n_mfcc=n_mfcc)


@functools.lru_cache(maxsize=8)
def _mel_filterbank(sample_rate: int, n_fft: int, fmax_hz: float | None) -> np.ndarray:
    """librosa's mel filterbank ``(128, 1 + n_fft // 2)`` (its defaults, as its melspectrogram uses)."""
    return librosa.filters.mel(sr=sample_rate, n_fft=n_fft, fmax=fmax_hz)
