"""Resuming after the training data changed: the data is standardised with the checkpoint's
statistics, which the net was trained on (a warning says they differ)."""

from __future__ import annotations

import logging

import numpy as np
import pytest
import torch

from tests.recorded_fit import fit, read_records
from tests.test_datamodule import SENTENCES, _first, copy_dataset, make_datamodule

pytestmark = pytest.mark.slow


def test_a_resume_after_the_data_changed_standardises_with_the_checkpoints_statistics(
    demo_dataset, tmp_path, caplog
):
    root, cache = copy_dataset(demo_dataset, tmp_path / "data"), tmp_path / "cache"
    # Sentence statistics, so that changing a transcript changes them.
    fit(root, tmp_path / "first", cache, SENTENCES, "trainer.max_epochs=1")
    saved = torch.load(
        tmp_path / "first" / "checkpoints" / "last.ckpt", map_location="cpu", weights_only=True
    )

    tsv = _first(root, "trn", "tsv", ".tsv")
    rows = tsv.read_text().splitlines()
    tsv.write_text("\n".join(rows[: len(rows) // 2]) + "\n")
    changed = make_datamodule(root, cache, SENTENCES)
    changed.setup("fit")
    assert not np.allclose(changed.normalisation.pose_mean, saved["gesture"]["pose_mean"].numpy())

    with caplog.at_level(logging.WARNING, logger="gesture.data.statistics"):
        fit(root, tmp_path / "resumed", cache, SENTENCES, "trainer.max_epochs=2",
            f"ckpt_path={tmp_path / 'first' / 'checkpoints' / 'last.ckpt'}")  # fmt: skip
    (mismatches,) = read_records(tmp_path / "resumed" / "batches", "statistics", "mismatch").values()
    assert mismatches == {1: [0.0]}, "the data is standardised with the checkpoint's statistics"
    assert "statistics" in caplog.text and "checkpoint" in caplog.text
    resumed = torch.load(
        tmp_path / "resumed" / "checkpoints" / "last.ckpt", map_location="cpu", weights_only=True
    )
    for name in ("audio_mean", "audio_std", "pose_mean", "pose_std"):
        assert torch.equal(resumed["gesture"][name], saved["gesture"][name]), name
