"""The checkpoint format (docs/CONTRACTS.md): writing Lightning's dict's "gesture" entry, reading it
back (`weights_only=True`) and checking it, bringing older checkpoints to the current format, and
which checkpoint a resumed fit starts from. Every problem is an InputError naming the file. The
callbacks that add to a checkpoint are `gesture.training.checkpointing` and `.checkpoint_io`.
"""

from __future__ import annotations

import logging
import pickle
import re
import zipfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import hydra
import numpy as np
import torch
from omegaconf import DictConfig

from gesture.config import MOVED_KEYS
from gesture.data.batching import Normalisation
from gesture.data.old_settings import OLD_DATA_SETTINGS
from gesture.errors import InputError
from gesture.model.seq2seq import HybridSeq2Seq
from gesture.motion import Motion, parse_bvh, to_pose_features
from gesture.motion.representation import FEATURES_PER_JOINT

log = logging.getLogger(__name__)

CHECKPOINT_FORMAT_VERSION = 2
READABLE_FORMAT_VERSIONS = (1, 2)
"""Version 1 has statistics buffers in the state dict and no `model.net`: `upgrade_state_dict` and
`updated_run_config` bring it to version 2 on load."""
ENTRY = "gesture"
"""The checkpoint key of everything besides Lightning's own entries."""
STATISTICS = ("pose_mean", "pose_std", "audio_mean", "audio_std")
"""The normalisation statistics a checkpoint holds: `(pose_dim,)` and `(audio_dim,)` float32."""
OLD_TOP_DB = 80.0
"""`data.audio.top_db` of a checkpoint whose config lacks it: written before conf/data stated the
log-mel floor, its features were floored at librosa's default, 80 dB below the loudest frame."""
MOVED_TARGETS = {"gesture.data.demo.ensure_demo_dataset": "gesture.synthetic.dataset.ensure_demo_dataset"}
"""`_target_`s that moved: old name -> the name now (the old one still imports)."""
IMPLIED_SETTINGS = {"model": {"preroll_frames": 0}, "data": OLD_DATA_SETTINGS}
"""What a run config written before these settings did: no pre-roll, `OLD_DATA_SETTINGS`."""
NET_TARGET = {"_target_": "gesture.model.seq2seq.HybridSeq2Seq", "_partial_": True}
"""`model.net` of a run config written before conf/model named the net's class."""
COMPARED_SECTIONS = ("model", "data")
"""The settings a resume compares between the checkpoint's config and the run's."""
INSTANTIATION_KEYS = ("_convert_", "_recursive_")
"""Hydra's keys of how a config is instantiated, not what it builds: a resume does not compare them."""

# Errors torch.load raises for files that are not (whole) checkpoints.
_UNREADABLE_CHECKPOINT = (
    RuntimeError,
    EOFError,
    OSError,
    ValueError,
    pickle.UnpicklingError,
    zipfile.BadZipFile,
)

# ----- write ---------------------------------------------------------------------------------------


def write_payload(
    checkpoint: dict,
    normalisation: Normalisation,
    pose_joints: Sequence[str],
    template_bvh: str,
    config: dict,
) -> None:
    """Put the "gesture" entry into a checkpoint being saved: the `STATISTICS` of `normalisation`
    (float32 CPU tensors), the pose-joint list, the template BVH text and the resolved run config."""
    checkpoint[ENTRY] = {
        "format_version": CHECKPOINT_FORMAT_VERSION,
        **{name: torch.tensor(getattr(normalisation, name)) for name in STATISTICS},
        "pose_joints": list(pose_joints),
        "template_bvh": template_bvh,
        "config": config,
    }


# ----- migrate -------------------------------------------------------------------------------------


def updated_run_config(config: dict) -> dict:
    """A resolved run config (as a checkpoint carries it) in the current form: without the
    `MOVED_KEYS` (dropped: the setting's default at its new key applies), with the moved
    `_target_`s under their new names, with `model.net`, and with the settings it predates at the
    values it implied (`IMPLIED_SETTINGS`)."""
    config = {**config}
    for key in MOVED_KEYS:
        section, _, leaf = key.rpartition(".")
        if isinstance(config.get(section), dict) and leaf in config[section]:
            config[section] = {k: v for k, v in config[section].items() if k != leaf}
    if isinstance(config.get("model"), dict) and "net" not in config["model"]:
        config["model"] = {"net": NET_TARGET, **config["model"]}
    for section, implied in IMPLIED_SETTINGS.items():
        if isinstance(config.get(section), dict):
            config[section] = {**implied, **config[section]}
    return _with_moved_targets(config)


