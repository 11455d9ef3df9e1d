"""`StreamScheduler`: many streams of one checkpoint stepped together, one batch per tick.

A tick (`step`) takes the audio that has arrived for any of the open streams and returns each
one's newly determined BVH frames. Per stream: resampling (when its rate is not the features').
Then for all of them at once: the incremental MFCC + delta (`StreamingFeatures`, one MFCC call
for all streams that complete as many frames), the
standardisation, the banded encoder's increments (`StreamingEncoder`: one product per step over
every stream's new frames), the decoder's steps (one batched `FrameStepper.step` per frame offset
over the streams that have a frame there, so that the decoder's weights are read once per offset,
not once per stream) and the BVH values (`StreamingMotion`, vectorised over the streams).

Each stream's frames equal its frames streamed alone up to float rounding (float32 decoder
weights), and so equal offline generation (`gesture.streaming.generator`). With int8 decoder
weights a step's result does not depend on its batch-mates either, up to float rounding, but where
such a rounding moves an activation across a quantization step, free-running decoding carries the
difference on (`gesture.decoding.int8_step`): a stream's motion moves slightly with its batch-mates.

Streams open (`open`) and close (`close`, or a `None` chunk: the stream's end) at any time; a
closed stream's state is dropped. Not thread-safe: one tick at a time, and `open` / `close`
between ticks.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from itertools import count

import numpy as np
import soxr
import torch
from torch.nn.utils.rnn import pad_sequence

from gesture.audio.features import feature_frame_count
from gesture.decoding.lstm_state import StepState
from gesture.errors import InputError
from gesture.streaming.encoder import EncoderTrack, StreamingEncoder
from gesture.streaming.features import StreamingFeatures, push_streams
from gesture.streaming.model import StreamingModel
from gesture.streaming.motion import MotionTrack, StreamingMotion
from gesture.streaming.resampling import stream_resampler


@dataclass
class StreamState:
    """One stream: its audio rate and resampler, features, encoder and decoder state and output track."""

    sample_rate: int
    resampler: soxr.ResampleStream | None
    features: StreamingFeatures
    pose: torch.Tensor  # (1, pose_dim), the last predicted (standardised) pose
    state: StepState  # the decoder's LSTM state, columns (H, 1)
    encoder: EncoderTrack = field(default_factory=EncoderTrack)
    motion: MotionTrack = field(default_factory=MotionTrack)
    samples_in: int = 0
    frames_out: int = 0


def mono_samples(chunk: np.ndarray) -> np.ndarray:
    """A pushed chunk as `(n,)` float32; InputError unless it is mono float samples at full scale
    1.0 (as `gesture.audio.read_audio` gives them), all finite. Integer PCM and several channels
    are refused rather than guessed at."""
    array = np.asarray(chunk)
    if not np.issubdtype(array.dtype, np.floating):
        raise InputError(
            f"audio chunks must be float samples at full scale 1.0, got {array.dtype} "
            "(divide 16-bit PCM by 32768, as gesture.audio.read_audio reads it)"
        )
    if array.ndim != 1:
        raise InputError(
            f"audio chunks must be mono samples of shape (n,), got shape {array.shape} "
            "(average the channels, as gesture.audio.read_audio does)"
        )
    if not np.isfinite(array).all():
        raise InputError("audio samples hold NaN or infinity")
    return array.astype(np.float32, copy=False)


class StreamScheduler:
    """Steps every open stream of `model` together (see the module docstring)."""

    def __init__(self, model: StreamingModel) -> None:
        self.model = model
        generator = model.generator
        net = generator.net
        self.encoder = StreamingEncoder(net.encoder, net.encoder_window, net.encoder_overlap)
        self.motion = StreamingMotion(generator.template, generator.pose_joints, model.retargeter)
        self.streams: dict[int, StreamState] = {}
        self._ids = count()

    def open(self, sample_rate: int | None = None) -> int:
        """A new stream of mono float32 samples at `sample_rate` Hz (the features' rate by default); its id."""
        generator = self.model.generator
        rate = self.model.sample_rate if sample_rate is None else int(sample_rate)
        if rate <= 0:
            raise InputError(f"sample rate must be a positive number of Hz, got {sample_rate}")
        resampler = None if rate == self.model.sample_rate else stream_resampler(rate, self.model.sample_rate)
        like = generator.audio_mean
        stream = StreamState(
            sample_rate=rate,
            resampler=resampler,
            features=StreamingFeatures(fps=generator.fps, **generator.audio_settings),
            pose=like.new_zeros(1, generator.net.decoder.pose_dim),
            state=self.model.stepper.initial_state(1, like),
        )
        stream_id = next(self._ids)
        self.streams[stream_id] = stream
        return stream_id

    def close(self, stream_id: int) -> None:
        """Drop a stream's state (nothing if it is closed already)."""
        self.streams.pop(stream_id, None)

    def step(self, chunks: Mapping[int, np.ndarray | None]) -> dict[int, np.ndarray]:
        """One tick: `chunks[id]` the new samples of open stream `id` (any length) or None for its end
        -> `id` -> its newly determined frames `(n, channels)` float64 in the skeleton's BVH channel
        order (after None: all its remaining frames, and the stream is closed). Every chunk is
        checked before any stream is stepped: a bad one is an InputError that names its stream, and
        leaves every stream as it was."""
        samples = {}
        for stream_id, chunk in chunks.items():
            if stream_id not in self.streams:
                raise KeyError(f"stream {stream_id} is not open")
            if chunk is not None:
                try:
                    samples[stream_id] = mono_samples(chunk)
                except InputError as error:
                    raise InputError(f"stream {stream_id}: {error}") from None
        ids = list(chunks)
        streams = [self.streams[i] for i in ids]
        pushed = [i for i in ids if chunks[i] is not None]
        new = dict(
            zip(
                pushed,
                self._push([self.streams[i] for i in pushed], [samples[i] for i in pushed]),
                strict=True,
            )
        )
        features = [self._features(self.streams[i]) if chunks[i] is None else new[i] for i in ids]
        frames = self._frames(streams, features, [chunks[i] is None for i in ids])
        for stream_id in ids:
            if chunks[stream_id] is None:
                self.close(stream_id)
        return dict(zip(ids, frames, strict=True))

    @staticmethod
    def _push(streams: list[StreamState], samples: list[np.ndarray]) -> list[np.ndarray]:
        """Each stream's new samples -> its feature frames now determined (MFCCs batched)."""
        for stream, chunk in zip(streams, samples, strict=True):
            stream.samples_in += chunk.shape[0]
        resampled = [
            chunk if stream.resampler is None else stream.resampler.resample_chunk(chunk)
            for stream, chunk in zip(streams, samples, strict=True)
        ]
        return push_streams([stream.features for stream in streams], resampled)

    def _features(self, stream: StreamState) -> np.ndarray:
        """The feature frames after a stream's last chunk, up to `feature_frame_count(samples,
        sample_rate, fps)` in all."""
        features = stream.features
        parts = [np.zeros((0, 2 * features.settings["n_mfcc"]), dtype=np.float32)]
        if stream.resampler is not None:
            # As offline: the resampled length is exactly ceil(samples * to / from).
            expected = -(-stream.samples_in * self.model.sample_rate // stream.sample_rate)
            tail = stream.resampler.resample_chunk(np.zeros(0, dtype=np.float32), last=True)
            room = max(0, expected - features.samples_in)
            parts.append(features.push(np.pad(tail, (0, max(0, room - tail.shape[0])))[:room]))
        emitted = features.frames_out - parts[-1].shape[0]
        parts.append(features.finish())
        total = feature_frame_count(stream.samples_in, stream.sample_rate, self.model.fps)
        return np.concatenate(parts)[: max(0, total - emitted)]

    @torch.inference_mode()
    def _frames(
        self, streams: list[StreamState], features: list[np.ndarray], final: list[bool]
    ) -> list[np.ndarray]:
        """Feature frames of each stream -> its new BVH frames: encoder, decoder and BVH values batched."""
        generator = self.model.generator
        if not streams:
            return []
        audio = torch.from_numpy(np.concatenate(features)).to(generator.audio_mean.device)
        audio = ((audio - generator.audio_mean) / generator.audio_std).split([f.shape[0] for f in features])
        encodings = self.encoder.push([s.encoder for s in streams], audio, final)
        prerolls = [self._preroll(s, e) for s, e in zip(streams, encodings, strict=True)]
        decoded = self._decode(streams, [e for e, _ in prerolls])
        counts = [e.shape[0] for e in encodings]
        poses = pad_sequence(
            [decoded[b, skip : skip + counts[b]] for b, (_, skip) in enumerate(prerolls)], batch_first=True
        )
        poses = poses * generator.pose_std + generator.pose_mean
        values = self.motion.convert([s.motion for s in streams], poses.cpu().numpy(), counts)
        for stream, frames in zip(streams, counts, strict=True):
            stream.frames_out += frames
        return values

    def _preroll(self, stream: StreamState, encoding: torch.Tensor) -> tuple[torch.Tensor, int]:
        """A stream's new encodings `(m, model_dim)` with the net's pre-roll before its first frame
        (`HybridSeq2Seq.with_preroll`, as offline), and how many leading poses to drop."""
        net = self.model.generator.net
        if stream.frames_out > 0 or encoding.shape[0] == 0 or net.preroll_frames == 0:
            return encoding, 0
        return net.with_preroll(encoding[None])[0], net.preroll_frames

    def _decode(self, streams: list[StreamState], encodings: list[torch.Tensor]) -> torch.Tensor:
        """One decoder step per new frame of every stream, batched across streams: `encodings[b]
        (m_b, model_dim)` -> standardised poses `(B, max m_b, pose_dim)` (zeros past m_b). Streams
        are stepped longest first, so that those with a frame at an offset are a prefix of the batch."""
        stepper = self.model.stepper
        like = self.model.generator.audio_mean
        counts = [e.shape[0] for e in encodings]
        order = sorted(range(len(streams)), key=lambda b: -counts[b])
        poses = like.new_zeros(len(streams), max(counts), stepper.pose_dim)
        if max(counts) == 0:
            return poses
        gates = stepper.encoder_gates(torch.cat(encodings)).split(counts)
        gates = pad_sequence([gates[b] for b in order], batch_first=True)  # (B, max m, 4H), longest first
        width = sum(1 for c in counts if c > 0)
        ordered = [streams[b] for b in order[:width]]
        pose = torch.cat([s.pose for s in ordered])
        state = tuple(
            tuple(torch.cat(layer, dim=1) for layer in zip(*(s.state[i] for s in ordered), strict=True))
            for i in (0, 1)
        )
        stepped = like.new_zeros(width, gates.shape[1], stepper.pose_dim)
        for offset in range(gates.shape[1]):
            active = sum(1 for b in order[:width] if counts[b] > offset)
            if active < pose.shape[0]:
                self._keep(ordered[active : pose.shape[0]], pose, state, active)
                pose, state = pose[:active], tuple(tuple(t[:, :active] for t in layer) for layer in state)
            pose, state = stepper.step(pose, gates[:active, offset], state)
            stepped[:active, offset] = pose
        self._keep(ordered[: pose.shape[0]], pose, state, 0)
        poses[order[:width]] = stepped
        return poses

    @staticmethod
    def _keep(streams: list[StreamState], pose: torch.Tensor, state: StepState, first: int) -> None:
        """Store batch columns `first..` of the decoder's pose and state back into `streams`."""
        for column, stream in enumerate(streams, start=first):
            stream.pose = pose[column : column + 1]
            stream.state = tuple(tuple(t[:, column : column + 1] for t in layer) for layer in state)
