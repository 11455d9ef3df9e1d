"""`StreamingGenerator`: speech arrives in chunks, BVH frames come out as soon as they are determined.

The steps per chunk: incremental MFCC + delta (`StreamingFeatures`), standardised; the banded
encoder over its windows (`StreamingEncoder`); one decoder step per new frame (the decoding
engine's frame stepper, float32 or int8, as offline); pose features -> BVH channel values
(`StreamingMotion`). A generator is one stream of a `StreamScheduler`, which steps many streams
together. Put together, a stream's frames equal offline generation (`Generator.generate_motion`)
with the same checkpoint, up to float rounding, however the audio is chunked, when it comes at the
features' sample rate (`data.audio.sample_rate`). At another rate it is resampled on the fly by
soxr's stream (`gesture.streaming.resampling`), which gives exactly the samples offline resampling
gives, so the frames still equal offline generation up to float rounding.

Latency: frame k depicts time k / fps; it is determined once the audio up to
k / fps + `algorithmic_latency_s` has arrived (the features' look-ahead plus the encoder's,
`num_blocks * future` frames, plus at another rate the resampler's lag). Full-attention checkpoints (the paper's) attend to the whole
sentence and are refused: streaming them would mean waiting for the sentence's end.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from gesture.errors import InputError
from gesture.streaming.model import StreamingModel, read_streaming_model
from gesture.streaming.scheduler import StreamScheduler, mono_samples


def load_streaming_model(
    checkpoint: Path | str, decoder_weights: str = "float32", device: str = "cpu"
) -> StreamingModel:
    """`read_streaming_model`, then one stream of silence through every step, so that the first
    real chunk does not pay for librosa's lazy imports and numba's compilation (over a second)."""
    model = read_streaming_model(checkpoint, decoder_weights, device)
    generator = StreamingGenerator(model)
    frame = model.sample_rate // model.fps
    generator.push(np.zeros(round(model.algorithmic_latency_s * model.sample_rate) + frame, dtype=np.float32))
    generator.finish()
    return model


class StreamingGenerator:
    """One stream: `push(chunk)` mono float32 samples (any length, at `sample_rate` Hz, given once)
    -> the BVH frames now determined, `(n, channels)` float64 in the skeleton's channel order;
    `finish()` -> the rest, once; InputError for a push or finish after it. `model`: a
    `StreamingModel` (shared by many streams) or a checkpoint path.
    """

    def __init__(self, model: StreamingModel | Path | str, sample_rate: int | None = None) -> None:
        self.model = model if isinstance(model, StreamingModel) else load_streaming_model(model)
        self.scheduler = StreamScheduler(self.model)
        self._id = self.scheduler.open(sample_rate)
        self.stream = self.scheduler.streams[self._id]
        self.sample_rate = self.stream.sample_rate
        self.algorithmic_latency_s = self.model.latency_s(self.sample_rate)

    @property
    def frames_out(self) -> int:
        return self.stream.frames_out

    def push(self, chunk: np.ndarray) -> np.ndarray:
        self._check_open("push")
        return self.scheduler.step({self._id: mono_samples(chunk)})[self._id]

    def finish(self) -> np.ndarray:
        """The frames after the last chunk, up to `feature_frame_count(samples, sample_rate, fps)` in all."""
        self._check_open("finish")
        return self.scheduler.step({self._id: None})[self._id]

    def _check_open(self, call: str) -> None:
        if self._id not in self.scheduler.streams:
            raise InputError(f"{call} after finish: this stream has ended; start a new StreamingGenerator")
