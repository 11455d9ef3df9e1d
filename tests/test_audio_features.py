"""MFCC + delta features: shape, frame count and alignment to 30 fps motion, rate independence, edge cases."""

from __future__ import annotations

from pathlib import Path

import librosa
import numpy as np
import pytest
import soundfile

from gesture.audio import (
    audio_features_from_samples,
    extract_audio_features,
    feature_frame_count,
    load_audio,
    read_audio,
)
from gesture.config import compose_config

SETTINGS = {"fps": 30, "sample_rate": 24000, "n_mfcc": 20, "n_fft": 2048, "top_db": 80.0}
REAL_SPEECH = [
    "trinity_demo_audio/audio3_20sec.wav",  # PCM 16-bit stereo 44.1 kHz
    "diffusestylegesture_tts/tts.wav",  # PCM 16-bit mono 24 kHz
    "beat_pantomatrix/2_scott_0_103_103_28s.wav",  # MP3 data in a .wav name
]


@pytest.mark.parametrize("relative", REAL_SPEECH)
def test_real_speech_gives_40_finite_columns_at_30_fps(shared_data: Path, relative: str) -> None:
    path = shared_data / relative
    info = soundfile.info(str(path))
    features = extract_audio_features(path, **SETTINGS)
    assert features.dtype == np.float32
    assert features.shape == (feature_frame_count(info.frames, info.samplerate, 30), 40)
    assert features.shape[0] == int(info.frames * 30 / info.samplerate)
    assert np.isfinite(features).all()
    assert features[:, :20].std(axis=0).min() > 0  # speech varies in every coefficient


def test_trinity_20_s_gives_600_frames(shared_data: Path) -> None:
    features = extract_audio_features(shared_data / "trinity_demo_audio" / "audio3_20sec.wav", **SETTINGS)
    assert features.shape == (600, 40)


def test_frame_count_is_exact_floor() -> None:
    assert feature_frame_count(882000, 44100, 30) == 600
    assert feature_frame_count(1469, 44100, 30) == 0
    assert feature_frame_count(1470, 44100, 30) == 1
    assert feature_frame_count(222336, 24000, 30) == 277  # 277.92 frames


def test_file_and_in_memory_paths_agree(shared_data: Path) -> None:
    path = shared_data / "diffusestylegesture_tts" / "tts.wav"
    from_file = extract_audio_features(path, **SETTINGS)
    in_memory = audio_features_from_samples(
        load_audio(path, 24000), 24000, fps=30, n_mfcc=20, n_fft=2048, top_db=80.0
    )
    np.testing.assert_array_equal(from_file, in_memory)


def test_delta_columns_are_the_local_slope_of_mfcc(shared_data: Path) -> None:
    """Away from the edges, delta = least-squares slope of each MFCC over 9 frames (per frame)."""
    features = extract_audio_features(shared_data / "diffusestylegesture_tts" / "tts.wav", **SETTINGS)
    mfcc, delta = features[:, :20].astype(np.float64), features[:, 20:]
    offsets = np.arange(-4, 5)
    windows = np.lib.stride_tricks.sliding_window_view(mfcc, 9, axis=0)  # (frames - 8, 20, 9)
    slope = windows @ offsets / np.sum(offsets**2)
    np.testing.assert_allclose(delta[4:-4], slope, atol=1e-4)