def _with_moved_targets(node: object) -> object:
    """`node` (a config container) with every moved `_target_` under its new name."""
    if isinstance(node, dict):
        return {
            key: MOVED_TARGETS.get(value, value) if key == "_target_" else _with_moved_targets(value)
            for key, value in node.items()
        }
    return node


def upgrade_state_dict(state: dict) -> None:
    """Drop, in place, the `STATISTICS` buffers of a module state dict written when the module held
    them (they are in the "gesture" entry too)."""
    for name in STATISTICS:
        state.pop(name, None)


# ----- read ----------------------------------------------------------------------------------------


def read_checkpoint(path: Path, device: str | torch.device = "cpu") -> dict:
    """The checkpoint dict (tensors only, `weights_only=True`, on `device`), checked for the
    "gesture" entry and its format version."""
    if not path.is_file():
        raise InputError(f"{path}: checkpoint file not found")
    try:
        checkpoint = torch.load(path, map_location=device, weights_only=True)
    except _UNREADABLE_CHECKPOINT as error:
        refused = re.search(r"Unsupported global: GLOBAL (\S+)", str(error))
        if refused:
            raise InputError(
                f"{path}: holds a {refused.group(1)} object, which a weights-only load refuses (a "
                "checkpoint holds tensors and plain containers only)"
            ) from None
        reason = " ".join(str(error).split())[:200]
        raise InputError(
            f"{path}: not a readable checkpoint (truncated or corrupt file?): {reason}"
        ) from None
    if not isinstance(checkpoint, dict) or not isinstance(checkpoint.get(ENTRY), dict):
        raise InputError(
            f"{path}: no 'gesture' entry: not a checkpoint written by `python -m gesture.train` (GestureModule)"
        )
    version = checkpoint[ENTRY].get("format_version")
    if version not in READABLE_FORMAT_VERSIONS:
        raise InputError(
            f"{path}: checkpoint format version {version!r}, but this gesture reads versions "
            f"{', '.join(map(str, READABLE_FORMAT_VERSIONS))} (use the gesture version that trained it)"
        )
    return checkpoint


def entry(mapping: dict, key: str, kind: type, path: Path | str):
    """`mapping[key]`, which must be a `kind`; InputError naming the checkpoint otherwise."""
    value = mapping.get(key)
    if not isinstance(value, kind):
        raise InputError(f"{path}: checkpoint entry {key!r} is missing or not a {kind.__name__}")
    return value


def saved_config(checkpoint: dict) -> dict:
    """The resolved run config a loaded checkpoint was written with ({} when it holds none), updated."""
    return updated_run_config(checkpoint.get(ENTRY, {}).get("config") or {})


def saved_data(checkpoint: dict) -> tuple[Normalisation, str]:
    """The normalisation statistics (float32 arrays) and the template BVH text a checkpoint holds."""
    extra = checkpoint[ENTRY]
    statistics = {name: extra[name].cpu().numpy().astype(np.float32) for name in STATISTICS}
    return Normalisation(**statistics), extra["template_bvh"]


# ----- validate ------------------------------------------------------------------------------------


def check_weights_fit(state: dict, module: torch.nn.Module, path: Path | str, purpose: str | None) -> None:
    """InputError naming `path` when the weights `state` do not fit `module`'s state dict (a shape
    or a key differs). `purpose` ("resume", "test") says what the run configured `module` for; None:
    `module` was built from the checkpoint's own config."""
    problem = _weights_misfit(state, module.state_dict())
    if problem is None:
        return
    net = module.net
    widths = f"pose width {net.decoder.pose_dim}, audio width {net.encoder.audio_dim}"
    if purpose is None:
        raise InputError(
            f"{path}: the weights do not fit the net of the checkpoint's own config ({widths}): {problem}"
        )
    raise InputError(
        f"{path}: cannot {purpose}: the weights do not fit the configured net ({widths}): {problem}; "
        f"{purpose} with the data and model settings it was trained with"
    )


def _weights_misfit(state: dict, expected: dict) -> str | None:
    """How the weights `state` differ from the state dict `expected`: the first weight of another
    shape, or the keys missing and unexpected; None when they fit."""
    for key in sorted(expected.keys() & state.keys()):
        if tuple(state[key].shape) != tuple(expected[key].shape):
            return f"weight {key} has shape {tuple(state[key].shape)}, the net needs {tuple(expected[key].shape)}"
    missing, unexpected = sorted(expected.keys() - state.keys()), sorted(state.keys() - expected.keys())
    if missing or unexpected:
        return f"missing weights {missing[:5]}, unexpected weights {unexpected[:5]}"
    return None


