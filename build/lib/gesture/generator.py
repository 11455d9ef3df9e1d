"""The generator: a trained checkpoint that turns speech into full-skeleton motion.

`load_generator(checkpoint) -> Generator`: the net in eval mode, the training statistics, the
skeleton template and the feature settings read from the checkpoint (`gesture.checkpoint`), and the
decoding loop of `gesture.decoding`. It decodes fully autoregressively from the training mean pose,
one decoder state through each whole file after the pre-roll (`HybridSeq2Seq.with_preroll`); each
input is encoded on its own, and a batch is decoded together, padded to the longest and cut back,
so an input's motion depends on its batch only through float rounding.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import torch
from scipy.ndimage import gaussian_filter1d

from gesture.audio import extract_audio_features
from gesture.checkpoint import load_trained_net
from gesture.decoding import DECODER_WEIGHTS, Decoding, build_decoding
from gesture.errors import InputError
from gesture.model.precision import set_float32_precision
from gesture.model.seq2seq import HybridSeq2Seq
from gesture.motion import Motion, from_pose_features


def shorter_than_a_frame(audio_path: Path | str, fps: int) -> InputError:
    """The refusal of speech that holds no whole motion frame."""
    return InputError(f"{audio_path}: audio is shorter than one motion frame (1/{fps} s)")


@dataclass
class Generator:
    """A trained net with everything needed to turn audio files into BVH motion.

    `net` is in eval mode on `audio_mean`'s device; the statistics are `(audio_dim,)` and
    `(pose_dim,)` float32 tensors; `template` is the one-frame skeleton motion that unselected
    joints copy; `audio_settings` are `extract_audio_features`' keyword settings;
    `decoding` runs the autoregressive loop (`gesture.decoding.build_decoding`); `smoothing_sigma`
    > 0 smooths the pose features over time with a Gaussian of that standard deviation in frames
    before they become joint rotations.
    """

    net: HybridSeq2Seq
    audio_mean: torch.Tensor
    audio_std: torch.Tensor
    pose_mean: torch.Tensor
    pose_std: torch.Tensor
    pose_joints: tuple[str, ...]
    template: Motion
    fps: int
    audio_settings: dict
    decoding: Decoding
    smoothing_sigma: float = 0.0

    def audio_features(self, audio_path: Path | str) -> np.ndarray:
        """Raw (unstandardised) speech features of a file: `(frames, audio_dim)` float32, frames =
        `feature_frame_count(samples, rate, fps)`. InputError naming the file when it is unreadable
        or shorter than one frame."""
        features = extract_audio_features(audio_path, fps=self.fps, **self.audio_settings)
        if features.shape[0] == 0:
            raise shorter_than_a_frame(audio_path, self.fps)
        return features

    def generate_features(self, audio_features: Sequence[np.ndarray]) -> list[np.ndarray]:
        """Raw pose features for raw audio features, decoded as one batch: each `(frames_i,
        audio_dim)` -> `(frames_i, pose_dim)` float32 (file units and rotation-matrix entries)."""
        if not audio_features:
            return []
        preroll = self.net.preroll_frames
        with torch.inference_mode():
            encodings = [self.net.with_preroll(self.encode(features)[None])[0] for features in audio_features]
            padded = torch.nn.utils.rnn.pad_sequence(encodings, batch_first=True)
            start = padded.new_zeros(len(encodings), self.net.decoder.pose_dim)
            poses = self.decoding(padded, start) * self.pose_std + self.pose_mean
        return [poses[i, preroll : preroll + len(f)].cpu().numpy() for i, f in enumerate(audio_features)]

    def encode(self, audio_features: np.ndarray) -> torch.Tensor:
        """Raw `(frames, audio_dim)` features -> the encoder's z `(frames, model_dim)`, on their own."""
        audio = torch.from_numpy(audio_features).to(self.audio_mean.device)
        return self.net.encode(((audio - self.audio_mean) / self.audio_std)[None])[0]

    def to_motion(self, pose_features: np.ndarray) -> Motion:
        """`(frames, pose_dim)` raw pose features -> a full-skeleton Motion at `fps` (smoothed first
        when `smoothing_sigma` > 0; rotations projected onto the nearest rotation matrices)."""
        if self.smoothing_sigma > 0:
            pose_features = gaussian_filter1d(pose_features, self.smoothing_sigma, axis=0, mode="nearest")
        motion = from_pose_features(pose_features, self.template, joints=self.pose_joints)
        return replace(motion, frame_time=1.0 / self.fps)

    def generate_motion(self, audio_path: Path | str) -> Motion:
        """Motion for one audio file (any length, rate or channel count)."""
        return self.to_motion(self.generate_features([self.audio_features(audio_path)])[0])


