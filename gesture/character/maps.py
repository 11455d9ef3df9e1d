"""Joint maps for retargeting: the presets of `conf/retarget/map/`, a user's YAML file, or the one
that fits (`auto`).

A map file holds `joints:`, target joint name -> the source joint it follows:

    joints:
      Hips: b_root
      LeftArm: b_l_arm
"""

from __future__ import annotations

import logging
from pathlib import Path

import yaml

from gesture.config import CONF_DIR
from gesture.errors import InputError
from gesture.motion.skeleton import Skeleton

log = logging.getLogger(__name__)

MAPS_DIR = CONF_DIR / "retarget" / "map"
AUTO = "auto"
SAME_NAMES = "same names"
MAP_SUFFIXES = (".yaml", ".yml")


class _DuplicateKey(Exception):
    """A key twice in one mapping of a map file."""


class _UniqueKeyLoader(yaml.SafeLoader):
    """yaml.SafeLoader that refuses a key given twice in one mapping (YAML keeps the last silently)."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict:
        seen = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if isinstance(key, str) and key in seen:
                raise _DuplicateKey(f"{key!r} is given twice (line {key_node.start_mark.line + 1})")
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


def preset_names() -> list[str]:
    """The names of the preset maps, sorted (`conf/retarget/map/NAME.yaml`)."""
    return sorted(path.stem for path in MAPS_DIR.glob("*.yaml"))


def read_joint_map(spec: str) -> tuple[dict[str, str], str]:
    """`(map, its name in messages)` of `spec`: a preset's name or a YAML file's path (ending in
    .yaml or .yml). InputError for an unknown preset, an unreadable file or one that does not hold
    `joints:` of joint names, or one naming a target joint twice."""
    is_file = spec.endswith(MAP_SUFFIXES)
    path = Path(spec) if is_file else MAPS_DIR / f"{spec}.yaml"
    if not is_file and not path.is_file():
        raise InputError(
            f"map={spec}: no such preset (presets: {', '.join(preset_names())}, {AUTO}); or pass map=FILE.yaml"
        )
    try:
        content = yaml.load(path.read_text(encoding="utf-8"), Loader=_UniqueKeyLoader)
    except (OSError, UnicodeDecodeError) as error:
        raise InputError(
            f"{path}: cannot read the joint map ({getattr(error, 'strerror', None) or error})"
        ) from None
    except _DuplicateKey as error:
        raise InputError(f"{path}: {error}; each joint once") from None
    except yaml.YAMLError as error:
        raise InputError(f"{path}: not YAML ({' '.join(str(error).split())})") from None
    joints = content.get("joints") if isinstance(content, dict) else None
    if (
        not isinstance(joints, dict)
        or not joints
        or not all(isinstance(k, str) and isinstance(v, str) for k, v in joints.items())
    ):
        raise InputError(
            f"{path}: a joint map needs `joints:`, target joint name: source joint name, one a line"
        )
    return dict(joints), str(path) if is_file else f"map {spec}"


def choose_joint_map(
    spec: str, source: Skeleton, target: Skeleton, target_name: str
) -> tuple[dict[str, str], str]:
    """The map `spec` names (`read_joint_map`), or for `auto` the one that maps the most target
    joints: the joints both skeletons have by name, or a preset restricted to the joints of it both
    skeletons have (an upper-body rig, fewer fingers); the preset's joints left out are logged.
    InputError when none shares a joint with both."""
    if spec != AUTO:
        return read_joint_map(spec)
    candidates = [({n: n for n in target.names if n in source.names}, SAME_NAMES, 0)]
    for name in preset_names():
        joints, label = read_joint_map(name)
        kept = {t: s for t, s in joints.items() if t in target.names and s in source.names}
        candidates.append((kept, label, len(joints) - len(kept)))
    joints, label, left_out = max(candidates, key=lambda candidate: len(candidate[0]))
    if not joints:
        raise InputError(
            f"{target_name}: no joint map fits this skeleton (no joint name in common with the motion's "
            f"skeleton, root {source.names[0]!r}, nor with a preset: {', '.join(preset_names())}); "
            "pass map=FILE.yaml (docs/character.md)"
        )
    if left_out:
        log.info("%s: %s without %d of its joints, which this skeleton lacks", target_name, label, left_out)
    return joints, label
