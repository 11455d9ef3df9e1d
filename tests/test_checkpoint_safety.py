"""Checkpoints load with weights_only=True: a planted malicious pickle is refused, never run."""

from __future__ import annotations

import os

import pytest
import torch

from gesture.generator import load_generator


class RunsCode:
    """Unpickling this calls os.system: what a tampered checkpoint would do."""

    def __init__(self, marker: str):
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def test_malicious_checkpoint_is_refused_without_running_code(tmp_path):
    marker = tmp_path / "code_ran"
    checkpoint = tmp_path / "tampered.ckpt"
    torch.save(
        {"state_dict": {}, "gesture": {"format_version": 1, "payload": RunsCode(str(marker))}}, checkpoint
    )
    with pytest.raises(ValueError, match="tampered.ckpt"):
        load_generator(checkpoint)
    assert not marker.exists(), "unpickling ran the planted code"