def load_generator(
    checkpoint_path: Path | str,
    device: str | torch.device = "cpu",
    smoothing_sigma: float = 0.0,
    decoder_weights: str = "float32",
    cuda_graph_frames: int = 0,
) -> Generator:
    """Read a checkpoint written by `gesture.train` into a `Generator` on `device` (see
    `Generator` for `smoothing_sigma`, `gesture.decoding` for `decoder_weights` ("float32"
    or "int8", CPU only) and `cuda_graph_frames` (frame steps per CUDA graph; 0 = none; used on
    CUDA devices only)). Sets the process's float32 precision to the checkpoint's policy
    (`gesture.model.precision`, `model.float32_precision`), so inference computes as training did.

    InputError for a checkpoint `gesture.checkpoint.load_trained_net` refuses, for a device that
    is not there or not a device, and for decoding settings this device cannot run.
    """
    _check_device_settings(device, decoder_weights, cuda_graph_frames)
    trained = load_trained_net(Path(checkpoint_path), device)
    set_float32_precision(trained.float32_precision)
    return Generator(
        net=trained.net,
        pose_joints=trained.pose_joints,
        template=trained.template,
        fps=trained.fps,
        audio_settings=trained.audio_settings,
        smoothing_sigma=float(smoothing_sigma),
        decoding=build_decoding(trained.net, decoder_weights, cuda_graph_frames),
        **trained.statistics,
    )


def _check_device_settings(device: str | torch.device, weights: str, cuda_graph_frames: int) -> None:
    """InputError for settings that cannot run: an unknown device name, unknown weights, int8 off
    the CPU, a negative `cuda_graph_frames`, a CUDA device on a machine without one, a CUDA device
    index past the machine's devices."""
    try:
        device = torch.device(device)
    except RuntimeError as error:
        raise InputError(f"device must be cpu, cuda or cuda:N, got {str(device)!r} ({error})") from None
    if weights not in DECODER_WEIGHTS:
        raise InputError(f"decoder_weights must be one of {list(DECODER_WEIGHTS)}, got {weights!r}")
    if weights == "int8" and device.type != "cpu":
        raise InputError(f"decoder_weights=int8 runs on CPU only, not on device {device}; use float32 there")
    if cuda_graph_frames < 0:
        raise InputError(f"cuda_graph_frames must be 0 (off) or more, got {cuda_graph_frames}")
    if device.type == "cuda" and not torch.cuda.is_available():
        raise InputError(
            f"device={device} asked for, but no CUDA device is available (torch {torch.__version__}); "
            "use device=cpu"
        )
    if device.type == "cuda" and device.index is not None and device.index >= torch.cuda.device_count():
        count = torch.cuda.device_count()
        raise InputError(
            f"device={device} asked for, but this machine has {count} CUDA device(s) "
            f"(cuda:0 to cuda:{count - 1}); use one of them"
        )


def generate_motion(checkpoint_path: Path | str, audio_path: Path | str, device: str = "cpu") -> Motion:
    """The full-skeleton motion a checkpoint generates for one audio file (see `load_generator`)."""
    return load_generator(checkpoint_path, device).generate_motion(audio_path)
