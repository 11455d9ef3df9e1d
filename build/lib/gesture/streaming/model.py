"""`StreamingModel`: what every stream of one checkpoint shares, and how a checkpoint is read for streaming."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gesture.decoding.build import build_stepper
from gesture.decoding.float_step import FrameStepper
from gesture.errors import InputError
from gesture.generator import Generator, load_generator
from gesture.model.banded import receptive_field
from gesture.motion import Motion
from gesture.motion.retarget import Retargeter
from gesture.streaming.features import StreamingFeatures
from gesture.streaming.resampling import resampler_lag_s


@dataclass
class StreamingModel:
    """What every stream of one checkpoint shares, loaded once: the offline `generator` (net in eval
    mode, statistics, skeleton, feature settings) and the decoder's frame `stepper`."""

    generator: Generator
    stepper: FrameStepper
    source: str
    retargeter: Retargeter | None = None

    @property
    def template(self) -> Motion:
        """One frame of the skeleton the frames are sent on: the checkpoint's, or the `retargeter`'s
        target (docs/character.md)."""
        if self.retargeter is None:
            return self.generator.template
        target = self.retargeter.target
        return Motion(target, self.generator.template.frame_time, np.zeros((1, target.num_channels)))

    @property
    def fps(self) -> int:
        return self.generator.fps

    @property
    def sample_rate(self) -> int:
        """The features' sample rate, Hz: streams at this rate are exact."""
        return int(self.generator.audio_settings["sample_rate"])

    @property
    def algorithmic_latency_s(self) -> float:
        """Seconds between the time a frame depicts and the arrival of the last audio it needs, for
        audio at the features' rate: the features' and the encoder's look-ahead."""
        net = self.generator.net
        ahead = receptive_field(net.encoder.attention_window, len(net.encoder.blocks))[1]
        features = StreamingFeatures(fps=self.fps, **self.generator.audio_settings)
        return ahead / self.fps + features.look_ahead_samples / self.sample_rate

    def latency_s(self, sample_rate: int) -> float:
        """`algorithmic_latency_s` for a stream at `sample_rate` Hz: plus, at another rate than the
        features', the most its resampler holds back (`resampler_lag_s`)."""
        return self.algorithmic_latency_s + resampler_lag_s(sample_rate, self.sample_rate)


def read_streaming_model(
    checkpoint: Path | str, decoder_weights: str = "float32", device: str = "cpu"
) -> StreamingModel:
    """A checkpoint for streaming; InputError naming it when it cannot stream (full attention, or
    features floored at the whole recording's loudness) or cannot be read."""
    generator = load_generator(checkpoint, device, decoder_weights=decoder_weights)
    if generator.net.encoder.attention_window is None:
        raise InputError(
            f"{checkpoint}: the encoder attends to the whole input (model.encoder.attention_window: null), "
            "so it cannot stream; train one with a window, e.g. +experiment=demo_streaming"
        )
    if generator.audio_settings["top_db"] is not None:
        raise InputError(
            f"{checkpoint}: its features floor the log-mel power at the whole recording's loudest frame "
            "(data.audio.top_db), which a stream cannot know; train with data.audio.top_db=null"
        )
    return StreamingModel(generator, build_stepper(generator.net.decoder, decoder_weights), str(checkpoint))
