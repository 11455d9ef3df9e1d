"""What the data section of a run config written before a data setting existed implied
(`gesture.checkpoint.IMPLIED_SETTINGS`), so that resuming such a checkpoint warns of no change.

Before crops: sentences as the training samples. Before layouts: the GENEA 2022 layout and no TextGrid word tier. Before any frame rate: no Frame
Time override. Before sentences from pauses: every recording had a transcript, so the pause
detector's settings changed nothing; they are taken as conf/data/genea22.yaml's (the defaults every
data config extends)."""

from __future__ import annotations

from omegaconf import OmegaConf

from gesture.config import CONF_DIR

OLD_DATA_SETTINGS = {
    "training_samples": "sentences",
    "layout": {"_target_": "gesture.data.layouts.genea2022.Genea2022Layout"},
    "word_tier": None,
    "motion_fps_override": None,
    "pauses": OmegaConf.to_container(OmegaConf.load(CONF_DIR / "data" / "genea22.yaml").pauses),
    # Only the wording of an error: conf's.
    "motion_rates": OmegaConf.to_container(OmegaConf.load(CONF_DIR / "data" / "genea22.yaml").motion_rates),
}