def check_checkpoint_fits(model: torch.nn.Module, ckpt_path: str, purpose: str) -> dict:
    """The checkpoint's content; InputError naming `ckpt_path` when it is not a readable gesture
    checkpoint (missing, truncated, another format) or its weights do not fit the configured
    `model` (a `GestureModule`; e.g. another pose width); `purpose` ("resume", "test") says what
    it was meant for."""
    content = read_checkpoint(Path(ckpt_path))
    state = entry(content, "state_dict", dict, ckpt_path)
    upgrade_state_dict(state)
    check_weights_fit(state, model, ckpt_path, purpose)
    return content


# ----- the trained net -----------------------------------------------------------------------------


def build_module(checkpoint: dict, path: Path) -> torch.nn.Module:
    """The trained module (a `GestureModule`) of a read checkpoint: `config["model"]` builds it
    (the docs/CONTRACTS.md recipe), and its state dict is loaded strictly after a shape check that
    names any mismatch."""
    config = updated_run_config(entry(checkpoint[ENTRY], "config", dict, path))
    try:
        module = hydra.utils.instantiate(entry(config, "model", dict, path))
    except Exception as error:  # instantiate wraps any constructor failure; the config came from the file
        raise InputError(
            f"{path}: cannot build the model from its config: {' '.join(str(error).split())}"
        ) from None
    if not isinstance(getattr(module, "net", None), HybridSeq2Seq):
        raise InputError(
            f"{path}: the config's model builds a {type(module).__name__}, which holds no HybridSeq2Seq net (.net)"
        )
    state = entry(checkpoint, "state_dict", dict, path)
    upgrade_state_dict(state)
    check_weights_fit(state, module, path, None)
    module.load_state_dict(state)
    return module


@dataclass
class TrainedNet:
    """What a checkpoint holds for inference: `net` in eval mode on the device it was read to,
    `float32_precision` its policy (`gesture.model.precision`), `statistics` the `STATISTICS` as
    float32 tensors on that device, the pose-joint list, the one-frame skeleton `template`, the
    motion `fps` and the `extract_audio_features` keyword settings `audio_settings`."""

    net: HybridSeq2Seq
    float32_precision: str
    statistics: dict[str, torch.Tensor]
    pose_joints: tuple[str, ...]
    template: Motion
    fps: int
    audio_settings: dict


def load_trained_net(path: Path, device: str | torch.device = "cpu") -> TrainedNet:
    """Read and check the checkpoint at `path` onto `device`.

    InputError naming the file when it is missing, truncated or not a checkpoint, lacks the
    "gesture" entry, has another format version, or its weights, statistics, joint list and config
    disagree (e.g. another pose width).
    """
    checkpoint = read_checkpoint(path, device)
    extra = checkpoint[ENTRY]
    module = build_module(checkpoint, path)
    net = module.net.to(device).eval()
    statistics = {
        name: entry(extra, name, torch.Tensor, path).to(device, torch.float32) for name in STATISTICS
    }
    pose_joints = tuple(entry(extra, "pose_joints", list, path))
    template = _template(extra, pose_joints, path)
    _check_widths(net, statistics, pose_joints, path)
    data = entry(entry(extra, "config", dict, path), "data", dict, path)
    return TrainedNet(
        net=net,
        float32_precision=module.float32_precision,
        statistics=statistics,
        pose_joints=pose_joints,
        template=template,
        fps=int(entry(data, "fps", int, path)),
        audio_settings={"top_db": OLD_TOP_DB, **entry(data, "audio", dict, path)},
    )


def _template(extra: dict, pose_joints: tuple[str, ...], path: Path) -> Motion:
    """The one-frame skeleton template; it must hold every pose joint with three rotation channels."""
    text = entry(extra, "template_bvh", str, path)
    if not text.strip():
        raise InputError(f"{path}: the checkpoint holds no skeleton template (template_bvh is empty)")
    template = parse_bvh(text, source=f"{path}: template_bvh")
    try:
        to_pose_features(template, joints=pose_joints)
    except (KeyError, InputError) as error:
        raise InputError(f"{path}: pose_joints do not fit the template skeleton: {error}") from None
    return template