@pytest.fixture(scope="module")
def trinity_at_16k_and_44k(shared_data: Path, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """The Trinity chunk, mono, written at 44.1 kHz and resampled to 16 kHz (PCM 16-bit)."""
    samples, rate = read_audio(shared_data / "trinity_demo_audio" / "audio3_20sec.wav")
    folder = tmp_path_factory.mktemp("rates")
    at_44k, at_16k = folder / "speech_44k.wav", folder / "speech_16k.wav"
    soundfile.write(at_44k, samples, rate, subtype="PCM_16")
    soundfile.write(at_16k, librosa.resample(samples, orig_sr=rate, target_sr=16000), 16000, subtype="PCM_16")
    return at_16k, at_44k


def _coefficient_correlations(first: np.ndarray, second: np.ndarray, coefficients: range) -> np.ndarray:
    return np.array([np.corrcoef(first[:, k], second[:, k])[0, 1] for k in coefficients])


def test_input_rate_barely_changes_features(trinity_at_16k_and_44k: tuple[Path, Path]) -> None:
    """Bounds: per-coefficient Pearson r >= 0.85 on MFCC 1-12 over the full band (0-12 kHz, where the
    16 kHz file lacks everything above 8 kHz; measured min 0.89), and >= 0.98 on all 20 MFCCs when
    the mel bank stops at 8 kHz (measured min 0.99)."""
    at_16k, at_44k = trinity_at_16k_and_44k
    full_16k, full_44k = (extract_audio_features(path, **SETTINGS) for path in (at_16k, at_44k))
    assert full_16k.shape == full_44k.shape == (600, 40)
    assert _coefficient_correlations(full_16k, full_44k, range(1, 13)).min() >= 0.85
    capped_16k, capped_44k = (
        extract_audio_features(path, **SETTINGS, fmax_hz=8000) for path in (at_16k, at_44k)
    )
    assert _coefficient_correlations(capped_16k, capped_44k, range(20)).min() >= 0.98


@pytest.mark.parametrize("experiment", ["genea22", "demo"])
def test_the_shipped_feature_settings_do_not_depend_on_the_input_rate(
    trinity_at_16k_and_44k: tuple[Path, Path], experiment: str
) -> None:
    """The data configs' own settings: every MFCC of the 16 kHz copy follows the 44.1 kHz one."""
    data = compose_config("train", [f"+experiment={experiment}", "paths.output_dir=unused"]).data
    settings = {"fps": data.fps, **data.audio}
    at_16k, at_44k = (extract_audio_features(path, **settings) for path in trinity_at_16k_and_44k)
    assert _coefficient_correlations(at_16k, at_44k, range(data.audio.n_mfcc)).min() >= 0.98


def test_frame_k_is_centred_on_time_k_over_fps(tmp_path: Path) -> None:
    """Noise bursts centred on 0.5 s and 9.5 s of a 44.1 kHz file peak at frames 15 and 285 (no drift)."""
    rate, fps = 44100, 30
    samples = np.zeros(10 * rate, dtype=np.float32)
    noise = np.random.default_rng(0).standard_normal(int(0.1 * rate)).astype(np.float32) * 0.3
    for centre_s in (0.5, 9.5):
        first = int(centre_s * rate) - noise.shape[0] // 2
        samples[first : first + noise.shape[0]] = noise
    path = tmp_path / "bursts.wav"
    soundfile.write(path, samples, rate, subtype="FLOAT")
    energy = extract_audio_features(path, **SETTINGS)[:, 0]
    assert energy.shape == (300,)
    assert int(np.argmax(energy[:150])) == round(0.5 * fps)
    assert 150 + int(np.argmax(energy[150:])) == round(9.5 * fps)


def test_silent_wav_gives_finite_constant_features(tmp_path: Path) -> None:
    path = tmp_path / "silence.wav"
    soundfile.write(path, np.zeros(2 * 16000, dtype=np.int16), 16000, subtype="PCM_16")
    features = extract_audio_features(path, **SETTINGS)
    assert features.shape == (60, 40)
    assert np.isfinite(features).all()
    # equal inputs in every frame: equal features up to the rounding of other kernel blocking per column
    np.testing.assert_allclose(features, np.broadcast_to(features[0], features.shape), rtol=0, atol=1e-5)
    np.testing.assert_allclose(features[:, 20:], 0, atol=1e-6)


def test_short_audio_gives_few_frames(tmp_path: Path) -> None:
    samples = np.random.default_rng(1).standard_normal(2400).astype(np.float32) * 0.1  # 0.1 s at 24 kHz
    features = audio_features_from_samples(samples, 24000, fps=30, n_mfcc=20, n_fft=2048, top_db=80.0)
    assert features.shape == (3, 40) and np.isfinite(features).all()


def test_rate_that_is_not_a_multiple_of_fps_is_rejected(shared_data: Path) -> None:
    with pytest.raises(ValueError, match="16000 Hz is not a positive multiple of fps 30"):
        extract_audio_features(
            shared_data / "diffusestylegesture_tts" / "tts.wav", **{**SETTINGS, "sample_rate": 16000}
        )
    with pytest.raises(ValueError, match="multiple"):
        audio_features_from_samples(
            np.zeros(16000, dtype=np.float32), 16000, fps=30, n_mfcc=20, n_fft=2048, top_db=80.0
        )


@pytest.mark.parametrize("samples", [np.zeros(0), np.zeros((2, 2400)), np.full(2400, np.inf)])
def test_bad_in_memory_samples_are_rejected(samples: np.ndarray) -> None:
    with pytest.raises(ValueError, match="samples|audio"):
        audio_features_from_samples(samples, 24000, fps=30, n_mfcc=20, n_fft=2048, top_db=80.0)


@pytest.mark.parametrize(
    ("content", "problem"), [(b"", "empty"), (b"not audio\n" * 50, "not a readable audio file")]
)
def test_bad_files_name_the_file(tmp_path: Path, content: bytes, problem: str) -> None:
    path = tmp_path / "speech.wav"
    path.write_bytes(content)
    with pytest.raises(ValueError, match=problem) as caught:
        extract_audio_features(path, **SETTINGS)
    assert str(path) in str(caught.value)
