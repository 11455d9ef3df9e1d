"""Any BVH skeleton: `data.pose_joints` takes a joint-set name or `all`, and the skeleton that
generated BVH is written on comes from the data (the checkpoint carries it), so that the real
75-joint ZEGGS skeleton trains, generates BVH on its own skeleton and evaluates."""

from __future__ import annotations

import json

import numpy as np
import pytest

from gesture.config import compose_config
from gesture.errors import InputError
from gesture.evaluate import run as evaluate
from gesture.generate import generate
from gesture.motion import read_bvh
from gesture.motion.joint_selection import pose_joint_names, rotating_joints
from gesture.motion.joint_sets import ZEGGS_FULL_BODY, ZEGGS_UPPER_BODY
from gesture.synthetic.dataset import write_demo_speech
from gesture.synthetic.layouts import layout_writer
from gesture.train import train
from tests.demo_training import TINY_NET
from tests.test_bad_input_matrix import assert_error
from tests.test_bad_input_matrix import run as run_in_process

ZEGGS = "zeggs_unifiedgesture/067_Speech_2_x_1_0.bvh"
TEST_SPEECH_S = 10.0


def test_the_zeggs_joint_sets_are_joints_of_the_real_zeggs_skeleton(shared_data):
    skeleton = read_bvh(shared_data / ZEGGS).skeleton
    assert skeleton.num_joints == 75 and skeleton.channels[0][3:] == ("Zrotation", "Yrotation", "Xrotation")
    for joints in (ZEGGS_FULL_BODY, ZEGGS_UPPER_BODY):
        indices = skeleton.indices(joints)
        assert indices == sorted(indices)  # BVH order
    assert len(ZEGGS_FULL_BODY) == 64 and len(ZEGGS_UPPER_BODY) == 56
    assert all(name.endswith("End") for name in set(skeleton.names) - set(ZEGGS_FULL_BODY))
    assert pose_joint_names("all", lambda: skeleton) == rotating_joints(skeleton) == skeleton.names


def test_pose_joints_settings():
    assert pose_joint_names("zeggs_upper_body") == ZEGGS_UPPER_BODY
    assert pose_joint_names(["Hips", "Head"]) == ("Hips", "Head")
    with pytest.raises(
        InputError, match=r"data.pose_joints=zeggs_arms: no such joint set \(known: .*zeggs_upper_body"
    ):
        pose_joint_names("zeggs_arms")
    assert compose_config("train", ["data.pose_joints=zeggs_upper_body"]).model.decoder.pose_dim == 12 * 56
    assert compose_config("train", ["data.pose_joints=all"]).model.decoder.pose_dim is None


GENEA = layout_writer("genea2022")
"""Where the demo builder's speech goes: the GENEA 2022 layout, tsv transcripts."""


@pytest.mark.real
def test_the_real_zeggs_skeleton_trains_generates_on_itself_and_evaluates(shared_data, tmp_path):
    """The real ZEGGS BVH (30 fps already) with synthetic speech of its length from the demo
    builder, trained on for an epoch with `pose_joints=all` (75 joints, 900 features); the BVH
    generated from the checkpoint has the file's own hierarchy, and evaluates on the ZEGGS joints."""
    real = shared_data / ZEGGS
    natural = read_bvh(real)
    seconds = natural.num_frames * natural.frame_time
    root = tmp_path / "zeggs"
    for index, split in enumerate(("trn", "val")):
        for part in ("wav", "bvh", "tsv"):
            (root / split / part).mkdir(parents=True)
        (root / split / "bvh" / f"{split}_zeggs.bvh").symlink_to(real)
        write_demo_speech(
            root, GENEA.paths(split, f"{split}_zeggs"), seconds, np.random.default_rng(index), GENEA
        )
    for part in ("wav", "tsv"):  # the test split: speech only
        (root / "tst" / part).mkdir(parents=True)
    write_demo_speech(root, GENEA.paths("tst", "tst_zeggs"), TEST_SPEECH_S, np.random.default_rng(2), GENEA)
    runs = tmp_path / "runs"
    cfg = compose_config(
        "train",
        ["+experiment=demo", f"data.root={root}", "data.builder=null", f"data.cache_dir={tmp_path / 'cache'}",
         f"paths.log_dir={runs}", f"paths.output_dir={runs}", "logger=none", "trainer.max_epochs=1",
         "data.pose_joints=all", "data.val_recordings=1", "data.val_free_run_sentences=2", *TINY_NET],
    )  # fmt: skip
    train(cfg)
    (checkpoint,) = runs.glob("checkpoints/epoch_*.ckpt")
    generated = tmp_path / "generated"
    generate(
        compose_config(
            "generate",
            [
                f"checkpoint={checkpoint}",
                f"input={root / 'val' / 'wav'}",
                f"output={generated}",
                f"paths.output_dir={tmp_path / 'generate'}",
                "threads=1",
            ],
        )  # fmt: skip
    )
    motion = read_bvh(generated / "val_zeggs.bvh")
    skeleton, own = motion.skeleton, natural.skeleton
    assert (skeleton.names, skeleton.parents, skeleton.channels) == (own.names, own.parents, own.channels)
    np.testing.assert_array_equal(skeleton.offsets, own.offsets)
    assert len(skeleton.end_sites) == len(own.end_sites)
    assert motion.frame_time == pytest.approx(1 / 30)
    assert abs(motion.num_frames - natural.num_frames) <= 1
    report = tmp_path / "report"
    evaluate(
        compose_config(
            "evaluate",
            [
                f"natural={root / 'val' / 'bvh'}",
                f"generated={generated}",
                f"output={report}",
                "evaluation=zeggs_upper_body",
                "fgd=null",
                f"paths.output_dir={tmp_path / 'evaluate'}",
            ],
        )  # fmt: skip
    )
    metrics = json.loads((report / "metrics.json").read_text())
    assert metrics, "the evaluation wrote no metrics"


def test_an_unknown_joint_set_stops_training_with_one_line(demo_dataset, tmp_path):
    done = run_in_process("gesture.train", *_demo_run(demo_dataset, tmp_path), "data.pose_joints=zeggs_arms")
    assert_error(
        done,
        "data.pose_joints=zeggs_arms",
        r"no such joint set \(known: genea_56, .*zeggs_upper_body; or all",
    )


def _demo_run(demo_dataset, tmp_path) -> list[str]:
    return [
        "+experiment=demo", f"data.root={demo_dataset}", "data.builder=null", f"data.cache_dir={tmp_path / 'c'}",
        f"paths.log_dir={tmp_path / 'runs'}", "logger=none", "trainer.max_epochs=1",
    ]  # fmt: skip
