"""Writing a motion as the user asked: on their skeleton (`target`, retargeted) or its own, as BVH,
glTF binary or both."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from omegaconf import DictConfig

from gesture.character.gltf import GltfSettings, motion_to_glb
from gesture.character.maps import AUTO, choose_joint_map
from gesture.errors import InputError
from gesture.files import atomic_write_bytes
from gesture.motion import Motion, read_bvh, write_bvh
from gesture.motion.retarget import Retargeter, RetargetSettings
from gesture.motion.skeleton import Skeleton

FORMATS = ("bvh", "glb")


def parse_formats(value: str | Sequence[str]) -> tuple[str, ...]:
    """`bvh`, `glb`, `bvh,glb` (or a list of them) -> the formats in that order, each once
    (`[bvh,bvh]` writes one file); InputError otherwise."""
    names = value.split(",") if isinstance(value, str) else list(value)
    formats = tuple(dict.fromkeys(name.strip().lower() for name in names if name.strip()))
    unknown = [name for name in formats if name not in FORMATS]
    if unknown or not formats:
        raise InputError(f"format={value}: choose bvh, glb or [bvh,glb]")
    return formats


def read_motion(path: str | Path) -> Motion:
    """The BVH file `path` as a Motion; InputError naming it when it has no frames to move or export."""
    motion = read_bvh(path)
    if motion.num_frames == 0:
        raise InputError(
            f"{path}: the motion has no frames (Frames: 0); there is nothing to retarget or export"
        )
    return motion


def build_retargeter(target: str | Path, spec: str, settings: DictConfig, source: Skeleton) -> Retargeter:
    """The Retargeter of motion on `source` onto the skeleton of the BVH file `target`, with the joint
    map `spec` (`choose_joint_map`) and `settings` (the fields of RetargetSettings). InputError
    naming `target=` when it cannot be read (missing, a folder)."""
    try:
        target_skeleton = read_bvh(target).skeleton
    except OSError as error:
        raise InputError(
            f"target={target}: cannot read the target skeleton ({error.strerror or error}); pass a BVH file"
        ) from None
    joint_map, label = choose_joint_map(spec, source, target_skeleton, str(target))
    return Retargeter(
        source,
        target_skeleton,
        joint_map,
        RetargetSettings(**settings),
        target_name=str(target),
        map_name=label,
    )


class MotionWriter:
    """`writer(motion, path)`: `motion`, retargeted first when a `retargeter` is given, written as
    `path` with each of `formats`' suffixes (atomically); returns the files written. OS failures are
    InputErrors naming the file."""

    def __init__(
        self, formats: Sequence[str], gltf: GltfSettings, retargeter: Retargeter | None = None
    ) -> None:
        self.formats, self.gltf, self.retargeter = tuple(formats), gltf, retargeter

    def __call__(self, motion: Motion, path: Path) -> list[Path]:
        if self.retargeter is not None:
            motion = self.retargeter.retarget(motion)
        written = []
        for suffix in self.formats:
            target = path.with_suffix(f".{suffix}")
            try:
                if suffix == "bvh":
                    write_bvh(motion, target)
                else:
                    atomic_write_bytes(target, motion_to_glb(motion, self.gltf))
            except OSError as error:
                raise InputError(
                    f"{target}: cannot write the {suffix.upper()} file ({error.strerror or error})"
                ) from None
            written.append(target)
        return written


def output_path(output: str | Path | None, default: Path, formats: Sequence[str]) -> Path:
    """The path a command writes (each format's suffix replacing its own): `output`, or `default`
    when it is None. InputError for an `output` that is a folder, or whose suffix is none of `formats` (`r.txt` would
    silently become r.bvh)."""
    if not output:
        return default
    path = Path(output)
    if path.is_dir():
        raise InputError(f"output={output}: is a folder; name the file ({path / default.name})")
    if path.suffix and path.suffix.lower().lstrip(".") not in formats:
        raise InputError(
            f"output={output}: the suffix {path.suffix} is none of the formats ({', '.join(formats)}); "
            f"name it .{formats[0]} or leave the suffix out"
        )
    return path


def check_map_needs_target(cfg: DictConfig) -> None:
    """InputError when `cfg.map` names a map (not `auto`) but `cfg.target` is null: nothing to map onto."""
    if cfg.target is None and cfg.map != AUTO:
        raise InputError(f"map={cfg.map} needs target=AVATAR.bvh, the skeleton to map onto (none is given)")


def motion_writer(cfg: DictConfig, source: Skeleton) -> MotionWriter:
    """The MotionWriter of a command's `format`, `gltf`, `target`, `map` and `retarget` settings
    for motion on `source`. InputError (`check_map_needs_target`) for a map without a target."""
    check_map_needs_target(cfg)
    retargeter = None if cfg.target is None else build_retargeter(cfg.target, cfg.map, cfg.retarget, source)
    return MotionWriter(parse_formats(cfg.format), GltfSettings(**cfg.gltf), retargeter)
