"""The evaluation joint sets (conf/evaluation/) that fit a skeleton, so that an evaluation whose
joints the natural motion lacks says which sets to pick (`check_evaluation_joints`)."""

from __future__ import annotations

from pathlib import Path

from omegaconf import OmegaConf

from gesture.config import CONF_DIR
from gesture.errors import InputError
from gesture.motion import read_bvh


def fitting_sets(joint_names: set[str]) -> list[str]:
    """The names of the conf/evaluation/ joint sets whose joints are all in `joint_names`."""
    names = []
    for path in sorted((CONF_DIR / "evaluation").glob("*.yaml")):
        entry = OmegaConf.to_container(OmegaConf.load(path), resolve=True)
        if set(entry["joints"]) <= joint_names:
            names.append(path.stem)
    return names


def check_evaluation_joints(natural: Path, joints: list[str], evaluation: str) -> None:
    """InputError before any evaluation when the first BVH of the folder `natural` lacks some of
    `joints` (the `evaluation=NAME` set): the message names the sets that fit its skeleton. Nothing
    when `natural` is no folder of BVH files (the evaluation itself reports that)."""
    first = next(iter(sorted(natural.glob("*.bvh"))), None) if natural.is_dir() else None
    if first is None:
        return
    present = set(read_bvh(first).skeleton.names)
    missing = [name for name in joints if name not in present]
    if not missing:
        return
    fits = fitting_sets(present)
    pick = (
        f"joint sets that fit this skeleton: {', '.join(fits)} (pass evaluation=NAME)"
        if fits
        else "no joint set of conf/evaluation/ fits this skeleton: add one (docs/evaluation.md)"
    )
    raise InputError(
        f"{first}: evaluation={evaluation}: {len(missing)} of {len(joints)} evaluation joints are not in "
        f"this skeleton ({', '.join(missing[:5])}, ...; {len(present)} joints); {pick}"
    )
