"""`StreamingGenerator`: speech arrives in chunks, BVH frames come out as soon as they are determined.

The steps per chunk: incremental MFCC + delta (`StreamingFeatures`), standardised; the banded
encoder over its windows (`StreamingEncoder`); one decoder step per new frame (the decoding
engine's frame stepper, float32 or int8, as offline); pose features -> BVH channel values
(`StreamingMotion`). Put together, a stream's frames equal offline generation
(`Generator.generate_motion`) with the same checkpoint, up to float rounding, however the audio is
chunked, when it comes at the features' sample rate (`data.audio.sample_rate`); at another rate it
is resampled on the fly (soxr's stream), close to but not equal to offline's one-shot resampling.

Latency: frame k depicts time k / fps; it is determined once the audio up to
k / fps + `algorithmic_latency_s` has arrived (the features' look-ahead plus the encoder's,
`num_blocks * future` frames). Full-attention checkpoints (the paper's) attend to the whole
sentence and are refused: streaming them would mean waiting for the sentence's end.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import soxr
import torch

from gesture.audio.features import feature_frame_count
from gesture.decoding.build import build_stepper
from gesture.decoding.float_step import FrameStepper
from gesture.errors import InputError
from gesture.generator import Generator, load_generator
from gesture.model.banded import receptive_field
from gesture.motion import Motion
from gesture.streaming.encoder import StreamingEncoder
from gesture.streaming.features import StreamingFeatures
from gesture.streaming.motion import StreamingMotion


@dataclass
class StreamingModel:
    """What every stream of one checkpoint shares, loaded once: the offline `generator` (net in eval
    mode, statistics, skeleton, feature settings) and the decoder's frame `stepper`."""

    generator: Generator
    stepper: FrameStepper
    source: str

    @property
    def template(self) -> Motion:
        return self.generator.template

    @property
    def fps(self) -> int:
        return self.generator.fps

    @property
    def sample_rate(self) -> int:
        """The features' sample rate, Hz: streams at this rate are exact."""
        return int(self.generator.audio_settings["sample_rate"])

    @property
    def algorithmic_latency_s(self) -> float:
        """Seconds between the time a frame depicts and the arrival of the last audio it needs."""
        net = self.generator.net
        ahead = receptive_field(net.encoder.attention_window, len(net.encoder.blocks))[1]
        features = StreamingFeatures(fps=self.fps, **self.generator.audio_settings)
        return ahead / self.fps + features.look_ahead_samples / self.sample_rate


def load_streaming_model(
    checkpoint: Path | str, decoder_weights: str = "float32", device: str = "cpu"
) -> StreamingModel:
    """Load a checkpoint for streaming; InputError naming it when it cannot stream (full attention,
    or features floored at the whole recording's loudness) or cannot be read."""
    generator = load_generator(checkpoint, device, decoder_weights=decoder_weights)
    if generator.net.encoder.attention_window is None:
        raise InputError(
            f"{checkpoint}: the encoder attends to the whole input (model.encoder.attention_window: null), "
            "so it cannot stream; train one with a window, e.g. +experiment=demo_streaming"
        )
    if generator.audio_settings.get("top_db", 80.0) is not None:
        raise InputError(
            f"{checkpoint}: its features floor the log-mel power at the whole recording's loudest frame "
            "(data.audio.top_db), which a stream cannot know; train with data.audio.top_db=null"
        )
    model = StreamingModel(generator, build_stepper(generator.net.decoder, decoder_weights), str(checkpoint))
    _warm_up(model)
    return model


def _warm_up(model: StreamingModel) -> None:
    """Stream silence through every step once, so that the first real chunk does not pay for
    librosa's lazy imports and numba's compilation (over a second)."""
    generator = StreamingGenerator(model)
    frame = model.sample_rate // model.fps
    generator.push(np.zeros(round(model.algorithmic_latency_s * model.sample_rate) + frame, dtype=np.float32))
    generator.finish()


