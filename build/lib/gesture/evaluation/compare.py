"""Generated motion against natural motion: folders of BVH or `.npy` files -> the report's results.

`evaluate_folders` loads the folders (`positions`), computes the array metrics (`metrics`), raw-space
FGD (`frechet`) and feature-space FGD (`fgd`) for natural motion against itself and for each
generated condition, and says which numbers can be set beside the paper's.
"""

from __future__ import annotations

import logging
from dataclasses import asdict
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from gesture.errors import InputError
from gesture.evaluation.export import NATURAL, ExportLayout, export_position_files
from gesture.evaluation.frechet import ChunkSettings, Normalisation, fgd_normalisation, raw_fgd_scores
from gesture.evaluation.metrics import (
    MetricSettings,
    condition_histogram,
    condition_metrics,
    normalise_histogram,
)
from gesture.evaluation.positions import (
    OFFICIAL,
    PositionSet,
    check_same_joints,
    joint_labels,
    load_positions_folder,
)

if (
    TYPE_CHECKING
):  # feature-space FGD (torch) is imported where it is used, so evaluating without it needs no torch
    from gesture.evaluation.fgd import FGDModel, FGDSettings

log = logging.getLogger(__name__)


def beside_paper(
    convention: str,
    paper_joints: bool,
    hellinger_mode: str,
    raw_normalisation: Normalisation | None,
    last_frame_kept: bool,
) -> dict[str, str]:
    """Which numbers of the report can be set beside the paper's (GENEA 2022 full-body tier), each
    metric -> `yes`, `method only` or `no (why)`. Jerk, acceleration and global CCA need positions
    in the organisers' convention on the full-body joints, computed from BVH files without each
    file's last frame as the organisers' pipeline computes them (`last_frame_kept`: some evaluated
    folder kept it, `kept_bvh_last_frame`); Hellinger also their grouping
    (`metrics.hellinger_mode=genea_official`); raw-space FGD also their published statistics.
    Feature-space FGD is comparable in method only: their autoencoder checkpoints were never published."""
    missing = []
    if convention != OFFICIAL:
        missing.append(f"positions={convention}, not {OFFICIAL}")
    if not paper_joints:
        missing.append("not the full-body joints")
    if last_frame_kept:
        missing.append("positions keep their BVH files' last frame, as with official_drop_last_frame=false")
    base = "yes" if not missing else f"no ({'; '.join(missing)})"
    hellinger = base
    if hellinger_mode != OFFICIAL:
        hellinger = f"no ({'; '.join([*missing, f'metrics.hellinger_mode={hellinger_mode}'])})"
    raw = "no (raw FGD skipped)"
    if raw_normalisation is not None:
        own = [] if raw_normalisation.tier is not None else [f"normalised by {raw_normalisation.source}"]
        raw = "yes" if not missing + own else f"no ({'; '.join(missing + own)})"
    return {
        "jerk": base,
        "acceleration": base,
        "global_cca": base,
        "hellinger": hellinger,
        "raw_fgd": raw,
        "fgd": "method only (the organisers' autoencoder checkpoints were never published)",
    }


def kept_bvh_last_frame(sets: dict[str, PositionSet]) -> bool:
    """Whether some folder of `sets` holds positions in the organisers' convention that kept each BVH
    file's last frame, which the organisers' PyMO pipeline drops: BVH files read with
    `drop_last_frame` off, or `.npy` files exported from such (`PositionSet.last_frame_kept`).
    `fk` positions are not the organisers' anyway, and folders that cannot tell (an export record
    written before it recorded this) do not count: the verdict says no only when it knows."""
    return any(
        position_set.convention == OFFICIAL and position_set.last_frame_kept is True
        for position_set in sets.values()
    )


