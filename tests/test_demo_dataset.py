"""The embedded demo dataset: exact GENEA layout, readable by the project's own readers, deterministic,
generated once, and with motion that follows the audio."""

from __future__ import annotations

import json
from itertools import pairwise
from pathlib import Path

import numpy as np
import pytest
import soundfile
from scipy.ndimage import gaussian_filter1d

from gesture.audio.features import extract_audio_features
from gesture.config import compose_config
from gesture.data.demo import main as earlier_main
from gesture.data.layouts.genea2022 import scan_split
from gesture.data.segmentation import segment_sentences
from gesture.data.transcripts import read_transcript
from gesture.errors import InputError
from gesture.motion import Motion, joint_positions, read_bvh, to_pose_features
from gesture.synthetic import dataset
from gesture.synthetic.__main__ import main
from gesture.synthetic.dataset import DEMO_VERSION, MANIFEST, ensure_demo_dataset
from gesture.synthetic.skeleton import DEMO_CHANNELS, demo_skeleton

# About one minute of training audio (two 30 s recordings); val and tst hold two 30 s recordings each.
SETTINGS = {"minutes": 1.0, "seed": 0, "recording_minutes": 0.5, "eval_recordings": 2}
# The smallest dataset: one 15 s recording per split.
TINY = {"minutes": 0.25, "recording_minutes": 0.25, "eval_recordings": 1}
SPLITS = ("trn", "val", "tst")
PARTS = ("wav", "bvh", "tsv")


