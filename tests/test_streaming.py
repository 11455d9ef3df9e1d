"""Streaming: chunked speech -> the same BVH frames as offline generation, for every chunking."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import soundfile
import torch

from gesture.audio import audio_features_from_samples, read_audio, resample_audio
from gesture.checkpoint import OLD_TOP_DB
from gesture.config import compose_config
from gesture.errors import InputError
from gesture.generator import load_generator
from gesture.model.banded import banded_windows
from gesture.streaming import StreamingGenerator, load_streaming_model
from gesture.streaming.features import StreamingFeatures
from tests.streaming_checkpoint import RATE, SECONDS, STREAMING, checkpoint_for, features_of, speech_like


@pytest.fixture(scope="module")
def speech(tmp_path_factory) -> tuple[Path, np.ndarray]:
    """A WAV file (float samples, read back exactly) and its samples."""
    path = tmp_path_factory.mktemp("speech") / "speech.wav"
    soundfile.write(path, speech_like(SECONDS), RATE, subtype="FLOAT")
    return path, read_audio(path)[0]


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory, speech) -> Path:
    return checkpoint_for(tmp_path_factory.mktemp("ckpt"), speech[1], *STREAMING)


@pytest.fixture(scope="module")
def offline(checkpoint, speech) -> np.ndarray:
    torch.set_num_threads(1)
    return load_generator(checkpoint).generate_motion(speech[0]).values


def stream(generator: StreamingGenerator, samples: np.ndarray, sizes) -> np.ndarray:
    """Push `samples` in chunks of the sizes `sizes` yields; the frames of every push and finish."""
    frames, start = [], 0
    while start < samples.shape[0]:
        size = next(sizes)
        frames.append(generator.push(samples[start : start + size]))
        start += size
    frames.append(generator.finish())
    return np.concatenate(frames)


def repeat(size: int):
    while True:
        yield size


def random_sizes(seed: int):
    rng = np.random.default_rng(seed)
    while True:
        yield int(rng.integers(1, 3000))


@pytest.mark.parametrize(
    "sizes",
    [lambda: repeat(240), lambda: repeat(480), lambda: random_sizes(1), lambda: random_sizes(2)],
    ids=["10ms", "20ms", "random1", "random2"],
)
def test_streamed_frames_equal_offline_generation(checkpoint, speech, offline, sizes):
    model = load_streaming_model(checkpoint)
    assert len(banded_windows(offline.shape[0], 40, 10)) >= 2  # the stream crosses encoder windows
    streamed = stream(StreamingGenerator(model), speech[1], sizes())
    assert streamed.shape == offline.shape
    np.testing.assert_allclose(streamed, offline, atol=1e-5, rtol=0)


def test_one_sample_chunks_equal_offline_generation(checkpoint, speech, offline):
    samples = speech[1][: int(1.2 * RATE)]  # 36 frames: two encoder windows
    generator = StreamingGenerator(checkpoint)
    frames = [generator.push(samples[i : i + 1]) for i in range(samples.shape[0])]
    streamed = np.concatenate([*frames, generator.finish()])
    offline = load_generator(checkpoint)
    features = features_of(samples, offline.audio_settings)
    reference = offline.to_motion(offline.generate_features([features])[0]).values
    np.testing.assert_allclose(streamed, reference, atol=1e-5, rtol=0)


def test_frames_come_out_within_the_algorithmic_latency(checkpoint, speech):
    model = load_streaming_model(checkpoint)
    generator = StreamingGenerator(model)
    hop = RATE // 30
    for start in range(0, speech[1].shape[0], hop):
        generator.push(speech[1][start : start + hop])
        arrived_s = min(start + hop, speech[1].shape[0]) / RATE
        # every frame whose needed audio has arrived is out, and no other
        determined = int(np.floor((arrived_s - model.algorithmic_latency_s) * 30 + 1e-9)) + 1
        assert generator.frames_out == max(0, min(determined, int(arrived_s * 30)))


def test_incremental_features_equal_offline_features(speech):
    settings = {"fps": 30, "n_mfcc": 20, "n_fft": 2048, "fmax_hz": 8000, "top_db": None}
    offline = audio_features_from_samples(speech[1], RATE, **settings)
    features = StreamingFeatures(sample_rate=RATE, **settings)
    sizes = random_sizes(3)
    chunks, start = [], 0
    while start < speech[1].shape[0]:
        size = next(sizes)
        chunks.append(features.push(speech[1][start : start + size]))
        start += size
    streamed = np.concatenate([*chunks, features.finish()])
    assert streamed.shape == offline.shape
    np.testing.assert_allclose(streamed, offline, atol=1e-3, rtol=1e-6)


def test_full_attention_checkpoint_is_refused_in_one_line(tmp_path, speech):
    path = checkpoint_for(tmp_path, speech[1])
    with pytest.raises(InputError, match="attention_window: null.*cannot stream") as raised:
        StreamingGenerator(path)
    assert "\n" not in str(raised.value) and str(path) in str(raised.value)


def test_a_stream_at_44_1_khz_equals_offline_generation_of_the_file(checkpoint, speech, tmp_path):
    samples = resample_audio(speech[1][: int(1.2 * RATE)], RATE, 44100)
    wav = tmp_path / "speech_44k.wav"
    soundfile.write(wav, samples, 44100, subtype="FLOAT")
    offline = load_generator(checkpoint).generate_motion(wav).values
    streamed = stream(StreamingGenerator(load_streaming_model(checkpoint), 44100), samples, repeat(882))
    assert streamed.shape == offline.shape
    np.testing.assert_allclose(streamed, offline, atol=1e-5, rtol=0)


def test_at_another_rate_frames_come_out_within_that_rates_latency(checkpoint):
    model = load_streaming_model(checkpoint)
    rate, chunk = 8000, 80
    generator = StreamingGenerator(model, rate)
    assert generator.algorithmic_latency_s == model.latency_s(rate) > model.algorithmic_latency_s
    audio = resample_audio(speech_like(1.5), RATE, rate)
    waits = []
    for start in range(0, audio.shape[0], chunk):
        generator.push(audio[start : start + chunk])
        arrived_s = (start + chunk) / rate
        determined = int(np.floor((arrived_s - generator.algorithmic_latency_s) * 30 + 1e-9)) + 1
        assert generator.frames_out >= min(determined, int(arrived_s * 30))
        waits.append(arrived_s - chunk / rate - generator.frames_out / 30)
    assert max(waits) > model.algorithmic_latency_s  # the resampler's lag is part of the wait


@pytest.mark.parametrize(
    ("chunk", "problem"),
    [(np.zeros(480, dtype=np.int16), "float samples at full scale"), (np.zeros((480, 2)), "mono")],
    ids=["int16", "stereo"],
)
def test_a_chunk_that_is_not_mono_float_samples_is_refused(checkpoint, chunk, problem):
    generator = StreamingGenerator(load_streaming_model(checkpoint))
    with pytest.raises(InputError, match=problem):
        generator.push(chunk)


@pytest.mark.parametrize("call", ["push", "finish"])
def test_a_push_or_finish_after_finish_is_refused(checkpoint, call):
    generator = StreamingGenerator(load_streaming_model(checkpoint), 16000)
    generator.push(np.zeros(1600, dtype=np.float32))
    generator.finish()
    with pytest.raises(InputError, match=f"{call} after finish"):
        generator.push(np.zeros(160, dtype=np.float32)) if call == "push" else generator.finish()


def test_a_checkpoint_floored_per_recording_is_refused_with_a_working_override(tmp_path, speech):
    path = checkpoint_for(tmp_path, speech[1], STREAMING[0], *STREAMING[2:])
    with pytest.raises(InputError, match="train with data.audio.top_db=null") as raised:
        StreamingGenerator(path)
    override = str(raised.value).rsplit(" ", 1)[-1]
    assert compose_config("train", [override, "paths.output_dir=unused"]).data.audio.top_db is None
    # A checkpoint written before conf stated the floor was floored at OLD_TOP_DB.
    written = torch.load(path, weights_only=False)
    del written["gesture"]["config"]["data"]["audio"]["top_db"]
    torch.save(written, path)
    assert load_generator(path).audio_settings["top_db"] == OLD_TOP_DB
    with pytest.raises(InputError, match="data.audio.top_db"):
        StreamingGenerator(path)


@pytest.mark.parametrize("sizes", [lambda: repeat(1), lambda: random_sizes(3)], ids=["1sample", "random3"])
def test_a_pre_rolled_checkpoint_streams_what_it_generates_offline(tmp_path, speech, checkpoint, sizes):
    prerolled = checkpoint_for(tmp_path, speech[1], *STREAMING, "model.preroll_frames=7")
    samples = speech[1][: int(1.2 * RATE)]
    offline = load_generator(prerolled)
    reference = offline.to_motion(
        offline.generate_features([features_of(samples, offline.audio_settings)])[0]
    ).values
    streamed = stream(StreamingGenerator(load_streaming_model(prerolled)), samples, sizes())
    assert streamed.shape == reference.shape
    np.testing.assert_allclose(streamed, reference, atol=1e-5, rtol=0)
    plain = load_generator(checkpoint)
    without = plain.to_motion(plain.generate_features([features_of(samples, plain.audio_settings)])[0]).values
    assert np.abs(without - reference).max() > 1e-3  # the pre-roll changes the motion
