"""The demo model end to end: real speech -> BVH, a 3-minute input, and the GENEA evaluation table
(slow: uses the session's demo training)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import bvhio
import numpy as np
import pytest
import soundfile as sf

from gesture.audio import feature_frame_count
from gesture.config import compose_config
from gesture.motion import joint_positions, read_bvh
from tests.demo_training import run

pytestmark = [pytest.mark.slow, pytest.mark.real]

REAL_SPEECH = [
    "trinity_demo_audio/audio3_20sec.wav",  # 44.1 kHz stereo
    "diffusestylegesture_tts/tts.wav",  # 24 kHz mono
    "beat_pantomatrix/2_scott_0_103_103_28s.wav",  # MP3 data in a .wav name
]


def generate_command(checkpoint: Path, source: Path, output: Path, *overrides: str) -> list[str]:
    return [sys.executable, "-m", "gesture.generate", f"checkpoint={checkpoint}", f"input={source}",
            f"output={output}", f"paths.log_dir={output.parent / 'logs'}", "progress=false", *overrides]  # fmt: skip


def max_joint_speed(motion) -> float:
    """Largest frame-to-frame joint speed of a motion, cm/s."""
    positions = joint_positions(motion)
    return float(np.linalg.norm(np.diff(positions, axis=0), axis=-1).max() * motion.fps)


def test_real_speech_files_give_full_skeleton_bvh(demo_checkpoint, shared_data, tmp_path):
    inputs = tmp_path / "speech"
    inputs.mkdir()
    for relative in REAL_SPEECH:
        (inputs / Path(relative).name).write_bytes((shared_data / relative).read_bytes())
    done = run(generate_command(demo_checkpoint, inputs, tmp_path / "bvh"))
    assert done.returncode == 0, done.stderr[-3000:]
    for relative in REAL_SPEECH:
        bvh = tmp_path / "bvh" / (Path(relative).stem + ".bvh")
        motion = read_bvh(bvh)
        info = sf.info(shared_data / relative)
        assert motion.num_frames == feature_frame_count(info.frames, info.samplerate, 30)
        assert len(motion.joint_names) == 83 and np.isfinite(motion.values).all()
        assert abs(motion.frame_time - 1 / 30) < 1e-6
        independent = bvhio.readAsHierarchy(str(bvh))
        assert len(independent.layout()) == 83


def test_three_minute_input_is_one_motion_without_jumps(demo_checkpoint, demo_dataset, shared_data, tmp_path):
    samples, rate = sf.read(shared_data / "diffusestylegesture_tts/tts.wav")
    long = np.tile(samples, int(np.ceil(180 * rate / len(samples))))[: 180 * rate]
    sf.write(tmp_path / "long.wav", long, rate)
    done = run(generate_command(demo_checkpoint, tmp_path / "long.wav", tmp_path / "bvh"))
    assert done.returncode == 0, done.stderr[-3000:]
    motion = read_bvh(tmp_path / "bvh" / "long.bvh")
    assert motion.num_frames == 180 * 30
    training_max = max(
        max_joint_speed(read_bvh(p)) for p in sorted((demo_dataset / "trn" / "bvh").glob("*.bvh"))
    )
    generated_max = max_joint_speed(motion)
    print(f"largest joint speed: generated {generated_max:.1f} cm/s, training data {training_max:.1f} cm/s")
    assert generated_max <= training_max


def test_demo_evaluation_table(demo_checkpoint, demo_dataset, tmp_path):
    from gesture.demo import write_mean_pose_baseline
    from gesture.evaluate import run as evaluate

    natural = demo_dataset / "val" / "bvh"
    done = run(generate_command(demo_checkpoint, demo_dataset / "val" / "wav", tmp_path / "generated"))
    assert done.returncode == 0, done.stderr[-3000:]
    baseline = write_mean_pose_baseline(demo_checkpoint, natural, tmp_path / "mean_pose")
    cfg = compose_config(
        "evaluate",
        [
            f"natural={natural}",
            f"generated={{demo_model: {tmp_path / 'generated'}, mean_pose: {baseline}}}",
            f"output={tmp_path / 'report'}",
            "paths.output_dir=unused",
            "fgd.epochs=5",
        ],
    )  # fmt: skip  (5 FGD epochs, not the organisers' 50: this test checks the table, not FGD)
    evaluate(cfg)
    table = (tmp_path / "report" / "metrics.md").read_text()
    assert "demo_model" in table and "mean_pose" in table
    rows = json.loads((tmp_path / "report" / "metrics.json").read_text())["conditions"]
    nat, model, mean = rows["natural"], rows["demo_model"], rows["mean_pose"]
    for metric in ("jerk_mean", "acceleration_mean"):
        assert abs(model[metric] - nat[metric]) < abs(mean[metric] - nat[metric])
    assert model["hellinger"] < mean["hellinger"]
