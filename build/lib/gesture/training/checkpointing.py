"""Checkpoint callbacks that make a resume continue the run it resumes (conf/callbacks/default.yaml).

- `ResumableModelCheckpoint`: a `ModelCheckpoint` that keeps the best score, best path and top-k
  record of the checkpoint it resumes from although the resumed run writes into a new folder; the
  kept best file stays where it was written, and files outside this run's folder are never deleted.
  It also reads the state of Lightning's own `ModelCheckpoint` (under `ModelCheckpoint{...}`).
- `RngStateCallback` saves the random generators' states (Python, NumPy, torch, CUDA) in every
  checkpoint and restores them on resume, so dropout and the DataLoader's seeds continue the
  uninterrupted run's streams.
"""

from __future__ import annotations

import logging
import random
from typing import Any

import numpy as np
import torch
from lightning.pytorch import Callback
from lightning.pytorch.callbacks import ModelCheckpoint

log = logging.getLogger(__name__)

# The parts of ModelCheckpoint's state that describe the checkpoints kept so far.
_KEPT_STATE = ("best_model_score", "best_model_path", "best_k_models", "kth_best_model_path", "kth_value")


class ResumableModelCheckpoint(ModelCheckpoint):
    """`ModelCheckpoint` whose record of kept checkpoints survives a resume into another folder."""

    @property
    def _legacy_state_key(self) -> str:
        """The key Lightning's `ModelCheckpoint` with these settings saved its state under (Lightning
        falls back to it when a checkpoint has no state under `state_key`)."""
        return ModelCheckpoint.__qualname__ + self.state_key.removeprefix(type(self).__qualname__)

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        for name in _KEPT_STATE:
            if name in state_dict:
                setattr(self, name, state_dict[name])
        self.current_score = state_dict.get("current_score", self.current_score)
        if self.monitor is not None and self.best_model_score is not None:
            log.info(
                "kept checkpoints restored: best %s %.6g (%s)",
                self.monitor,
                float(self.best_model_score),
                self.best_model_path,
            )


def rng_states() -> dict[str, Any]:
    """The current states of Python's, NumPy's and torch's global generators (and every CUDA
    device's), as tensors, ints and tuples only, so a `weights_only` load reads them back."""
    _, keys, position, has_gauss, cached_gaussian = np.random.get_state()
    return {
        "python": random.getstate(),
        "numpy": {
            "keys": torch.from_numpy(keys.astype(np.int64)),
            "position": int(position),
            "has_gauss": int(has_gauss),
            "cached_gaussian": float(cached_gaussian),
        },
        "torch": torch.get_rng_state(),
        "cuda": torch.cuda.get_rng_state_all() if torch.cuda.is_available() else [],
    }


def set_rng_states(states: dict[str, Any]) -> None:
    """Restore what `rng_states` returned; CUDA states only when this machine has as many devices."""
    version, internal, gauss_next = states["python"]
    random.setstate((version, tuple(internal), gauss_next))
    numpy_state = states["numpy"]
    np.random.set_state(
        (
            "MT19937",
            numpy_state["keys"].numpy().astype(np.uint32),
            numpy_state["position"],
            numpy_state["has_gauss"],
            numpy_state["cached_gaussian"],
        )
    )
    torch.set_rng_state(states["torch"].cpu())
    cuda = states.get("cuda") or []
    if cuda and torch.cuda.is_available() and len(cuda) == torch.cuda.device_count():
        torch.cuda.set_rng_state_all([state.cpu() for state in cuda])
    elif cuda:
        log.warning(
            "the checkpoint holds %d CUDA generator state(s); not restored on this machine", len(cuda)
        )


class RngStateCallback(Callback):
    """Puts `rng_states()` into every checkpoint and restores them when a fit resumes from one.

    Lightning restores callbacks before training starts and runs its sanity check with the
    generators isolated, so the resumed run's first training batch draws what the uninterrupted
    run's would have.
    """

    def state_dict(self) -> dict[str, Any]:
        return rng_states()

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        set_rng_states(state_dict)

    def on_load_checkpoint(self, trainer: Any, pl_module: Any, checkpoint: dict[str, Any]) -> None:
        """Warn when the resumed checkpoint holds no generator states (written without this callback)."""
        if self.state_key not in (checkpoint.get("callbacks") or {}):
            log.warning(
                "the resumed checkpoint holds no random generator states: the generators go on from "
                "seed, so this run will not equal an uninterrupted one bit for bit"
            )