def _check_widths(
    net: HybridSeq2Seq, statistics: dict[str, torch.Tensor], pose_joints: Sequence[str], path: Path
) -> None:
    """Statistics, joint list and net must agree on the pose and audio widths."""
    pose_dim, audio_dim = net.decoder.pose_dim, net.encoder.audio_dim
    widths = {
        "pose_mean": (statistics["pose_mean"].numel(), pose_dim),
        "pose_std": (statistics["pose_std"].numel(), pose_dim),
        f"pose_joints x {FEATURES_PER_JOINT}": (FEATURES_PER_JOINT * len(pose_joints), pose_dim),
        "audio_mean": (statistics["audio_mean"].numel(), audio_dim),
        "audio_std": (statistics["audio_std"].numel(), audio_dim),
    }
    for name, (found, expected) in widths.items():
        if found != expected:
            raise InputError(
                f"{path}: pose/audio width mismatch: {name} has width {found}, the net's is {expected}"
            )


# ----- resume --------------------------------------------------------------------------------------


def resolve_ckpt_path(cfg: DictConfig, multirun: bool) -> str | None:
    """The checkpoint `cfg.ckpt_path` names: None, an existing file, or for `last` this run's own
    latest checkpoint: `checkpoints/last.ckpt` in this run's folder when there is one (a sweep job
    of a resumed sweep: job N resumes job N), else for a single run the newest
    `runs/*/checkpoints/last.ckpt` of its experiment, for a sweep job `sweep_job_without_checkpoint`.
    InputError when it names no checkpoint."""
    if cfg.ckpt_path is None:
        return None
    if cfg.ckpt_path != "last":
        path = Path(cfg.ckpt_path)
        if not path.is_file():
            raise InputError(f"ckpt_path={path}: no such checkpoint file")
        return str(path)
    own = Path(cfg.paths.output_dir) / "checkpoints" / "last.ckpt"
    if own.is_file():
        return str(own)
    if multirun:
        return sweep_job_without_checkpoint(Path(cfg.paths.output_dir))
    runs = Path(cfg.paths.log_dir) / cfg.task_name / cfg.experiment_name / "runs"
    candidates = sorted(runs.glob("*/checkpoints/last.ckpt"), key=lambda p: p.stat().st_mtime)
    if not candidates:
        raise InputError(f"ckpt_path=last: no last.ckpt under {runs}")
    return str(candidates[-1])


def sweep_job_without_checkpoint(job_dir: Path) -> None:
    """None (this job starts from scratch, logged) when `ckpt_path=last` names no checkpoint for
    sweep job folder `job_dir` but another job of its sweep (the folder above) has a last.ckpt;
    InputError when none has, so the sweep is not one to resume."""
    sweep = job_dir.parent
    if not any(sweep.glob("*/checkpoints/last.ckpt")):
        raise InputError(
            f"ckpt_path=last in a sweep resumes each job from its own folder of the sweep named by "
            f"hydra.sweep.dir, but no job of {sweep} has a checkpoints/last.ckpt: name the sweep to resume "
            "with hydra.sweep.dir=<its multiruns/<time> folder>"
        )
    log.info(
        "ckpt_path=last: %s has no checkpoints/last.ckpt (the sweep stopped before this job trained an "
        "epoch): this job starts from scratch",
        job_dir,
    )


def changed_settings(saved: object, current: object, prefix: str) -> list[str]:
    """`key=current (checkpoint: saved)` for every leaf where two nested config dicts differ, but
    for the `INSTANTIATION_KEYS`."""
    if isinstance(saved, dict) and isinstance(current, dict):
        return [
            change
            for key in sorted((saved.keys() | current.keys()) - set(INSTANTIATION_KEYS), key=str)
            for change in changed_settings(saved.get(key), current.get(key), f"{prefix}.{key}")
        ]
    return [] if saved == current else [f"{prefix}={current} (checkpoint: {saved})"]


def warn_on_changed_settings(content: dict, run_config: dict, ckpt_path: str) -> None:
    """Log a warning naming the `COMPARED_SECTIONS` settings in which `run_config` differs from the
    config the checkpoint was written with (paths and run folders are expected to differ): the
    optimizer state, learning rate included, comes from the checkpoint."""
    saved = saved_config(content)
    changes = [
        change
        for section in COMPARED_SECTIONS
        for change in changed_settings(saved.get(section), run_config.get(section), section)
        if not change.startswith(("data.root", "data.cache_dir"))
    ]
    if changes:
        log.warning(
            "resuming %s, whose settings differ from this run's: %s; the optimizer state (learning rate "
            "included) comes from the checkpoint",
            ckpt_path,
            "; ".join(changes[:8]) + (f"; ... ({len(changes) - 8} more)" if len(changes) > 8 else ""),
        )
