"""Inference: load a trained checkpoint, turn speech into full-skeleton motion.

`load_generator(checkpoint)` gives a `Generator` (the net in eval mode, the training statistics,
the skeleton template and the feature settings, all read from the checkpoint). It generates fully
autoregressively from the training mean pose over audio of any length: one decoder state runs
through the whole file, so long inputs come out as one continuous motion.

Speed: the per-frame loop is the cost (`gesture.model.decoding`: one-frame steps on a snapshot of
the decoder's weights, built once per Generator); at batch 1 it is bounded by reading every decoder
weight once per frame (about 90 MB at paper size), and batching files shares those reads.
`decoder_weights="int8"` reads about 3x fewer bytes per frame on CPU, with results close to, not
equal to, float32; on CUDA, `cuda_graph_frames` frame steps are replayed as one CUDA graph.

Files: each input file is encoded on its own (its own encoder windows), then a batch of files is
decoded together, padded to the longest and cut back. A file's motion depends on which files share
its batch only through float rounding that differs with the batch size, which int8's quantization
steps can carry further (experiments/compare_decoding.py measures both on every file). A file that cannot be read is skipped: the others are still written, and a
`GenerationFailures` error names the skipped ones at the end.
"""

from __future__ import annotations

import pickle
import zipfile
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import hydra
import numpy as np
import torch
from scipy.ndimage import gaussian_filter1d
from tqdm import tqdm

from gesture.audio import extract_audio_features
from gesture.config import without_moved_keys
from gesture.errors import InputError
from gesture.files import ensure_dir
from gesture.model.decoding import DECODER_WEIGHTS, Decoding, build_decoding
from gesture.model.precision import set_float32_precision
from gesture.model.seq2seq import HybridSeq2Seq
from gesture.motion import Motion, from_pose_features, parse_bvh, to_pose_features, write_bvh
from gesture.training.module import CHECKPOINT_FORMAT_VERSION, GestureModule

# Errors torch.load raises for files that are not (whole) checkpoints.
_UNREADABLE_CHECKPOINT = (
    RuntimeError,
    EOFError,
    OSError,
    ValueError,
    pickle.UnpicklingError,
    zipfile.BadZipFile,
)


class GenerationFailures(InputError):
    """Some input files could not be turned into motion; `written` lists the BVH files that were."""

    def __init__(self, message: str, written: list[Path]) -> None:
        super().__init__(message)
        self.written = written