@pytest.fixture(scope="module")
def demo_root(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return ensure_demo_dataset(tmp_path_factory.mktemp("demo") / "demo", **SETTINGS)


def _recordings(root: Path) -> list[tuple[Path, str]]:
    """(split folder, name) of every recording, from the folder itself."""
    return [
        (root / split, wav.stem) for split in SPLITS for wav in sorted((root / split / "wav").glob("*.wav"))
    ]


def _files(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def _rms_envelope(audio: np.ndarray, sample_rate: int, frames: int) -> np.ndarray:
    """`(frames,)` RMS over +-1/30 s around each frame centre k/30 s."""
    hop = sample_rate // 30
    return np.array(
        [np.sqrt(np.mean(audio[max(0, k * hop - hop) : k * hop + hop] ** 2)) for k in range(frames)]
    )


def test_skeleton_has_the_genea_hierarchy(shared_data: Path) -> None:
    genea = json.loads((shared_data / "genea2022_skeleton" / "genea2022_skeleton.json").read_text())[
        "skeleton"
    ]
    joints = [name for name, node in genea.items() if node["channels"]]
    skeleton = demo_skeleton()
    assert skeleton.names == tuple(joints)
    assert [skeleton.names[p] if p >= 0 else None for p in skeleton.parents] == [
        genea[j]["parent"] for j in joints
    ]
    for joint in joints:
        real_joint_children = [c for c in genea[joint]["children"] if genea[c]["channels"]]
        ours = [skeleton.names[k] for k, p in enumerate(skeleton.parents) if p == skeleton.index(joint)]
        assert ours == real_joint_children
    end_site_parents = [node["parent"] for node in genea.values() if not node["channels"]]
    assert [skeleton.names[site.parent] for site in skeleton.end_sites] == end_site_parents
    assert set(skeleton.channels) == {DEMO_CHANNELS}


def test_skeleton_is_a_175_cm_person_in_a_t_pose() -> None:
    skeleton = demo_skeleton()
    rest = np.zeros((1, skeleton.num_channels))
    for joint in range(skeleton.num_joints):
        columns, axes = skeleton.position_columns(joint)
        rest[0, columns] = skeleton.offsets[joint][axes]
    positions = joint_positions(Motion(skeleton, 1 / 30, rest))[0]
    tips = {skeleton.names[s.parent]: positions[s.parent] + s.offset for s in skeleton.end_sites}
    assert tips["b_head_null"][1] == pytest.approx(175.0, abs=1.0)
    assert tips["b_l_foot"][1] == pytest.approx(0.0, abs=1.0) and tips["b_l_foot"][2] > 10.0  # toes forward
    left, right = positions[skeleton.index("b_l_wrist")], positions[skeleton.index("b_r_wrist")]
    assert left[0] > 60.0 and right[0] < -60.0  # arms along X, the person's left on +X
    assert abs(left[1] - positions[skeleton.index("b_l_arm")][1]) < 1.0


def test_layout_is_exact(demo_root: Path) -> None:
    assert sorted(p.name for p in demo_root.iterdir()) == sorted([MANIFEST, *SPLITS])
    counts = {"trn": 2, "val": 2, "tst": 2}
    for split in SPLITS:
        assert sorted(p.name for p in (demo_root / split).iterdir()) == sorted(PARTS)
        names = [f"{split}_demo_{i:03d}" for i in range(counts[split])]
        for part in PARTS:
            assert sorted(p.name for p in (demo_root / split / part).iterdir()) == [
                f"{n}.{part}" for n in names
            ]
        scan = scan_split(demo_root / split)
        assert [r.name for r in scan.recordings] == names and not scan.incomplete
    manifest = json.loads((demo_root / MANIFEST).read_text())
    assert manifest["version"] == DEMO_VERSION and manifest["settings"] == SETTINGS


def test_bvh_and_wav_agree(demo_root: Path) -> None:
    for split_dir, name in _recordings(demo_root):
        info = soundfile.info(split_dir / "wav" / f"{name}.wav")
        assert (info.samplerate, info.channels, info.subtype) == (44100, 1, "PCM_16")
        motion = read_bvh(split_dir / "bvh" / f"{name}.bvh")
        skeleton = motion.skeleton
        assert skeleton.num_joints == 83 and len(skeleton.end_sites) == 27
        assert skeleton.names[0] == "body_world" and set(skeleton.channels) == {DEMO_CHANNELS}
        assert all(skeleton.rotation_columns(j)[1] == "ZXY" for j in range(83))
        assert motion.frame_time == pytest.approx(1 / 30, abs=1e-6)
        assert "Frame Time: 0.0333333\n" in (split_dir / "bvh" / f"{name}.bvh").read_text()
        assert motion.num_frames == info.frames * 30 // 44100
        for joint in range(1, 83):
            columns, axes = skeleton.position_columns(joint)
            np.testing.assert_allclose(
                motion.values[:, columns],
                np.broadcast_to(skeleton.offsets[joint][axes], (motion.num_frames, 3)),
            )


def test_transcripts_segment_into_sentences_at_the_pauses(demo_root: Path) -> None:
    for split_dir, name in _recordings(demo_root):
        words = read_transcript(split_dir / "tsv" / f"{name}.tsv")
        audio, rate = soundfile.read(split_dir / "wav" / f"{name}.wav")
        assert words[-1].end < len(audio) / rate
        sentences = segment_sentences(words, max_gap_s=0.5, max_duration_s=30.0, long_sentences="drop")
        assert len(sentences) >= 3 and sum(len(s.words) for s in sentences) == len(words)
        for sentence in sentences:
            assert all(b.start - a.end < 0.3 for a, b in pairwise(sentence.words))
        speech_level = np.sqrt(
            np.mean(audio[round(sentences[0].start * rate) : round(sentences[0].end * rate)] ** 2)
        )
        for before, after in pairwise(sentences):
            assert after.start - before.end > 0.5
            middle = round(0.5 * (before.end + after.start) * rate)
            pause_level = np.sqrt(np.mean(audio[middle - 2000 : middle + 2000] ** 2))
            assert pause_level < speech_level * 10 ** (-30 / 20)  # at least 30 dB quieter than speech


def test_same_seed_gives_the_same_bytes_and_another_seed_replaces_them(tmp_path: Path) -> None:
    first = _files(ensure_demo_dataset(tmp_path / "a", seed=3, **TINY))
    assert _files(ensure_demo_dataset(tmp_path / "b", seed=3, **TINY)) == first
    other = _files(ensure_demo_dataset(tmp_path / "a", seed=4, **TINY))  # settings changed: regenerated
    assert other.keys() == first.keys()
    assert all(other[key] != first[key] for key in first if not key.endswith(MANIFEST))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a", "b"]  # no temporary folder left


def test_motion_follows_the_audio(demo_root: Path) -> None:
    for split_dir, name in _recordings(demo_root):
        motion = read_bvh(split_dir / "bvh" / f"{name}.bvh")
        audio, rate = soundfile.read(split_dir / "wav" / f"{name}.wav")
        envelope = gaussian_filter1d(_rms_envelope(audio, rate, motion.num_frames), 5.0)
        positions = joint_positions(motion)
        index = motion.skeleton.index
        for wrist in ("b_r_wrist", "b_l_wrist"):
            height = positions[:, index(wrist), 1]
            # Measured 0.91-0.97; a motion unrelated to the audio gives |r| near 0.
            assert np.corrcoef(envelope, height)[0, 1] > 0.7, (name, wrist)
            assert np.ptp(height) > 10.0
        right, left = positions[:, index("b_r_wrist")], positions[:, index("b_l_wrist")]
        assert (
            np.abs((right - right.mean(0)) * [-1, 1, 1] - (left - left.mean(0))).max() > 5.0
        )  # not mirror images
        fingertip = positions[:, index("b_r_index3")] - positions[:, index("b_r_wrist")]
        assert np.linalg.norm(fingertip.std(axis=0)) > 1.0
        assert np.linalg.norm(positions[:, index("b_head_null")].std(axis=0)) > 0.5
        speeds = np.linalg.norm(np.diff(positions, axis=0), axis=2) * 30.0
        assert speeds.max() < 400.0  # cm/s; measured about 200, fast real gestures reach ~300


def test_motion_is_learnable_from_the_audio_features(demo_root: Path) -> None:
    """A ridge regression from MFCC+delta (with +-6 frames of context) to standardised pose features
    beats the mean pose by far on val; the same regression fitted on shuffled audio does not."""

    def load(split: str) -> tuple[np.ndarray, np.ndarray]:
        inputs, targets = [], []
        for split_dir, name in _recordings(demo_root):
            if split_dir.name == split:
                features = extract_audio_features(
                    split_dir / "wav" / f"{name}.wav",
                    fps=30,
                    sample_rate=24000,
                    n_mfcc=20,
                    n_fft=2048,
                    top_db=80.0,
                )
                inputs.append(np.concatenate([np.roll(features, s, axis=0) for s in range(-6, 7, 2)], axis=1))
                targets.append(to_pose_features(read_bvh(split_dir / "bvh" / f"{name}.bvh")))
        return np.concatenate(inputs), np.concatenate(targets)

    train_x, train_y = load("trn")
    val_x, val_y = load("val")
    x_mean, x_std = train_x.mean(0), train_x.std(0) + 1e-6
    y_mean, y_std = train_y.mean(0), np.maximum(train_y.std(0), 1e-2)

    def design(x: np.ndarray) -> np.ndarray:
        return np.c_[(x - x_mean) / x_std, np.ones(len(x))]

    def fit(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        a = design(x)
        return np.linalg.solve(a.T @ a + 10.0 * np.eye(a.shape[1]), a.T @ ((y - y_mean) / y_std))

    target = (val_y - y_mean) / y_std
    mean_pose_l1 = np.abs(target).mean()
    learned_l1 = np.abs(design(val_x) @ fit(train_x, train_y) - target).mean()
    shuffled = np.random.default_rng(0).permutation(len(train_x))
    shuffled_l1 = np.abs(design(val_x) @ fit(train_x[shuffled], train_y) - target).mean()
    assert learned_l1 < 0.5 * mean_pose_l1  # measured about 0.3
    assert learned_l1 < 0.5 * shuffled_l1


def test_a_second_ensure_writes_nothing(demo_root: Path) -> None:
    def state() -> dict[str, int]:
        return {str(p): p.stat().st_mtime_ns for p in [demo_root.parent, *demo_root.parent.rglob("*")]}

    before = state()
    assert ensure_demo_dataset(demo_root, **SETTINGS) == demo_root
    assert state() == before


def test_an_interrupted_generation_leaves_nothing(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    written: list[str] = []

    def fail_after_one(split_dir: Path, name: str, *args: object) -> None:
        if written:
            raise KeyboardInterrupt
        written.append(name)

    monkeypatch.setattr(dataset, "write_demo_recording", fail_after_one)
    with pytest.raises(KeyboardInterrupt):
        ensure_demo_dataset(tmp_path / "demo", seed=0, **TINY)
    assert list(tmp_path.iterdir()) == []


def test_an_existing_foreign_folder_is_never_overwritten(tmp_path: Path) -> None:
    root = tmp_path / "mine"
    root.mkdir()
    (root / "notes.txt").write_text("keep me")
    with pytest.raises(ValueError, match="not a demo dataset"):
        ensure_demo_dataset(root, seed=0, **TINY)
    assert (root / "notes.txt").read_text() == "keep me"


@pytest.mark.parametrize(
    ("settings", "problem"),
    [
        ({"minutes": 0.1}, "at least 15"),
        ({"seed": -1}, "seed"),
        ({"eval_recordings": 0}, "eval_recordings"),
    ],
)
def test_bad_settings_are_rejected(tmp_path: Path, settings: dict, problem: str) -> None:
    with pytest.raises(ValueError, match=problem):
        ensure_demo_dataset(tmp_path / "demo", **{**SETTINGS, **settings})
    assert list(tmp_path.iterdir()) == []


def test_command_line(demo_root: Path, run_main, capsys: pytest.CaptureFixture[str]) -> None:
    run_main(
        main, f"output={demo_root}", "minutes=1", "seed=0", "recording_minutes=0.5"
    )  # complete: nothing to do
    assert capsys.readouterr().out.strip() == str(demo_root)
    with pytest.raises(SystemExit) as exit_info:
        run_main(main, f"output={demo_root.parent / 'other'}", "minutes=0.1")
    assert exit_info.value.code == 2 and "at least" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exit_info:
        run_main(main, f"output={demo_root.parent / 'other'}", "minutes=four")
    assert exit_info.value.code == 2 and "minutes must be a number" in capsys.readouterr().err
    assert not (demo_root.parent / "other").exists()


def test_the_earlier_name_takes_the_settings_and_refuses_the_earlier_form(
    demo_root: Path, run_main, capsys: pytest.CaptureFixture[str]
) -> None:
    """`python -m gesture.data.demo` runs the same command, `key=value` only."""
    run_main(earlier_main, f"output={demo_root}", "minutes=1", "seed=0", "recording_minutes=0.5")
    assert capsys.readouterr().out.strip() == str(demo_root)
    with pytest.raises(
        InputError, match=f"{demo_root}: settings are key=value, paths too; use output={demo_root}"
    ):
        run_main(earlier_main, str(demo_root), "--minutes", "1", "debug=true")


def test_the_command_and_the_demo_experiment_share_their_settings() -> None:
    command = compose_config("synthetic", ["output=unused"])
    builder = compose_config("train", ["+experiment=demo", "paths.output_dir=unused"]).data.builder
    assert {key: builder[key] for key in ("seed", "recording_minutes", "eval_recordings")} == {
        key: command[key] for key in ("seed", "recording_minutes", "eval_recordings")
    }
