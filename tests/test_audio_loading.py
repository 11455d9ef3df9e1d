"""Audio loading: any rate and channel count, MP3 inside a .wav name, ffmpeg fallback, bad files."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import soundfile
from imageio_ffmpeg import get_ffmpeg_exe

from gesture.audio import load_audio, read_audio, resample_audio


def test_stereo_44k_is_mixed_down_by_averaging(shared_data: Path) -> None:
    path = shared_data / "trinity_demo_audio" / "audio3_20sec.wav"
    channels, rate = soundfile.read(path, dtype="float32", always_2d=True)
    samples, native_rate = read_audio(path)
    assert channels.shape[1] == 2 and native_rate == rate == 44100
    assert samples.dtype == np.float32 and samples.shape == (channels.shape[0],)
    np.testing.assert_allclose(samples, (channels[:, 0] + channels[:, 1]) / 2, atol=1e-6)


def test_load_audio_resamples_to_requested_rate(shared_data: Path) -> None:
    path = shared_data / "trinity_demo_audio" / "audio3_20sec.wav"
    native, native_rate = read_audio(path)
    resampled = load_audio(path, 24000)
    assert resampled.dtype == np.float32
    assert resampled.shape == (native.shape[0] * 24000 // native_rate,)
    # Same signal: equal RMS within 1 % (speech has little energy above 12 kHz).
    assert np.sqrt(np.mean(resampled**2)) == pytest.approx(np.sqrt(np.mean(native**2)), rel=0.01)


def test_native_rate_needs_no_resampling(shared_data: Path) -> None:
    path = shared_data / "diffusestylegesture_tts" / "tts.wav"
    samples, rate = read_audio(path)
    assert rate == 24000
    np.testing.assert_array_equal(load_audio(path, 24000), samples)


def test_mp3_data_inside_a_wav_name(shared_data: Path) -> None:
    path = shared_data / "beat_pantomatrix" / "2_scott_0_103_103_28s.wav"
    assert path.read_bytes()[:3] == b"ID3"
    samples, rate = read_audio(path)
    assert rate == 44100
    assert samples.shape[0] / rate == pytest.approx(28.7, abs=0.1)
    assert np.isfinite(samples).all() and np.abs(samples).max() > 0.05


def test_format_unknown_to_libsndfile_is_decoded_by_ffmpeg(shared_data: Path, tmp_path: Path) -> None:
    source = shared_data / "diffusestylegesture_tts" / "tts.wav"
    aac = tmp_path / "speech.m4a"
    subprocess.run(
        [get_ffmpeg_exe(), "-v", "error", "-i", str(source), "-c:a", "aac", "-f", "mp4", str(aac)], check=True
    )
    disguised = aac.rename(tmp_path / "speech.wav")
    with pytest.raises(soundfile.LibsndfileError):
        soundfile.info(disguised)
    samples, rate = read_audio(disguised)
    original, original_rate = read_audio(source)
    assert rate == original_rate
    assert abs(samples.shape[0] - original.shape[0]) < 0.05 * rate
    frames = min(samples.shape[0], original.shape[0])
    assert np.corrcoef(samples[:frames], original[:frames])[0, 1] > 0.9


def test_zero_length_file_names_it(tmp_path: Path) -> None:
    path = tmp_path / "empty.wav"
    path.write_bytes(b"")
    with pytest.raises(ValueError, match="empty") as caught:
        read_audio(path)
    assert str(path) in str(caught.value)


def test_wav_with_header_but_no_samples_names_it(tmp_path: Path) -> None:
    path = tmp_path / "no_samples.wav"
    soundfile.write(path, np.zeros((0, 1), dtype=np.float32), 16000)
    assert path.stat().st_size > 0
    with pytest.raises(ValueError, match="no samples") as caught:
        load_audio(path, 16000)
    assert str(path) in str(caught.value)


def test_text_bytes_named_wav_are_unreadable(tmp_path: Path) -> None:
    path = tmp_path / "notes.wav"
    path.write_text("these are not audio samples\n" * 20)
    with pytest.raises(ValueError, match="not a readable audio file") as caught:
        read_audio(path)
    assert str(path) in str(caught.value)


def test_missing_file_names_it(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="not found") as caught:
        read_audio(tmp_path / "absent.wav")
    assert "absent.wav" in str(caught.value)


def test_non_finite_samples_are_rejected(tmp_path: Path) -> None:
    path = tmp_path / "nan.wav"
    soundfile.write(path, np.array([0.0, np.nan, 0.1], dtype=np.float32), 16000, subtype="FLOAT")
    with pytest.raises(ValueError, match="non-finite") as caught:
        read_audio(path)
    assert str(path) in str(caught.value)


def test_resample_rejects_non_positive_rates() -> None:
    with pytest.raises(ValueError, match="positive"):
        resample_audio(np.zeros(10, dtype=np.float32), 0, 16000)


def test_numba_cache_defaults_to_user_cache_folder(tmp_path: Path) -> None:
    environment = {key: value for key, value in os.environ.items() if key != "NUMBA_CACHE_DIR"}
    environment["XDG_CACHE_HOME"] = str(tmp_path)
    script = (
        "import os, gesture.audio, numba.core.config as c; print(os.environ['NUMBA_CACHE_DIR'], c.CACHE_DIR)"
    )
    result = subprocess.run(
        [sys.executable, "-c", script], env=environment, capture_output=True, text=True, check=True
    )
    expected = str(tmp_path / "gesture" / "numba")
    assert result.stdout.split() == [expected, expected]
