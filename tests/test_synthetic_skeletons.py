"""The demo builder writes its motion on the 75-joint ZEGGS-named skeleton and at any frame rate
(`motion_skeleton=zeggs motion_fps=120`), so that data like BEAT's and ZEGGS's can be tried without
the real files; the defaults write the demo as before."""

from __future__ import annotations

import json

import numpy as np
import pytest

from gesture.config import compose_config
from gesture.data.features import RecordingFeatures
from gesture.data.layouts.genea2022 import scan_split
from gesture.errors import InputError
from gesture.generate import generate
from gesture.motion import joint_positions, read_bvh
from gesture.motion.joint_sets import ZEGGS_UPPER_BODY
from gesture.synthetic.dataset import ensure_demo_dataset
from gesture.synthetic.zeggs import ZEGGS_HIERARCHY
from gesture.train import train
from tests.demo_training import TINY_NET

SMALL = {"minutes": 0.25, "seed": 3, "recording_minutes": 0.25, "eval_recordings": 1}
AUDIO = {"sample_rate": 24000, "n_mfcc": 20, "n_fft": 2048, "fmax_hz": 8000, "top_db": 80.0}
# Where the ZEGGS joints sit on the demo skeleton (gesture/synthetic/zeggs.py anchors).
SAME_PLACE = {
    "Head": "b_head",
    "RightHand": "b_r_wrist",
    "LeftHandIndex3": "b_l_index3",
    "RightFoot": "b_r_foot",
}


@pytest.fixture(scope="module")
def datasets(tmp_path_factory):
    root = tmp_path_factory.mktemp("skeletons")
    genea = ensure_demo_dataset(root / "genea", **SMALL)
    zeggs = ensure_demo_dataset(root / "zeggs", **SMALL, motion_skeleton="zeggs", motion_fps=120)
    return genea, zeggs


def test_zeggs_motion_at_120_fps_is_the_demo_motion_on_the_zeggs_skeleton(datasets):
    genea, zeggs = datasets
    demo = read_bvh(genea / "trn" / "bvh" / "trn_demo_000.bvh")
    motion = read_bvh(zeggs / "trn" / "bvh" / "trn_demo_000.bvh")
    skeleton = motion.skeleton
    assert skeleton.names == tuple(row[0] for row in ZEGGS_HIERARCHY) and skeleton.num_joints == 75
    assert skeleton.channels[0][3:] == ("Zrotation", "Yrotation", "Xrotation")
    assert all(len(channels) == 3 for channels in skeleton.channels[1:])
    assert motion.frame_time == pytest.approx(1 / 120) and motion.num_frames == 4 * (demo.num_frames - 1) + 1
    here = joint_positions(motion, joints=list(SAME_PLACE))[::4]
    there = joint_positions(demo, joints=list(SAME_PLACE.values()))
    np.testing.assert_allclose(here, there, atol=1e-3)  # cm; the BVH keeps 6 decimals of degrees
    assert json.loads((zeggs / "demo.json").read_text())["motion"] == {"skeleton": "zeggs", "fps": 120}
    assert "motion" not in json.loads((genea / "demo.json").read_text())  # the demo's manifest as before


def test_zeggs_motion_at_120_fps_is_cached_at_30_fps(datasets):
    _, zeggs = datasets
    (recording,) = scan_split(zeggs / "trn").recordings
    entry = RecordingFeatures(30, AUDIO, ZEGGS_UPPER_BODY, 1.0)(recording, "key")
    assert entry.poses.shape == (len(entry.audio), 12 * len(ZEGGS_UPPER_BODY))
    motion = read_bvh(recording.motion)
    assert abs(len(entry.poses) - (motion.num_frames - 1) / 4) <= 1


def test_an_unknown_motion_skeleton_is_refused(tmp_path):
    with pytest.raises(InputError, match="motion_skeleton='beat' is not one of genea, zeggs"):
        ensure_demo_dataset(tmp_path / "x", **SMALL, motion_skeleton="beat")


@pytest.mark.real
def test_zeggs_motion_at_120_fps_trains_and_generates_at_30_fps_on_its_skeleton(datasets, tmp_path):
    """The whole path on data like BEAT's: 120 fps motion on the 75-joint skeleton, `pose_joints=all`;
    the generated BVH is on that skeleton at data.fps (30)."""
    _, zeggs = datasets
    runs = tmp_path / "runs"
    train(
        compose_config(
            "train",
            [
                "+experiment=demo",
                f"data.root={zeggs}",
                "data.builder=null",
                f"data.cache_dir={tmp_path / 'c'}",
                f"paths.log_dir={runs}",
                f"paths.output_dir={runs}",
                "logger=none",
                "trainer.max_epochs=1",
                "data.pose_joints=all",
                "data.val_recordings=1",
                "data.val_free_run_sentences=2",
                *TINY_NET,
            ],
        )  # fmt: skip
    )
    (checkpoint,) = runs.glob("checkpoints/epoch_*.ckpt")
    out = tmp_path / "generated"
    generate(
        compose_config(
            "generate",
            [
                f"checkpoint={checkpoint}",
                f"input={zeggs / 'tst' / 'wav'}",
                f"output={out}",
                f"paths.output_dir={tmp_path / 'g'}",
                "threads=1",
            ],
        )  # fmt: skip
    )
    motion = read_bvh(out / "tst_demo_000.bvh")
    natural = read_bvh(zeggs / "trn" / "bvh" / "trn_demo_000.bvh")
    assert (
        motion.skeleton.names == natural.skeleton.names
        and motion.skeleton.parents == natural.skeleton.parents
    )
    assert motion.frame_time == pytest.approx(1 / 30)
