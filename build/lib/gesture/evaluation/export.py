"""Evaluated positions written as `.npy` files in the organisers' folder layout, with a record of
their convention and of whether they kept their BVH files' last frame (`positions.json`) so that
evaluating them again reads and judges them as they were computed."""

from __future__ import annotations

import io
import json
import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gesture.evaluation.positions import EXPORT_RECORD, PositionSet
from gesture.files import atomic_write_bytes

log = logging.getLogger(__name__)

NATURAL = "natural"
"""The name of the natural-motion set among the evaluated ones."""


@dataclass(frozen=True)
class ExportLayout:
    """Folder names of exported position files (conf/evaluate.yaml `export_layout:`), as the
    organisers' scripts read them: natural motion in `natural`, each condition in
    `condition_prefix` + its name."""

    natural: str
    condition_prefix: str


def export_position_files(sets: dict[str, PositionSet], folder: Path, layout: ExportLayout) -> None:
    """Write every set's positions as `folder/<set folder>/NAME.npy`, `(frames, 3 * joints)` float64 cm,
    and `folder/positions.json` recording their convention, folders and each folder's
    `last_frame_kept` (`PositionSet`), so that evaluating the exported files reads them in the
    convention they were computed in and `beside_paper` knows whether they kept the last frame."""
    names = {}
    for name, position_set in sets.items():
        names[name] = layout.natural if name == NATURAL else layout.condition_prefix + name
        target = folder / names[name]
        for key, positions in position_set.positions.items():
            buffer = io.BytesIO()
            np.save(buffer, positions.reshape(positions.shape[0], -1), allow_pickle=False)
            atomic_write_bytes(target / f"{key}.npy", buffer.getvalue())
        log.info("positions of %s written to %s (%d files)", name, target, len(position_set.positions))
    record = {
        "positions": sets[NATURAL].convention,
        "folders": list(names.values()),
        "last_frame_kept": {names[name]: position_set.last_frame_kept for name, position_set in sets.items()},
    }
    atomic_write_bytes(folder / EXPORT_RECORD, (json.dumps(record, indent=2) + "\n").encode("utf-8"))
