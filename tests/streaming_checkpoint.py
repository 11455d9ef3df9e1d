"""A tiny streaming checkpoint and speech-like audio, shared by the streaming tests."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from experiments.speech import speech_like as speech
from gesture.audio import audio_features_from_samples
from tests.test_inference import run_config, save_checkpoint

RATE = 24000
# A tiny banded net whose encoder windows (40 frames, a new one every 30) the test audio crosses.
STREAMING = (
    "model.encoder.attention_window=[6,2]",
    "data.audio.top_db=null",
    "model.encoder_window=40",
    "model.encoder_overlap=10",
)
SECONDS = 2.0


def speech_like(seconds: float, seed: int = 0) -> np.ndarray:
    """`experiments.speech.speech_like` at RATE, a length that is not whole motion frames."""
    return speech(seconds, RATE, seed, extra_samples=123)


def features_of(samples: np.ndarray, audio_settings: dict) -> np.ndarray:
    """Offline features of in-memory samples at RATE with a config's `data.audio` settings."""
    settings = {k: v for k, v in audio_settings.items() if k != "sample_rate"}
    return audio_features_from_samples(samples, RATE, fps=30, **settings)


def checkpoint_for(folder: Path, samples: np.ndarray, *overrides: str) -> Path:
    config = run_config(*overrides)
    features = features_of(samples, config["data"]["audio"])
    stats = features.mean(0), np.maximum(features.std(0), 0.01).astype(np.float32)
    return save_checkpoint(folder / "net.ckpt", config, stats)