class StreamingGenerator:
    """One stream: `push(chunk)` mono float32 samples (any length, at `sample_rate` Hz, given once)
    -> the BVH frames now determined, `(n, channels)` float64 in the skeleton's channel order;
    `finish()` -> the rest. `model`: a `StreamingModel` (shared by many streams) or a checkpoint path.
    """

    def __init__(self, model: StreamingModel | Path | str, sample_rate: int | None = None) -> None:
        self.model = model if isinstance(model, StreamingModel) else load_streaming_model(model)
        generator = self.model.generator
        self.sample_rate = self.model.sample_rate if sample_rate is None else int(sample_rate)
        if self.sample_rate <= 0:
            raise InputError(f"sample rate must be a positive number of Hz, got {sample_rate}")
        self._resampler = (
            None
            if self.sample_rate == self.model.sample_rate
            else soxr.ResampleStream(
                self.sample_rate, self.model.sample_rate, 1, dtype="float32", quality="HQ"
            )
        )
        self.samples_in = 0
        self.features = StreamingFeatures(fps=generator.fps, **generator.audio_settings)
        net = generator.net
        self.encoder = StreamingEncoder(net.encoder, net.encoder_window, net.encoder_overlap)
        self.motion = StreamingMotion(generator.template, generator.pose_joints)
        stepper = self.model.stepper
        like = generator.audio_mean
        self._state = stepper.initial_state(1, like)
        self._pose = like.new_zeros(1, net.decoder.pose_dim)
        self.frames_out = 0

    @property
    def frame_time(self) -> float:
        return 1.0 / self.model.fps

    def push(self, chunk: np.ndarray) -> np.ndarray:
        samples = np.asarray(chunk, dtype=np.float32).reshape(-1)
        if not np.isfinite(samples).all():
            raise InputError("audio samples hold NaN or infinity")
        self.samples_in += samples.shape[0]
        if self._resampler is not None:
            samples = self._resampler.resample_chunk(samples)
        return self._frames(self.features.push(samples), final=False)

    def finish(self) -> np.ndarray:
        """The frames after the last chunk, up to `feature_frame_count(samples, sample_rate, fps)` in all."""
        features = [np.zeros((0, 2 * self.features.settings["n_mfcc"]), dtype=np.float32)]
        if self._resampler is not None:
            # As offline: the resampled length is exactly ceil(samples * to / from).
            expected = -(-self.samples_in * self.model.sample_rate // self.sample_rate)
            tail = self._resampler.resample_chunk(np.zeros(0, dtype=np.float32), last=True)
            room = max(0, expected - self.features.samples_in)
            features.append(self.features.push(np.pad(tail, (0, max(0, room - tail.shape[0])))[:room]))
        emitted = self.features.frames_out - features[-1].shape[0]
        features.append(self.features.finish())
        total = feature_frame_count(self.samples_in, self.sample_rate, self.model.fps)
        return self._frames(np.concatenate(features)[: max(0, total - emitted)], final=True)

    @torch.inference_mode()
    def _frames(self, features: np.ndarray, final: bool) -> np.ndarray:
        generator = self.model.generator
        audio = torch.from_numpy(features).to(generator.audio_mean.device)
        encoding = self.encoder.push((audio - generator.audio_mean) / generator.audio_std)
        if final:
            encoding = torch.cat([encoding, self.encoder.finish()])
        if encoding.shape[0] == 0:
            return self.motion.convert(np.zeros((0, generator.pose_mean.numel()), dtype=np.float32))
        stepper = self.model.stepper
        gates = stepper.encoder_gates(encoding[None])
        poses = encoding.new_empty(encoding.shape[0], self._pose.shape[1])
        for offset in range(encoding.shape[0]):
            self._pose, self._state = stepper.step(self._pose, gates[:, offset], self._state)
            poses[offset] = self._pose[0]
        features = (poses * generator.pose_std + generator.pose_mean).cpu().numpy()
        self.frames_out += features.shape[0]
        return self.motion.convert(features)