def resolve_fgd_model(
    natural: PositionSet,
    joints: list[str],
    normalisation: Normalisation,
    fgd_model: FGDModel | None,
    fgd_training: FGDSettings | None,
    fgd_save_path: Path | None,
) -> tuple[FGDModel | None, str]:
    """The FGD model to use and a note on where it came from (given, trained here, or none).

    A given model must have been trained on natural's position convention and `joints`.
    """
    if fgd_model is None and fgd_training is None:
        log.info("no FGD model and no FGD training settings: FGD skipped")
        return None, "skipped"
    from gesture.evaluation.fgd import check_model_matches, save_fgd, train_fgd

    if fgd_model is not None:
        check_model_matches(fgd_model, natural.convention, joints, str(natural.folder))
        return fgd_model, "given"
    log.info("no FGD model given: training one on %s", natural.folder)
    model = train_fgd(natural, fgd_training, normalisation, joints)
    if fgd_save_path is None:
        return model, f"trained on {natural.folder}"
    save_fgd(model, fgd_save_path)
    log.info("FGD model saved to %s", fgd_save_path)
    return model, f"trained on {natural.folder}, saved to {fgd_save_path}"


def load_sets(natural: Path, generated: dict[str, Path], load) -> dict[str, PositionSet]:
    """Natural motion (first, under `NATURAL`) and each generated condition, loaded with
    `load(folder) -> PositionSet`; InputError for a condition named `NATURAL`, or one whose joints or
    position convention differ from natural motion's."""
    if NATURAL in generated:
        raise InputError(f"condition name {NATURAL!r} is reserved for natural motion; rename that condition")
    natural_set = load(natural)
    sets = {NATURAL: natural_set}
    for name, folder in generated.items():
        sets[name] = load(folder)
        check_same_joints(natural_set, sets[name])
        if sets[name].convention != natural_set.convention:
            raise InputError(
                f"{folder}: positions in {sets[name].convention}, but natural motion "
                f"{natural_set.folder} is in {natural_set.convention}; evaluate one convention"
            )
    return sets


def score_condition(
    position_set: PositionSet,
    natural_set: PositionSet,
    natural_histogram: np.ndarray,
    metrics: MetricSettings,
    name: str,
    model: FGDModel | None,
    raw_fgd: ChunkSettings | None,
    normalisation: Normalisation | None,
) -> dict:
    """One condition's results: the array metrics against natural motion, its folder, and FGD
    (feature-space with `model`, raw-space with `raw_fgd`; None where skipped) per chunk length."""
    log.info("evaluating %s (%s, %d files)", name, position_set.folder, len(position_set.files))
    files = list(position_set.positions.values())
    natural_files = list(natural_set.positions.values())
    sources = {key: str(path) for key, path in position_set.files.items()}
    result = condition_metrics(
        position_set.positions, natural_set.positions, natural_histogram, metrics, name, sources
    )
    result["folder"] = str(position_set.folder)
    result["fgd"] = None
    if model is not None:
        from gesture.evaluation.fgd import fgd_scores

        scores = fgd_scores(model, files, natural_files, str(position_set.folder))
        result["fgd"] = {str(length): value for length, value in scores.items()}
    result["raw_fgd"] = None
    if raw_fgd is not None:
        scores = raw_fgd_scores(files, natural_files, raw_fgd, normalisation, str(position_set.folder))
        result["raw_fgd"] = {str(length): value for length, value in scores.items()}
    return result


def normalisation_warning(convention: str, normalisation: Normalisation | None) -> str | None:
    """The report's warning when positions are in the organisers' convention but FGD chunks are
    normalised by other statistics than their published ones; None otherwise."""
    if convention == OFFICIAL and normalisation is not None and normalisation.tier is None:
        return (
            f"positions are in the organisers' convention, but FGD is normalised by {normalisation.source}, "
            f"not their published statistics: its values cannot be set beside published FGD"
        )
    return None


