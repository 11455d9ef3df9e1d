"""Each dataset layout end to end: the demo builder writes a small dataset in it (3 recordings of
15 s), `train` runs an epoch of a tiny net on it, then `generate` writes BVH for its speech and
`evaluate` scores that against the natural motion (feature-space FGD off), all in this process.
Each layout's motion is written as its real data's is (`NATIVE`): BEAT at 120 fps and ZEGGS at 60
fps on the 75-joint ZEGGS-named skeleton (trained on `zeggs_full_body`, evaluated on
`zeggs_upper_body`), the GENEA layouts and the folder at 30 fps on the GENEA skeleton. ZEGGS has no
transcripts: its sentences are cut at the audio's pauses."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from gesture.config import compose_config
from gesture.errors import InputError
from gesture.evaluate import run as evaluate
from gesture.generate import generate
from gesture.synthetic.dataset import ensure_demo_dataset
from gesture.train import train
from tests.demo_training import TINY_NET

pytestmark = pytest.mark.real

SMALL = {"minutes": 0.25, "seed": 0, "recording_minutes": 0.25, "eval_recordings": 1}
"""Three recordings of 15 s (one per GENEA split; one pool in the flat layouts)."""
# Per layout: the folder of the speech to generate for, relative to the root, and whether the
# natural motion beside it is its own folder (GENEA) or the same folder (flat layouts).
SPEECH = {"genea2022": "val/wav", "genea2023": "val/main-agent/wav", "beat": "2", "zeggs": ".", "folder": "."}
NATURAL = {
    "genea2022": "val/bvh",
    "genea2023": "val/main-agent/bvh",
    "beat": "2",
    "zeggs": ".",
    "folder": ".",
}
ZEGGS_SKELETON = {"motion_skeleton": "zeggs"}
NATIVE = {"beat": {**ZEGGS_SKELETON, "motion_fps": 120}, "zeggs": {**ZEGGS_SKELETON, "motion_fps": 60}}
"""The builder's motion options that give each layout its real data's skeleton and frame rate
(the others: the demo's, 30 fps on the GENEA skeleton)."""
ZEGGS_TRAIN = ["data.pose_joints=zeggs_full_body"]
ZEGGS_EVALUATION = ["evaluation=zeggs_upper_body"]


def train_config(layout: str, root: Path, out: Path) -> list[str]:
    """One epoch of the tiny demo net on `root` in `layout`, its files under `out` (on the ZEGGS
    joints where the layout's motion is on that skeleton)."""
    return [
        "+experiment=demo", f"data/layout={layout}", f"data.root={root}", "data.builder=null",
        f"data.cache_dir={out / 'cache'}", f"paths.output_dir={out / 'run'}", f"paths.log_dir={out / 'logs'}",
        "data.num_workers=0", "data.batch_size=2", "data.val_free_run_sentences=2", "data.val_recordings=1",
        "logger=none", "trainer.max_epochs=1", "trainer.accelerator=cpu", *TINY_NET,
        *(ZEGGS_TRAIN if layout in NATIVE else []),
    ]  # fmt: skip


@pytest.mark.parametrize("layout", sorted(SPEECH))
def test_a_small_dataset_in_each_layout_trains_generates_and_evaluates(layout, tmp_path, one_thread):
    root = ensure_demo_dataset(tmp_path / layout, layout=layout, **SMALL, **NATIVE.get(layout, {}))
    metrics = train(compose_config("train", train_config(layout, root, tmp_path)))
    assert math.isfinite(metrics["train/loss_epoch"]) and math.isfinite(metrics["val/recording_l1"])
    (checkpoint,) = sorted((tmp_path / "run").rglob("last.ckpt"))
    speech = root / SPEECH[layout]
    written = generate(
        compose_config(
            "generate",
            [
                f"checkpoint={checkpoint}",
                f"input={speech}",
                f"output={tmp_path / 'bvh'}",
                "progress=false",
                f"paths.output_dir={tmp_path / 'generate'}",
            ],
        )  # fmt: skip
    )
    assert sorted(path.stem for path in written) == sorted(path.stem for path in speech.glob("*.wav"))
    natural = tmp_path / "natural"
    natural.mkdir()
    for path in written:
        (natural / path.name).symlink_to(root / NATURAL[layout] / path.name)
    report = tmp_path / "report"
    evaluate(
        compose_config(
            "evaluate",
            [f"natural={natural}", f"generated={tmp_path / 'bvh'}", f"output={report}", "fgd=null"]
            + (ZEGGS_EVALUATION if layout in NATIVE else []),
        )
    )
    conditions = json.loads((report / "metrics.json").read_text())["conditions"]
    assert set(conditions) == {"natural", "bvh"}
    assert math.isfinite(conditions["bvh"]["jerk_mean"]) and conditions["bvh"]["jerk_mean"] > 0


@pytest.mark.parametrize("logger", ["csv", "tensorboard"])
def test_the_default_callbacks_and_a_logger_train_on_the_75_joint_skeleton(
    logger, tmp_path, one_thread, capsys
):
    """The validation figure picks the ZEGGS/BEAT skeleton's wrist (no GENEA joint assumed) and the
    run saves its checkpoint; the `watch: tensorboard` hint only with a TensorBoard logger; a
    figure joint that is not a pose joint fails before training."""
    root = ensure_demo_dataset(tmp_path / "beat", layout="beat", **SMALL, **NATIVE["beat"])
    config = [*train_config("beat", root, tmp_path), f"logger={logger}", "+trainer.limit_train_batches=2"]
    metrics = train(compose_config("train", config))
    assert math.isfinite(metrics["train/loss_epoch"])
    assert sorted((tmp_path / "run").rglob("last.ckpt"))
    assert ("watch: tensorboard" in capsys.readouterr().out) == (logger == "tensorboard")
    with pytest.raises(InputError, match=r"callbacks\.free_run_figure\.joint=b_r_wrist"):
        train(compose_config("train", [*config, "callbacks.free_run_figure.joint=b_r_wrist"]))