@dataclass
class Generator:
    """A trained net with everything needed to turn audio files into BVH motion.

    `net` is in eval mode on `audio_mean`'s device; the statistics are `(audio_dim,)` and
    `(pose_dim,)` float32 tensors; `template` is the one-frame skeleton motion that unselected
    joints copy; `audio_settings` are `extract_audio_features`' keyword settings;
    `smoothing_sigma` > 0 smooths the pose features over time with a Gaussian of that standard
    deviation in frames before they become joint rotations; `decoding` runs the autoregressive
    loop (`gesture.model.decoding.build_decoding`; None: `net.decode` in float32).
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
    smoothing_sigma: float = 0.0
    decoding: Decoding | None = None

    def audio_features(self, audio_path: Path | str) -> np.ndarray:
        """Raw (unstandardised) speech features of a file: `(frames, audio_dim)` float32, frames =
        `feature_frame_count(samples, rate, fps)`. ValueError naming the file when it is unreadable
        or shorter than one frame."""
        features = extract_audio_features(audio_path, fps=self.fps, **self.audio_settings)
        if features.shape[0] == 0:
            raise InputError(f"{audio_path}: audio is shorter than one motion frame (1/{self.fps} s)")
        return features

    def generate_features(self, audio_features: Sequence[np.ndarray]) -> list[np.ndarray]:
        """Raw pose features for raw audio features, decoded as one batch: each `(frames_i,
        audio_dim)` -> `(frames_i, pose_dim)` float32 (file units and rotation-matrix entries)."""
        if not audio_features:
            return []
        with torch.inference_mode():
            encodings = [self._encode(features) for features in audio_features]
            padded = torch.nn.utils.rnn.pad_sequence(encodings, batch_first=True)
            start = padded.new_zeros(len(encodings), self.net.decoder.pose_dim)
            decode = self.net.decode if self.decoding is None else self.decoding
            poses = decode(padded, start) * self.pose_std + self.pose_mean
        return [poses[i, : len(f)].cpu().numpy() for i, f in enumerate(audio_features)]

    def _encode(self, audio_features: np.ndarray) -> torch.Tensor:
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

    def generate_files(
        self,
        audio_paths: Sequence[Path | str],
        output_dir: Path | str,
        batch_size: int,
        progress: bool = True,
    ) -> list[Path]:
        """Write `output_dir/<stem>.bvh` for every audio file, `batch_size` files per decoding batch;
        returns the written paths in input order.

        Files are grouped by size (similar durations pad less). A file that cannot be read is
        skipped and the others are written; then `GenerationFailures` names every skipped file.
        """
        if batch_size < 1:
            raise InputError(f"batch_size must be at least 1, got {batch_size}")
        paths = [Path(p) for p in audio_paths]
        targets = bvh_targets(paths, ensure_dir(output_dir))
        failures: list[str] = []
        written: dict[Path, Path] = {}
        ordered = sorted(paths, key=lambda p: p.stat().st_size if p.is_file() else 0)
        with tqdm(total=len(paths), unit="file", desc="generating", disable=not progress) as bar:
            for start in range(0, len(ordered), batch_size):
                batch = ordered[start : start + batch_size]
                readable = []
                for path in batch:
                    try:
                        readable.append((path, self.audio_features(path)))
                    except ValueError as error:
                        failures.append(str(error))
                if readable:
                    poses = self.generate_features([features for _, features in readable])
                    for (path, _), pose_features in zip(readable, poses, strict=True):
                        written[path] = write_motion(self.to_motion(pose_features), targets[path])
                bar.update(len(batch))
        result = [written[p] for p in paths if p in written]
        if failures:
            raise GenerationFailures(
                f"{len(failures)} of {len(paths)} audio files skipped, {len(result)} written to "
                f"{output_dir}: " + "; ".join(failures),
                result,
            )
        return result


def load_generator(
    checkpoint_path: Path | str,
    device: str | torch.device = "cpu",
    smoothing_sigma: float = 0.0,
    decoder_weights: str = "float32",
    cuda_graph_frames: int = 0,
) -> Generator:
    """Read a checkpoint written by `gesture.train` into a `Generator` on `device` (see
    `Generator` for `smoothing_sigma`, `gesture.model.decoding` for `decoder_weights` ("float32"
    or "int8", CPU only) and `cuda_graph_frames` (frame steps per CUDA graph; 0 = none; used on
    CUDA devices only)). Sets the process's float32 precision to the checkpoint's policy
    (`gesture.model.precision`, `model.float32_precision`), so inference computes as training did.

    InputError naming the file when it is missing, truncated or not a checkpoint, lacks the
    "gesture" entry, has another format version, or its weights, statistics, joint list and
    config disagree (e.g. another pose width); InputError for a device that is not there or not a
    device, and for decoding settings this device cannot run.
    """
    _check_device_settings(device, decoder_weights, cuda_graph_frames)
    path = Path(checkpoint_path)
    checkpoint = read_checkpoint(path, device)
    extra = checkpoint["gesture"]
    config = _entry(extra, "config", dict, path)
    module = _build_module(without_moved_keys(config), checkpoint, path)
    set_float32_precision(module.float32_precision)
    net = module.net.to(device).eval()
    stats = {name: _entry(extra, name, torch.Tensor, path).to(device, torch.float32) for name in _STATISTICS}
    pose_joints = tuple(_entry(extra, "pose_joints", list, path))
    template = _template(extra, pose_joints, path)
    _check_widths(net, stats, pose_joints, path)
    data = _entry(config, "data", dict, path)
    return Generator(
        net=net,
        pose_joints=pose_joints,
        template=template,
        fps=int(_entry(data, "fps", int, path)),
        audio_settings=dict(_entry(data, "audio", dict, path)),
        smoothing_sigma=float(smoothing_sigma),
        decoding=build_decoding(net, decoder_weights, cuda_graph_frames),
        **stats,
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


def read_checkpoint(path: Path, device: str | torch.device = "cpu") -> dict:
    """The checkpoint dict (tensors only, `weights_only=True`), checked for the "gesture" entry
    and its format version."""
    if not path.is_file():
        raise InputError(f"{path}: checkpoint file not found")
    try:
        checkpoint = torch.load(path, map_location=device, weights_only=True)
    except _UNREADABLE_CHECKPOINT as error:
        reason = " ".join(str(error).split())[:200]
        raise InputError(
            f"{path}: not a readable checkpoint (truncated or corrupt file?): {reason}"
        ) from None
    if not isinstance(checkpoint, dict) or not isinstance(checkpoint.get("gesture"), dict):
        raise InputError(
            f"{path}: no 'gesture' entry: not a checkpoint written by `python -m gesture.train` (GestureModule)"
        )
    version = checkpoint["gesture"].get("format_version")
    if version != CHECKPOINT_FORMAT_VERSION:
        raise InputError(
            f"{path}: checkpoint format version {version!r}, but this gesture reads version "
            f"{CHECKPOINT_FORMAT_VERSION} (use the gesture version that trained it)"
        )
    return checkpoint


_STATISTICS = ("audio_mean", "audio_std", "pose_mean", "pose_std")


def _entry(mapping: dict, key: str, kind: type, path: Path):
    """`mapping[key]`, which must be a `kind`; InputError naming the checkpoint otherwise."""
    value = mapping.get(key)
    if not isinstance(value, kind):
        raise InputError(f"{path}: checkpoint entry {key!r} is missing or not a {kind.__name__}")
    return value


def _build_module(config: dict, checkpoint: dict, path: Path) -> GestureModule:
    """The trained module: `config["model"]` builds the whole `GestureModule` (the docs/CONTRACTS.md
    recipe), whose state dict is loaded strictly after a shape check that names any mismatch."""
    try:
        module = hydra.utils.instantiate(_entry(config, "model", dict, path))
    except Exception as error:  # instantiate wraps any constructor failure; the config came from the file
        raise InputError(
            f"{path}: cannot build the model from its config: {' '.join(str(error).split())}"
        ) from None
    if not isinstance(module, GestureModule):
        raise InputError(f"{path}: config model builds a {type(module).__name__}, not a GestureModule")
    state = _entry(checkpoint, "state_dict", dict, path)
    expected = module.state_dict()
    net = module.net
    for key in sorted(expected.keys() & state.keys()):
        if tuple(state[key].shape) != tuple(expected[key].shape):
            raise InputError(
                f"{path}: weight {key} has shape {tuple(state[key].shape)}, but the config's net (pose width "
                f"{net.decoder.pose_dim}, audio width {net.encoder.audio_dim}) needs {tuple(expected[key].shape)}: "
                "weights and config disagree"
            )
    missing, unexpected = sorted(expected.keys() - state.keys()), sorted(state.keys() - expected.keys())
    if missing or unexpected:
        raise InputError(
            f"{path}: weights do not fit the config's net: missing {missing[:5]}, unexpected {unexpected[:5]}"
        )
    module.load_state_dict(state)
    return module


def _template(extra: dict, pose_joints: tuple[str, ...], path: Path) -> Motion:
    """The one-frame skeleton template; it must hold every pose joint with three rotation channels."""
    text = _entry(extra, "template_bvh", str, path)
    if not text.strip():
        raise InputError(f"{path}: the checkpoint holds no skeleton template (template_bvh is empty)")
    template = parse_bvh(text, source=f"{path}: template_bvh")
    try:
        to_pose_features(template, joints=pose_joints)
    except (KeyError, ValueError) as error:
        raise InputError(f"{path}: pose_joints do not fit the template skeleton: {error}") from None
    return template


def _check_widths(
    net: HybridSeq2Seq, stats: dict[str, torch.Tensor], pose_joints: Sequence[str], path: Path
) -> None:
    """Statistics, joint list and net must agree on the pose and audio widths."""
    pose_dim, audio_dim = net.decoder.pose_dim, net.encoder.audio_dim
    widths = {
        "pose_mean": (stats["pose_mean"].numel(), pose_dim),
        "pose_std": (stats["pose_std"].numel(), pose_dim),
        "pose_joints x 12": (12 * len(pose_joints), pose_dim),
        "audio_mean": (stats["audio_mean"].numel(), audio_dim),
        "audio_std": (stats["audio_std"].numel(), audio_dim),
    }
    for name, (found, expected) in widths.items():
        if found != expected:
            raise InputError(
                f"{path}: pose/audio width mismatch: {name} has width {found}, the net's is {expected}"
            )


def audio_inputs(path: Path | str, extensions: Iterable[str]) -> list[Path]:
    """The audio files to generate for: `path` itself if it is a file, else the files directly in
    the folder whose extension (case-insensitive, without the dot) is one of `extensions`, sorted."""
    path = Path(path)
    if path.is_file():
        return [path]
    if not path.is_dir():
        raise InputError(f"{path}: no such audio file or folder")
    wanted = {e.lower().lstrip(".") for e in extensions}
    found = sorted(p for p in path.iterdir() if p.is_file() and p.suffix.lower().lstrip(".") in wanted)
    if not found:
        raise InputError(f"{path}: no audio files ({', '.join(sorted(wanted))}) in this folder")
    return found


def bvh_targets(audio_paths: Sequence[Path], output_dir: Path) -> dict[Path, Path]:
    """`output_dir/<stem>.bvh` for each audio file; InputError when two inputs share a stem."""
    targets: dict[Path, Path] = {}
    owners: dict[str, Path] = {}
    for path in audio_paths:
        if path.stem in owners:
            raise InputError(f"{path} and {owners[path.stem]} would both be written to {path.stem}.bvh")
        owners[path.stem] = path
        targets[path] = output_dir / f"{path.stem}.bvh"
    return targets


def write_motion(motion: Motion, target: Path) -> Path:
    """`write_bvh` (atomic) with OS failures reported as InputError naming the file; returns `target`."""
    try:
        write_bvh(motion, target)
    except OSError as error:
        raise InputError(f"{target}: cannot write the BVH file ({error.strerror or error})") from None
    return target
