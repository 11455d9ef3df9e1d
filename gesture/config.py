"""Composing the project's Hydra configs (`conf/`) from code (tests, `gesture.demo`, notebooks),
the resolvers the configs use (registered on import; every entry point imports this module through
`gesture.cli`), and the config keys that moved, refused with the key that replaced them (a run
config in a checkpoint drops them: `gesture.checkpoint.updated_run_config`)."""

from __future__ import annotations

from pathlib import Path

from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra
from omegaconf import DictConfig, ListConfig, OmegaConf

from gesture.errors import InputError

PACKAGE_DIR = Path(__file__).resolve().parent
CHECKOUT_DIR = PACKAGE_DIR.parent


def find_conf_dir(package_dir: Path = PACKAGE_DIR) -> Path:
    """The folder of the project's Hydra configs for the `gesture` package at `package_dir`: its own
    `conf/` in an installed copy (the wheel carries the repository's `conf/` as `gesture/conf`,
    pyproject.toml), else `conf/` beside it (a checkout, installed editable or not)."""
    inside = package_dir / "conf"
    return inside if inside.is_dir() else package_dir.parent / "conf"


CONF_DIR = find_conf_dir()

MOVED_KEYS = {
    "model.free_run_sentences": "data.val_free_run_sentences",
    "model.figure_joint": "callbacks.free_run_figure.joint",
}
"""Config keys that moved: old key -> the key that holds the setting now."""


def plain(value: object) -> object:
    """`value` in plain containers, as a weights-only checkpoint load accepts them: OmegaConf
    containers resolved to dicts and lists, paths to strings, tuples and lists and dicts converted
    item by item; anything else as it is."""
    if isinstance(value, DictConfig | ListConfig):
        value = OmegaConf.to_container(value, resolve=True)
    if isinstance(value, Path):
        return str(value)
    if isinstance(value, dict):
        return {key: plain(item) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return type(value)(plain(item) for item in value)
    return value


def frame_count(seconds: float, fps: float) -> int:
    """`${gesture.frames:SECONDS,FPS}`: the number of frames in `seconds` at `fps`, rounded."""
    return round(float(seconds) * float(fps))


def joint_list(name: str) -> list[str]:
    """`${gesture.joints:NAME}`: the named joint selection of `gesture.motion.joint_sets.JOINT_SETS`."""
    from gesture.motion.joint_sets import JOINT_SETS

    if name not in JOINT_SETS:
        raise InputError(f"${{gesture.joints:{name}}}: no such joint list (known: {', '.join(JOINT_SETS)})")
    return list(JOINT_SETS[name])


def audio_width(n_mfcc: int) -> int:
    """`${gesture.audio_width:N_MFCC}`: the width of the audio features (`gesture.audio.features`)."""
    from gesture.audio.features import audio_width as width

    return width(n_mfcc)


def pose_width(joints: list[str] | str | None) -> int | None:
    """`${gesture.pose_width:JOINTS}`: the width of the pose features of a `data.pose_joints`
    setting (null: GENEA_56; a list; a joint-set name); None for `all`, whose width is the data's
    (`gesture.train` sets it from the data)."""
    from gesture.motion.joint_selection import needs_skeleton, pose_joint_names
    from gesture.motion.representation import pose_width as width

    return None if needs_skeleton(joints) else width(pose_joint_names(joints))


# The resolvers of conf/: `${gesture.checkout:}` is the folder that holds the `gesture` package (the
# repository checkout for a source install, site-packages for an installed copy), whatever folder
# the command is run in.
RESOLVERS = {
    "gesture.checkout": lambda: str(CHECKOUT_DIR),
    "gesture.frames": frame_count,
    "gesture.joints": joint_list,
    "gesture.audio_width": audio_width,
    "gesture.pose_width": pose_width,
}
for _name, _resolver in RESOLVERS.items():
    if not OmegaConf.has_resolver(_name):
        OmegaConf.register_new_resolver(_name, _resolver)


def check_moved_keys(overrides: list[str]) -> None:
    """InputError for the first command-line override (`KEY=VALUE`, `+KEY=VALUE`, `~KEY`) of a key
    that moved, naming the key to set instead."""
    for override in overrides:
        key = override.lstrip("+~").partition("=")[0]
        if key in MOVED_KEYS:
            raise InputError(f"{key} is no longer a setting: set {MOVED_KEYS[key]} instead")


def check_config_moved_keys(cfg: DictConfig) -> None:
    """InputError for the first key that moved but is set in the composed `cfg` (by a config file of
    the user's, e.g. an experiment on `hydra.searchpath`), naming the key to set instead."""
    for key, new_key in MOVED_KEYS.items():
        section, _, leaf = key.rpartition(".")
        node = OmegaConf.select(cfg, section)
        if isinstance(node, DictConfig) and leaf in node:
            raise InputError(f"{key} (set in a config file) is no longer a setting: set {new_key} instead")


def compose_config(name: str, overrides: list[str]) -> DictConfig:
    """Compose `conf/<name>.yaml` with Hydra overrides, without the `hydra` node; inside a Hydra
    app (`gesture.demo` composing its training) from that app's config search path.

    This composition has no Hydra runtime of its own, so `paths.output_dir` (and anything else
    that reads `${hydra:...}`) must be set before it is resolved. InputError for a key that moved.
    """
    check_moved_keys(overrides)
    if GlobalHydra.instance().is_initialized():
        return compose(config_name=name, overrides=overrides)
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose(config_name=name, overrides=overrides)
