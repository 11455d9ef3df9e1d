"""The real configs composed for benchmarks and tests: the paper's net, the demo data config and
the demo experiment's dataset builder."""

from __future__ import annotations

from pathlib import Path

import hydra
from omegaconf import DictConfig

from gesture.config import compose_config
from gesture.model.seq2seq import HybridSeq2Seq


def paper_net() -> HybridSeq2Seq:
    """The DSI net at the paper's size (the model of `+experiment=genea22`), random weights."""
    cfg = compose_config("train", ["+experiment=genea22", "paths.output_dir=unused"])
    return hydra.utils.instantiate(cfg.model).net


def demo_data_config(root: Path, cache: Path, *overrides: str) -> DictConfig:
    """The demo experiment's `data` config pointed at an existing dataset `root` and a feature cache
    `cache` (no builder: nothing is generated), with further `data.*` overrides."""
    cfg = compose_config(
        "train",
        ["+experiment=demo", f"data.root={root}", f"data.cache_dir={cache}", "data.builder=null",
         "paths.output_dir=unused", *overrides],
    )  # fmt: skip
    return cfg.data


def build_demo_dataset(root: Path, minutes: float) -> Path:
    """The demo experiment's dataset with `minutes` of training audio at `root` (built unless it is
    there), as its builder (conf/data/demo.yaml) makes it; `data.builder.minutes={minutes}` then finds it."""
    cfg = compose_config(
        "train", ["+experiment=demo", f"data.builder.minutes={minutes}", "paths.output_dir=unused"]
    )
    return hydra.utils.instantiate(cfg.data.builder)(root)
