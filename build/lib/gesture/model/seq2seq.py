"""The hybrid seq2seq network of the paper: Transformer audio encoder + autoregressive LSTM decoder.

Training (`forward`) feeds the decoder, at frame t, the pose of frame t-1: the ground truth where
the teacher mask says so, else the model's own prediction, detached (the Dance Revolution
curriculum). Inference (`generate`) feeds back its own predictions throughout, over any length.
The one-frame steps of both (the curriculum's look-ahead, free-running decoding) come from the
caller, from the fast-decoding engine `gesture.decoding`; the net itself is plain `nn.Module`s.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol

import torch
from torch import nn

from gesture.errors import InputError
from gesture.model.banded import encode_banded
from gesture.model.decoder import LSTMDecoder, LSTMState
from gesture.model.encoder import TransformerEncoder

Decoding = Callable[[torch.Tensor, torch.Tensor], torch.Tensor]
"""Free-running decoding: `(encoding (B, T, model_dim), start_pose (B, pose_dim)) -> poses (B, T,
pose_dim)`, no gradients (`gesture.decoding.build_decoding`)."""


class SelfFedSteps(Protocol):
    """Runs of self-fed decoder steps (`gesture.decoding`'s `EagerSteps`, `GraphedSteps`):
    `stepper.encoder_gates(encoding (B, T, model_dim)) -> (B, T, 4H)`, then `run(gates (B, n, 4H),
    start_pose (B, pose_dim), state) -> (poses (B, n, pose_dim), state after the last step)`."""

    stepper: Any

    def run(
        self, gates: torch.Tensor, start_pose: torch.Tensor, state: LSTMState
    ) -> tuple[torch.Tensor, LSTMState]: ...


class LookAhead(Protocol):
    """Picks the runner of a forward's self-fed steps (`gesture.decoding.look_ahead.LookAheadSteps`)."""

    def runner(self, decoder: LSTMDecoder, encoding: torch.Tensor) -> SelfFedSteps: ...


def prediction_segments(pattern: torch.Tensor) -> list[tuple[int, int]]:
    """How the no-grad pass of a curriculum forward walks a `(T,)` teacher pattern (True =
    teacher-forced; frame 0 counts as teacher-forced, it is fed the start pose).

    Consecutive `(start, stop)` frame ranges covering 0 up to the last self-fed frame: each starts
    at frame 0 or at a self-fed frame and stops at the next self-fed frame. Only a range's first
    frame can be self-fed, so all its inputs are known when it starts and it runs in one call; the
    prediction at its last frame is the input of frame `stop`. With p self-fed then q teacher-forced
    frames this is p - 1 single frames, then one range of 1 + q frames, repeated.
    """
    self_fed = [t for t, teacher in enumerate(pattern.tolist()) if t > 0 and not teacher]
    return list(zip([0, *self_fed[:-1]], self_fed, strict=True))


def look_ahead_runs(pattern: torch.Tensor) -> list[tuple[int, int, bool]]:
    """`prediction_segments(pattern)` with consecutive single frames joined: `(start, stop, stepped)`.

    A stepped run steps frames start..stop-1 one at a time, each fed the previous one's prediction
    (the first is fed frame `start`'s known input); its predictions are the inputs of frames
    start+1..stop. Any other run is one range of several frames, run in one fused call.
    """
    runs: list[tuple[int, int, bool]] = []
    for start, stop in prediction_segments(pattern):
        single = stop - start == 1
        if single and runs and runs[-1][2] and runs[-1][1] == start:
            runs[-1] = (runs[-1][0], stop, True)
        else:
            runs.append((start, stop, single))
    return runs


def encoder_windows(length: int, window: int, overlap: int) -> list[tuple[int, int]]:
    """How to encode `length` frames in windows of at most `window` frames: `[(start, stop), ...]`.

    Windows start every `window - overlap` frames, so consecutive windows share exactly `overlap`
    frames (the last one may be shorter); together they cover 0..length.
    """
    stride = window - overlap
    windows = [(0, min(window, length))]
    while windows[-1][1] < length:
        start = windows[-1][0] + stride
        windows.append((start, min(start + window, length)))
    return windows


def crossfade_weights(start: int, stop: int, length: int, overlap: int) -> torch.Tensor:
    """`(stop - start,)` weights of one window's encoding: ramping linearly from 0 to 1 over the
    `overlap` frames it shares with the previous window, and from 1 to 0 over those it shares
    with the next, so that the weights of all windows sum to 1 on every frame."""
    weights = torch.ones(stop - start)
    ramp = (torch.arange(overlap) + 0.5) / overlap
    if start > 0:
        weights[:overlap] = ramp
    if stop < length:
        weights[-overlap:] = weights[-overlap:] * ramp.flip(0)
    return weights


class HybridSeq2Seq(nn.Module):
    """Audio features `(B, T, audio_dim)` -> poses `(B, T, pose_dim)`.

    `encoder_window` is the longest input the encoder sees at once (the longest training
    sentence, in frames); longer inputs are encoded in windows overlapping by `encoder_overlap`
    frames (see `encoder_windows`). The start pose fed at frame 0 defaults to zeros, the mean pose
    in standardised feature space. Free-running decoding first runs `preroll_frames` steps fed the
    first frame's encoding and throws their poses away (`with_preroll`), so that the decoder state
    has settled when frame 0 is decoded. ValueError for settings that do not fit together.
    """

    def __init__(
        self,
        encoder: TransformerEncoder,
        decoder: LSTMDecoder,
        encoder_window: int,
        encoder_overlap: int,
        preroll_frames: int = 0,
    ) -> None:
        super().__init__()
        if isinstance(preroll_frames, bool) or not isinstance(preroll_frames, int) or preroll_frames < 0:
            raise InputError(f"model.preroll_frames must be a whole number >= 0, got {preroll_frames!r}")
        if encoder.model_dim != decoder.encoding_dim:
            raise InputError(
                f"model.encoder.model_dim ({encoder.model_dim}) must equal model.decoder.encoding_dim "
                f"({decoder.encoding_dim})"
            )
        if not 0 < encoder_overlap <= encoder_window // 2:
            raise InputError(
                "need 0 < model.encoder_overlap <= model.encoder_window / 2 (each frame in at most two "
                f"windows), got model.encoder_overlap={encoder_overlap}, model.encoder_window={encoder_window}; "
                "the window is the longest training sentence (data.segmentation.max_duration_s x data.fps, "
                "unless model.encoder_window is set): raise data.segmentation.max_duration_s or lower "
                "model.encoder_overlap"
            )
        self.encoder = encoder
        self.decoder = decoder
        self.encoder_window = encoder_window
        self.encoder_overlap = encoder_overlap
        self.preroll_frames = preroll_frames

    def forward(
        self,
        audio: torch.Tensor,
        poses: torch.Tensor,
        padding_mask: torch.Tensor,
        teacher_mask: torch.Tensor | None = None,
        start_pose: torch.Tensor | None = None,
        look_ahead: LookAhead | None = None,
    ) -> torch.Tensor:
        """Training pass: `audio (B, T, audio_dim)`, ground-truth `poses (B, T, pose_dim)`,
        `padding_mask (B, T)` bool True = padding, `teacher_mask (B, T)` bool or None,
        `start_pose (B, pose_dim)` or None (zeros) -> predicted poses `(B, T, pose_dim)`.

        The decoder input at frame t is `poses[:, t-1]` where `teacher_mask[:, t]` is True, else the
        model's own prediction for frame t-1, detached; at t = 0 the start pose. The mask is the
        same for every sequence (the curriculum pattern; None: all True) and is read on the host
        only: pass it on the CPU so that no check waits for the GPU. Self-fed predictions come from a
        no-grad pass first (`_with_self_fed_poses`, stepped by `look_ahead`, which the mask needs
        when it has self-fed frames); then one fused LSTM call runs the sequence, equal to
        frame-by-frame stepping up to float rounding. Inputs longer than `encoder_window` are
        encoded in windows. Predictions at padding frames are unspecified. ValueError for inputs of
        other shapes or dtypes.
        """
        teacher_mask = None if teacher_mask is None else teacher_mask.cpu()
        self._check_batch(audio, poses, padding_mask, teacher_mask, start_pose)
        encoding = self.encode(audio, padding_mask)
        start = poses.new_zeros(poses.shape[0], poses.shape[2]) if start_pose is None else start_pose
        previous = torch.cat([start[:, None], poses[:, :-1]], dim=1)
        if teacher_mask is not None and not bool(teacher_mask[0, 1:].all()):
            if look_ahead is None:
                raise ValueError("forward: a teacher_mask with self-fed frames needs a look_ahead")
            with torch.no_grad():
                steps = look_ahead.runner(self.decoder, encoding)
                previous = self._with_self_fed_poses(previous, encoding.detach(), teacher_mask[0], steps)
        predicted, _ = self.decoder.run(previous, encoding, self.decoder.initial_state(poses.shape[0], poses))
        return predicted

    def _with_self_fed_poses(
        self,
        previous: torch.Tensor,
        encoding: torch.Tensor,
        pattern: torch.Tensor,
        steps: SelfFedSteps,
    ) -> torch.Tensor:
        """Decoder inputs `(B, T, pose_dim)` with every self-fed frame t (`pattern[t]` False, t > 0)
        replaced by the model's prediction for frame t-1. Call without gradients.

        Walks `look_ahead_runs(pattern)`: a range of several frames (a teacher-forced span and the
        self-fed frame before it) is one fused LSTM call, a run of self-fed frames goes to `steps`.
        Frames from the last self-fed one on are not needed and not run.
        """
        previous = previous.clone()
        runs = look_ahead_runs(pattern)
        encoder_gates = steps.stepper.encoder_gates(encoding[:, : runs[-1][1]])
        state = self.decoder.initial_state(previous.shape[0], previous)
        for start, stop, stepped in runs:
            if stepped:
                poses, state = steps.run(encoder_gates[:, start:stop], previous[:, start], state)
                previous[:, start + 1 : stop + 1] = poses
            else:
                predicted, state = self.decoder.run(previous[:, start:stop], encoding[:, start:stop], state)
                previous[:, stop] = predicted[:, -1]
        return previous

    def encode(self, audio: torch.Tensor, padding_mask: torch.Tensor | None = None) -> torch.Tensor:
        """The latent sequence z for any length: `audio (B, T, audio_dim)`, `padding_mask (B, T)`
        bool True = padding, at the end of each sequence (or None) -> `(B, T, model_dim)`, zero
        or unspecified at padding frames.

        A sequence longer than `encoder_window` frames is encoded in windows overlapping by
        `encoder_overlap` frames, cross-faded (`crossfade_weights`); the windows and weights of each
        sequence follow its own length, so its encoding is the same alone as padded into a batch.
        A banded encoder (`attention_window`) is windowed on a grid that does not depend on the
        length (`gesture.model.banded.encode_banded`), so that it can stream.
        """
        if self.encoder.attention_window is not None:
            return encode_banded(self.encoder, audio, padding_mask, self.encoder_window, self.encoder_overlap)
        frames = audio.shape[1]
        if frames <= self.encoder_window:
            return self.encoder(audio, padding_mask)
        lengths = [frames] * audio.shape[0] if padding_mask is None else self._sequence_lengths(padding_mask)
        encoding = audio.new_zeros(audio.shape[0], frames, self.encoder.model_dim)
        for start, stop in encoder_windows(frames, self.encoder_window, self.encoder_overlap):
            window_mask = None if padding_mask is None else padding_mask[:, start:stop]
            weights = torch.stack([self._window_weights(start, stop, length) for length in lengths]).to(audio)
            encoding[:, start:stop] += self.encoder(audio[:, start:stop], window_mask) * weights[:, :, None]
        return encoding

    def _window_weights(self, start: int, stop: int, length: int) -> torch.Tensor:
        """`(stop - start,)` weights of the batch's window [start, stop) for a sequence of `length`
        real frames: its own cross-fade where its own windows (`encoder_windows(length, ...)`) hold
        one starting at `start` (that window ends at its last real frame at the latest, and padding
        keys are masked, so the encoder sees what it sees alone), else zeros."""
        weights = torch.zeros(stop - start)
        own = dict(encoder_windows(length, self.encoder_window, self.encoder_overlap))
        if length > 0 and start in own:
            weights[: own[start] - start] = crossfade_weights(start, own[start], length, self.encoder_overlap)
        return weights

    @staticmethod
    def _sequence_lengths(padding_mask: torch.Tensor) -> list[int]:
        """Real frames per sequence of a `(B, T)` padding mask; ValueError unless all padding is at the end."""
        lengths = (~padding_mask).sum(dim=1)
        frame = torch.arange(padding_mask.shape[1], device=padding_mask.device)
        if not bool((padding_mask == (frame[None] >= lengths[:, None])).all()):
            raise ValueError("encode: padding must come after each sequence's frames (padding_mask)")
        return lengths.tolist()

    @torch.no_grad()
    def generate(
        self,
        audio: torch.Tensor,
        start_pose: torch.Tensor,
        decoding: Decoding,
        padding_mask: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """Fully autoregressive inference: `audio (B, T, audio_dim)` of any T, `start_pose
        (B, pose_dim)`, `padding_mask (B, T)` bool or None -> poses `(B, T, pose_dim)`.

        One decoder state runs across the whole input (no resets at encoder windows), after the
        pre-roll (`with_preroll`), decoded by `decoding` (e.g. `gesture.decoding.build_decoding(net)`).
        Dropout acts unless the caller puts the net in eval mode. ValueError for inputs of other shapes.
        """
        self._check_audio(audio, "generate")
        self._check_pose(start_pose, audio.shape[0], "start_pose", "generate")
        poses = decoding(self.with_preroll(self.encode(audio, padding_mask)), start_pose)
        return poses[:, self.preroll_frames :]

    def with_preroll(self, encoding: torch.Tensor) -> torch.Tensor:
        """`encoding (B, T, model_dim)`, T >= 1 -> `(B, preroll_frames + T, model_dim)`: the first
        frame's encoding `preroll_frames` times, then the encoding. Decoded free-running, the first
        `preroll_frames` poses are the pre-roll's, to be dropped."""
        if self.preroll_frames == 0:
            return encoding
        first = encoding[:, :1].expand(-1, self.preroll_frames, -1)
        return torch.cat([first, encoding], dim=1)

    def _check_audio(self, audio: torch.Tensor, method: str) -> None:
        if audio.dim() != 3 or audio.shape[1] == 0 or audio.shape[2] != self.encoder.audio_dim:
            raise ValueError(
                f"{method}: audio must be (B, T >= 1, model.encoder.audio_dim = {self.encoder.audio_dim}), "
                f"got {tuple(audio.shape)}"
            )

    def _check_pose(self, pose: torch.Tensor, batch: int, name: str, method: str) -> None:
        if tuple(pose.shape) != (batch, self.decoder.pose_dim):
            raise ValueError(
                f"{method}: {name} must be ({batch}, model.decoder.pose_dim = {self.decoder.pose_dim}), "
                f"got {tuple(pose.shape)}"
            )

    def _check_batch(
        self,
        audio: torch.Tensor,
        poses: torch.Tensor,
        padding_mask: torch.Tensor,
        teacher_mask: torch.Tensor | None,
        start_pose: torch.Tensor | None,
    ) -> None:
        self._check_audio(audio, "forward")
        batch, frames = audio.shape[:2]
        if tuple(poses.shape) != (batch, frames, self.decoder.pose_dim):
            raise ValueError(
                f"forward: poses must be ({batch}, {frames}, model.decoder.pose_dim = "
                f"{self.decoder.pose_dim}) to match audio, got {tuple(poses.shape)}"
            )
        for name, mask in (("padding_mask", padding_mask), ("teacher_mask", teacher_mask)):
            if mask is not None and (tuple(mask.shape) != (batch, frames) or mask.dtype != torch.bool):
                raise ValueError(
                    f"forward: {name} must be bool ({batch}, {frames}), got {mask.dtype} {tuple(mask.shape)}"
                )
        if teacher_mask is not None and not bool((teacher_mask == teacher_mask[:1]).all()):
            raise ValueError(
                "forward: teacher_mask must be the same for every sequence of the batch "
                "(build it with gesture.training.curriculum.curriculum_teacher_mask and expand it)"
            )
        if start_pose is not None:
            self._check_pose(start_pose, batch, "start_pose", "forward")
