"""Load any speech audio file as mono float32 samples, at its own rate or resampled.

The container is recognised from the file's content, not its name: libsndfile (through soundfile)
reads WAV, FLAC, OGG and, from libsndfile 1.1, MP3 (even inside a ``.wav`` name, as some corpora
ship it). Anything libsndfile cannot read is decoded by the ffmpeg binary that imageio-ffmpeg
bundles (AAC/M4A, MP3 on older libsndfile). Several channels are mixed down by averaging.
"""

from __future__ import annotations

import subprocess
import tempfile
from pathlib import Path

import librosa
import numpy as np
import soundfile
from imageio_ffmpeg import get_ffmpeg_exe

from gesture.errors import InputError


def read_audio(path: Path | str) -> tuple[np.ndarray, int]:
    """Read an audio file at its own sample rate.

    Returns ``(samples, sample_rate)``: ``(samples,)`` float32 mono (full scale is 1.0) and the rate
    in Hz. Raises InputError (a ValueError) naming the file when it is missing, empty (0 bytes),
    unreadable as audio, holds no samples, or holds non-finite samples.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: audio file not found")
    if path.stat().st_size == 0:
        raise InputError(f"{path}: audio file is empty (0 bytes)")
    try:
        channels, sample_rate = soundfile.read(path, dtype="float32", always_2d=True)
    except soundfile.LibsndfileError as libsndfile_error:
        channels, sample_rate = _read_with_ffmpeg(path, libsndfile_error)
    if channels.shape[0] == 0:
        raise InputError(f"{path}: audio file holds no samples")
    if (
        channels.shape[1] == 1
    ):  # the mean of one channel, without a pass over it (+ 0 maps -0.0 to 0.0 as the mean does)
        samples = channels[:, 0] + np.float32(0.0)
    else:
        samples = channels.mean(axis=1, dtype=np.float32)
    if not np.isfinite(samples).all():
        raise InputError(f"{path}: audio holds non-finite samples (NaN or infinity)")
    return samples, int(sample_rate)


def load_audio(path: Path | str, sample_rate: int) -> np.ndarray:
    """Read an audio file as ``(samples,)`` float32 mono at ``sample_rate`` Hz (resampled if needed).

    Raises InputError naming the file as ``read_audio`` does.
    """
    samples, native_rate = read_audio(path)
    return resample_audio(samples, native_rate, sample_rate)


def resample_audio(samples: np.ndarray, from_rate: int, to_rate: int) -> np.ndarray:
    """Resample ``(samples,)`` mono audio from ``from_rate`` to ``to_rate`` Hz (soxr, high quality).

    Returns ``(ceil(samples * to_rate / from_rate),)`` float32; the input itself when the rates match.
    """
    if from_rate <= 0 or to_rate <= 0:
        raise InputError(f"sample rates must be positive, got {from_rate} -> {to_rate} Hz")
    if from_rate == to_rate:
        return samples
    # Exact integer length: librosa's own (float ratio) can come out one sample long, e.g. 882000
    # samples at 44.1 kHz -> 480001 at 24 kHz.
    length = -(-samples.shape[0] * to_rate // from_rate)
    resampled = librosa.resample(samples, orig_sr=from_rate, target_sr=to_rate, fix=False)
    return librosa.util.fix_length(resampled, size=length).astype(np.float32, copy=False)


def _read_with_ffmpeg(path: Path, libsndfile_error: Exception) -> tuple[np.ndarray, int]:
    """Decode with ffmpeg to a float WAV in a temporary folder, then read that with soundfile."""
    with tempfile.TemporaryDirectory(prefix="gesture-audio-") as folder:
        decoded = Path(folder) / "decoded.wav"
        command = [get_ffmpeg_exe(), "-nostdin", "-v", "error", "-i", str(path), "-vn", "-c:a", "pcm_f32le"]
        result = subprocess.run([*command, str(decoded)], capture_output=True, text=True, check=False)
        if result.returncode != 0 or not decoded.is_file():
            ffmpeg_reason = (result.stderr.strip().splitlines() or [f"exit status {result.returncode}"])[-1]
            raise InputError(
                f"{path}: not a readable audio file (libsndfile: {libsndfile_error}; ffmpeg: {ffmpeg_reason})"
            )
        return soundfile.read(decoded, dtype="float32", always_2d=True)