def evaluate_folders(
    natural: Path,
    generated: dict[str, Path],
    *,
    joints: list[str],
    positions: str,
    metrics: MetricSettings,
    npy_positions: str = OFFICIAL,
    paper_joints: bool = False,
    drop_last_frame: bool = True,
    raw_fgd: ChunkSettings | None = None,
    fgd_statistics: Path | None = None,
    fgd_model: FGDModel | None = None,
    fgd_training: FGDSettings | None = None,
    fgd_save_path: Path | None = None,
    export_positions: Path | None = None,
    export_layout: ExportLayout | None = None,
) -> dict:
    """Metrics of natural motion against itself and of each generated folder against it.

    natural: folder of NAME.bvh or NAME.npy files. generated: condition name -> folder whose files
    pair with natural ones by NAME. joints: evaluation joints of BVH files (`.npy` files carry
    their own). positions: `fk` or `genea_official`; drop_last_frame: the latter drops each BVH
    file's last frame. npy_positions: the convention of `.npy` files without an export record.
    paper_joints: `joints` are the paper's full-body tier (for `beside_paper`).
    raw_fgd: raw-space FGD chunking, None skips it. fgd_statistics: the organisers' statistics
    file, which normalises both FGDs for positions in their convention with these joints (else
    natural motion's own, logged). fgd_model: feature-space FGD model (must match convention and
    joints); else one is trained with `fgd_training` (saved to `fgd_save_path` if given); neither:
    skipped. export_positions, export_layout: where and how every set's positions are written.

    Returns a JSON-ready dict: `conditions` (name -> metrics, natural first), the settings
    (`official_drop_last_frame`: `drop_last_frame`) and `beside_paper`. InputError for unpaired
    files, a model that does not match, or a missing `fgd_statistics` in the organisers' convention.
    """
    sets = load_sets(
        natural,
        generated,
        lambda folder: load_positions_folder(
            Path(folder), joints, positions, metrics.fps, drop_last_frame, npy_positions
        ),
    )
    natural_set = sets[NATURAL]
    if export_positions is not None:
        if export_layout is None:
            raise InputError("export_positions needs an export_layout")
        export_position_files(sets, Path(export_positions), export_layout)
    labels = joint_labels(natural_set, joints)
    natural_files = list(natural_set.positions.values())
    normalisation = None
    if raw_fgd is not None or (fgd_model is None and fgd_training is not None):
        std_floor = (raw_fgd or fgd_training).std_floor
        normalisation = fgd_normalisation(
            fgd_statistics, labels, natural_files, std_floor, natural_set.convention
        )
    model, fgd_note = resolve_fgd_model(
        natural_set, labels, normalisation, fgd_model, fgd_training, fgd_save_path
    )
    if model is not None and model.dims != 3 * natural_set.num_joints:
        raise InputError(
            f"FGD model expects {model.dims} position columns, "
            f"{natural_set.folder} has {3 * natural_set.num_joints}"
        )
    natural_histogram = normalise_histogram(
        condition_histogram(natural_files, metrics), str(natural_set.folder)
    )
    conditions = {
        name: score_condition(
            position_set, natural_set, natural_histogram, metrics, name, model, raw_fgd, normalisation
        )
        for name, position_set in sets.items()
    }
    raw_normalisation = normalisation if raw_fgd is not None else None
    return {
        "normalisation_warning": normalisation_warning(natural_set.convention, normalisation),
        "natural": str(natural_set.folder),
        "positions": natural_set.convention,
        "official_drop_last_frame": drop_last_frame,
        "beside_paper": beside_paper(
            natural_set.convention,
            paper_joints and labels == list(joints),
            metrics.hellinger_mode,
            raw_normalisation,
            kept_bvh_last_frame(sets),
        ),
        "joints": labels,
        "metrics_settings": asdict(metrics),
        "fgd_chunk_lengths": list(model.settings.chunk_lengths) if model is not None else [],
        "fgd_model": fgd_note,
        "fgd_normalisation": model.normalisation.source if model is not None else None,
        "raw_fgd_chunk_lengths": list(raw_fgd.chunk_lengths) if raw_fgd is not None else [],
        "raw_fgd_normalisation": normalisation.source if raw_fgd is not None else None,
        "conditions": conditions,
    }
