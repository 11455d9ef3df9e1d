"""The GENEA 2022 objective evaluation: folders of generated and natural motion -> a table of metrics.

`evaluate_folders` loads the folders (`positions`), computes the array metrics (`metrics`) and FGD
(`fgd`) for natural motion against itself and for each generated condition; `write_report`
(`report`) writes the JSON, CSV, Markdown table and plots.
"""

from __future__ import annotations

import logging
from dataclasses import asdict
from pathlib import Path

from gesture.errors import InputError
from gesture.evaluation.fgd import FGDModel, FGDSettings, fgd_scores, save_fgd, train_fgd
from gesture.evaluation.metrics import (
    MetricSettings,
    condition_histogram,
    condition_metrics,
    normalise_histogram,
)
from gesture.evaluation.positions import PositionSet, check_same_joints, load_positions_folder
from gesture.evaluation.report import markdown_table, write_report

__all__ = ["evaluate_folders", "markdown_table", "write_report"]

log = logging.getLogger(__name__)

NATURAL = "natural"


def resolve_fgd_model(
    natural: PositionSet,
    fgd_model: FGDModel | None,
    fgd_training: FGDSettings | None,
    fgd_save_path: Path | None,
) -> tuple[FGDModel | None, str]:
    """The FGD model to use and a note on where it came from (given, trained here, or none)."""
    if fgd_model is not None:
        return fgd_model, "given"
    if fgd_training is None:
        log.info("no FGD model and no FGD training settings: FGD skipped")
        return None, "skipped"
    log.info("no FGD model given: training one on %s", natural.folder)
    model = train_fgd(list(natural.positions.values()), fgd_training, what=str(natural.folder))
    if fgd_save_path is None:
        return model, f"trained on {natural.folder}"
    save_fgd(model, fgd_save_path)
    log.info("FGD model saved to %s", fgd_save_path)
    return model, f"trained on {natural.folder}, saved to {fgd_save_path}"


def evaluate_folders(
    natural: Path,
    generated: dict[str, Path],
    *,
    joints: list[str],
    positions: str,
    metrics: MetricSettings,
    fgd_model: FGDModel | None = None,
    fgd_training: FGDSettings | None = None,
    fgd_save_path: Path | None = None,
) -> dict:
    """Metrics of natural motion against itself and of each generated folder against it.

    natural: folder of NAME.bvh or NAME.npy files; generated: condition name -> folder whose files
    pair with natural ones by NAME. joints: evaluation joint list for BVH files (`.npy` files
    carry their own); positions: `fk` or `genea_official`. FGD uses `fgd_model`, else one trained
    on the natural folder with `fgd_training` (saved to `fgd_save_path` when given), else is skipped.
    Returns a JSON-ready dict: `conditions` (name -> metrics, natural first) and the settings.
    """
    if NATURAL in generated:
        raise InputError(f"condition name {NATURAL!r} is reserved for natural motion; rename that condition")
    natural_set = load_positions_folder(Path(natural), joints, positions, metrics.fps)
    sets = {NATURAL: natural_set}
    for name, folder in generated.items():
        sets[name] = load_positions_folder(Path(folder), joints, positions, metrics.fps)
        check_same_joints(natural_set, sets[name])
    model, fgd_note = resolve_fgd_model(natural_set, fgd_model, fgd_training, fgd_save_path)
    if model is not None and model.dims != 3 * natural_set.num_joints:
        raise InputError(
            f"FGD model expects {model.dims} position columns, "
            f"{natural_set.folder} has {3 * natural_set.num_joints}"
        )
    natural_files = list(natural_set.positions.values())
    natural_histogram = normalise_histogram(
        condition_histogram(natural_files, metrics), str(natural_set.folder)
    )
    conditions = {}
    for name, position_set in sets.items():
        log.info("evaluating %s (%s, %d files)", name, position_set.folder, len(position_set.files))
        sources = {key: str(path) for key, path in position_set.files.items()}
        result = condition_metrics(
            position_set.positions, natural_set.positions, natural_histogram, metrics, name, sources
        )
        result["folder"] = str(position_set.folder)
        if model is not None:
            scores = fgd_scores(
                model, list(position_set.positions.values()), natural_files, str(position_set.folder)
            )
            result["fgd"] = {str(length): value for length, value in scores.items()}
        else:
            result["fgd"] = None
        conditions[name] = result
    labelled = natural_set.num_joints == len(joints)
    return {
        "natural": str(natural_set.folder),
        "positions": positions,
        "joints": list(joints) if labelled else [f"joint_{k}" for k in range(natural_set.num_joints)],
        "metrics_settings": asdict(metrics),
        "fgd_chunk_lengths": list(model.settings.chunk_lengths) if model is not None else [],
        "fgd_model": fgd_note,
        "conditions": conditions,
    }
