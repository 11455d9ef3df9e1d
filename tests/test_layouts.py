"""The dataset layouts besides GENEA 2022 (`gesture.data.layouts`): what each finds under a root,
the labels it keeps, how `data.splits` divides a flat dataset, and each layout's refusals.

The GENEA 2023 `metadata.csv` below is written by hand after the dataset's documentation (the
GENEA Challenge 2023 data description, https://genea-workshop.github.io/2023/challenge/: a header
row, then prefix, main agent's speaker id, its finger flag, the interlocutor's id and finger flag,
ids 1-based; `finger_incl` is the flag's value for motion with fingers in the organisers' GENEA
2022 metadata as public preprocessing code reads it, `no_finger` the other)."""

from __future__ import annotations

from pathlib import Path

import hydra
import pytest
from omegaconf import OmegaConf

from gesture.checkpoint import changed_settings, updated_run_config
from gesture.config import compose_config
from gesture.data.cache import settings_digest
from gesture.data.layouts import resolve_layout
from gesture.data.layouts.beat import BeatLayout
from gesture.data.layouts.folder import FolderLayout
from gesture.data.layouts.genea2022 import Genea2022Layout
from gesture.data.layouts.genea2023 import Genea2023Layout
from gesture.data.layouts.splits import split_names
from gesture.data.layouts.zeggs import ZeggsLayout
from gesture.errors import DataNotFoundError, InputError

METADATA = """prefix,main-agent_id,main-agent_has_finger,interloctr_id,interloctr_has_finger
trn_2023_v0_000,1,finger_incl,2,finger_incl
trn_2023_v0_001,3,no_finger,1,finger_incl
trn_2023_v0_002,12,finger_incl,7,no_finger
"""
PREFIXES = ("trn_2023_v0_000", "trn_2023_v0_001", "trn_2023_v0_002")


def touch(root: Path, *relative: str) -> None:
    """Empty placeholder files (the layouts pair paths; they read no content but metadata.csv)."""
    for name in relative:
        (root / name).parent.mkdir(parents=True, exist_ok=True)
        (root / name).write_bytes(b"")


def genea2023_split(root: Path, split: str = "trn", motion: bool = True) -> Path:
    for agent in ("main-agent", "interloctr"):
        for prefix in PREFIXES:
            parts = ("wav", "tsv", "bvh") if motion or agent == "interloctr" else ("wav", "tsv")
            stem = prefix.replace("trn_", f"{split}_")
            touch(root / split / agent, *(f"{part}/{stem}_{agent}.{part}" for part in parts))
    (root / split / "metadata.csv").write_text(METADATA.replace("trn_", f"{split}_"))
    return root


def test_genea2023_main_agent_recordings_keep_speaker_and_fingers(tmp_path, caplog):
    root = genea2023_split(tmp_path)
    with caplog.at_level("INFO", logger="gesture.data.layouts.genea2023"):
        scan = Genea2023Layout("main-agent", "keep").scan(root, {"train": "trn"}, "train", True)
    assert [r.name for r in scan.recordings] == [f"{p}_main-agent" for p in PREFIXES]
    first, second, third = scan.recordings
    assert first.audio == root / "trn" / "main-agent" / "wav" / "trn_2023_v0_000_main-agent.wav"
    assert first.motion.suffix == ".bvh" and first.transcript.suffix == ".tsv"
    assert dict(second.labels) == {"speaker": 3, "fingers": False, "interlocutor": 1}
    assert dict(third.labels) == {"speaker": 12, "fingers": True, "interlocutor": 7}
    assert "1 recording(s) without finger motion kept, flagged" in caplog.text


def test_genea2023_no_finger_recordings_can_be_left_out_and_the_interlocutor_read(tmp_path):
    root = genea2023_split(tmp_path)
    kept = Genea2023Layout("main-agent", "drop").scan(root, {"train": "trn"}, "train", True).recordings
    assert [r.labels["speaker"] for r in kept] == [1, 12]
    other = Genea2023Layout("interloctr", "drop").scan(root, {"train": "trn"}, "train", True).recordings
    assert [(r.name, r.labels["speaker"]) for r in other] == [
        ("trn_2023_v0_000_interloctr", 2),
        ("trn_2023_v0_001_interloctr", 1),
    ]


def test_genea2023_test_split_has_no_main_agent_motion(tmp_path):
    root = genea2023_split(tmp_path, "tst", motion=False)
    scan = Genea2023Layout("main-agent", "keep").scan(root, {"test": "tst"}, "test", False)
    assert [r.motion for r in scan.recordings] == [None, None, None]
    with pytest.raises(
        InputError, match=r"metadata\.csv:2: row 'tst_2023_v0_000' names .*bvh.*does not exist"
    ):
        Genea2023Layout("main-agent", "keep").scan(root, {"test": "tst"}, "test", True)


def test_genea2023_metadata_row_for_a_missing_file_names_file_and_row(tmp_path):
    root = genea2023_split(tmp_path)
    missing = root / "trn" / "main-agent" / "wav" / "trn_2023_v0_002_main-agent.wav"
    missing.unlink()
    with pytest.raises(InputError) as caught:
        Genea2023Layout("main-agent", "keep").scan(root, {"train": "trn"}, "train", True)
    assert str(caught.value) == (
        f"{root / 'trn' / 'metadata.csv'}:4: row 'trn_2023_v0_002' names {missing}, which does not exist"
    )


@pytest.mark.parametrize(
    ("row", "problem"),
    [("trn_2023_v0_000,1,finger_incl", "expected prefix, speaker id"), ("trn_2023_v0_000,one,finger_incl,2,no_finger", "expected 1-based speaker ids")],
)  # fmt: skip
def test_genea2023_malformed_metadata_rows(row, problem, tmp_path):
    root = genea2023_split(tmp_path)
    (root / "trn" / "metadata.csv").write_text(METADATA.splitlines()[0] + "\n" + row + "\n")
    with pytest.raises(InputError, match=rf"metadata\.csv:2: {problem}"):
        Genea2023Layout("main-agent", "keep").scan(root, {"train": "trn"}, "train", True)


def test_genea2023_split_without_metadata_and_bad_settings(tmp_path):
    (tmp_path / "trn").mkdir()
    with pytest.raises(DataNotFoundError, match=r"trn/metadata\.csv: not found"):
        Genea2023Layout("main-agent", "keep").scan(tmp_path, {"train": "trn"}, "train", True)
    with pytest.raises(InputError, match="data.layout.agent=listener"):
        Genea2023Layout("listener", "keep")
    with pytest.raises(InputError, match="data.layout.no_fingers=mask"):
        Genea2023Layout("main-agent", "mask")


def beat_root(root: Path) -> Path:
    for speaker, name in [(2, "scott"), (4, "lawrence")]:
        for take in range(1, 6):
            stem = f"{speaker}/{speaker}_{name}_0_{take}_{take}"
            touch(root, f"{stem}.wav", f"{stem}.bvh", f"{stem}.TextGrid", f"{stem}.json")
        touch(root, f"{speaker}/{speaker}_{name}_2_9_9.wav", f"{speaker}/{speaker}_{name}_2_9_9.bvh")
    touch(root, "2/notes.wav")
    return root


def test_beat_speaker_folders_give_labelled_recordings_split_over_speakers(tmp_path, caplog):
    root = beat_root(tmp_path)
    splits = {"train": None, "val": 0.2}
    with caplog.at_level("INFO"):
        val = BeatLayout((0, 1)).scan(root, splits, "val", True).recordings
        train = BeatLayout((0, 1)).scan(root, splits, "train", True).recordings
    assert len(val) == 2 and {r.labels["speaker"] for r in val} == {2, 4}
    assert len(train) == 8 and not {r.name for r in train} & {r.name for r in val}
    assert all(r.transcript.suffix == ".TextGrid" for r in train + val)
    assert dict(val[0].labels) == {"speaker": 2, "speaker_name": "scott", "type": 0}
    assert "are not ID_NAME_TYPE_START_END; left out: notes" in caplog.text
    assert "2 recording(s) of types other than [0, 1] left out" in caplog.text
    languages = BeatLayout((2,)).scan(root, {"train": None}, "train", True).recordings
    assert [r.name for r in languages] == ["2_scott_2_9_9", "4_lawrence_2_9_9"]
    assert all(r.transcript is None for r in languages)


def test_zeggs_styles_are_labels_and_there_are_no_transcripts(tmp_path):
    for stem in ("001_Neutral_0_x_1_0", "002_Neutral_1_x_1_0", "003_Sad_0_x_1_0", "004_Sad_0_mirror_x_1_0"):
        touch(tmp_path, f"{stem}.wav", f"{stem}.bvh")
    scan = ZeggsLayout().scan(tmp_path, {"train": None, "val": 0.5}, "val", True)
    assert [(r.labels["style"], r.transcript) for r in scan.recordings] == [("Neutral", None), ("Sad", None)]
    assert dict(scan.recordings[0].labels) == {"index": 1, "style": "Neutral", "take": 0}


def test_folder_splits_by_lists_and_reads_transcripts_beside(tmp_path):
    for stem in ("a", "b", "c", "d"):
        touch(tmp_path, f"{stem}.wav", f"{stem}.bvh")
    touch(tmp_path, "a.TextGrid", "b.json", "c.tsv")
    splits = {"train": None, "val": ["b"], "test": ["d"]}
    train = FolderLayout().scan(tmp_path, splits, "train", True).recordings
    assert [(r.name, r.transcript.name) for r in train] == [("a", "a.TextGrid"), ("c", "c.tsv")]
    assert [r.name for r in FolderLayout().scan(tmp_path, splits, "test", True).recordings] == ["d"]
    touch(tmp_path, "c.json")
    with pytest.raises(InputError, match=r"c\.(json|tsv) and .*c\.(json|tsv): two files for recording 'c'"):
        FolderLayout().scan(tmp_path, splits, "train", True)


def test_a_folder_of_wavs_without_bvh_is_one_error(tmp_path):
    touch(tmp_path, "a.wav", "b.wav", "a.tsv")
    with pytest.raises(InputError) as caught:
        FolderLayout().scan(tmp_path, {"train": None, "val": 0.5}, "train", True)
    assert str(caught.value) == (
        f"{tmp_path}: 2 NAME.wav file(s) but no NAME.bvh: every recording needs its motion beside its audio"
    )


@pytest.mark.parametrize(
    ("splits", "problem"),
    [
        ({"train": None, "val": ["x"]}, r"data.splits.val: .* holds no recording named 'x'"),
        ({"train": ["a"], "val": ["a"]}, r"'a' is listed in both train and val"),
        ({"train": None, "val": None}, r"train, val are all null"),
        ({"train": None, "val": 1.5}, r"data.splits.val=1.5: expected a list of recording names, a fraction"),
        ({"train": ["a", "b", "c"], "val": 0.5}, r"the val split has no recording"),
    ],
)
def test_bad_splits_are_one_error_each(splits, problem, tmp_path):
    with pytest.raises(InputError, match=problem):
        split_names(["a", "b", "c"], {}, splits, tmp_path)


def test_a_fraction_takes_at_least_one_recording_spread_over_the_groups():
    names = [f"{speaker}_{take}" for speaker in "xyz" for take in range(4)]
    groups = {name: name[0] for name in names}
    chosen = split_names(names, groups, {"train": None, "val": 0.25}, Path("root"))
    assert {name[0] for name in chosen["val"]} == {"x", "y", "z"} and len(chosen["train"]) == 9
    assert split_names(names, groups, {"train": None, "val": 0.01}, Path("root"))["val"] == ["x_0"]


def test_a_layout_named_with_a_dot_is_refused_with_the_group_form():
    with pytest.raises(InputError, match=r"data.layout=beat: .* pick it with data/layout=beat"):
        resolve_layout("beat")


@pytest.mark.parametrize(
    ("experiment", "layout"),
    [
        ("genea22", "genea2022"),
        ("demo", "genea2022"),
        ("genea23", "genea2023"),
        ("beat", "beat"),
        ("zeggs", "zeggs"),
    ],
)
def test_each_experiment_composes_with_its_layout(experiment, layout):
    cfg = compose_config("train", [f"+experiment={experiment}", "paths.output_dir=unused"])
    assert cfg.data.layout._target_.startswith(f"gesture.data.layouts.{layout}.")
    assert cfg.experiment_name == experiment and cfg.data.fps == 30
    assert set(cfg.data.splits) >= {"train", "val"}


def test_genea22_splits_are_the_split_folders_as_before():
    cfg = compose_config("train", ["+experiment=genea22", "paths.output_dir=unused"])
    assert dict(cfg.data.splits) == {"train": "trn", "val": "val", "test": "tst"}
    assert cfg.data.word_tier is None and cfg.data.pose_joints is None


def test_a_layout_is_picked_on_the_command_line_and_its_splits_listed():
    cfg = compose_config("train", ["data/layout=folder", "data.splits.val=[a,b]", "paths.output_dir=unused"])
    assert cfg.data.layout._target_ == "gesture.data.layouts.folder.FolderLayout"
    assert list(cfg.data.splits.val) == ["a", "b"] and cfg.data.splits.train is None


def test_the_cache_key_settings_are_as_before_unless_a_word_tier_is_set(tmp_path):
    """The feature cache's settings (and so every GENEA 2022 entry's key) gain a `word_tier` only
    when one is set: caches made before layouts and TextGrids existed are read as they are."""
    overrides = ["+experiment=genea22", f"data.root={tmp_path}", "paths.output_dir=unused"]
    plain = hydra.utils.instantiate(compose_config("train", overrides).data)
    assert set(plain.cache_settings()) == {"fps", "audio", "pose_joints", "max_audio_shortfall_s"}
    tiered = hydra.utils.instantiate(compose_config("train", [*overrides, "data.word_tier=phrases"]).data)
    assert tiered.cache_settings() == {**plain.cache_settings(), "word_tier": "phrases"}
    assert settings_digest(tiered.cache_settings()) != settings_digest(plain.cache_settings())
    assert isinstance(plain.layout, Genea2022Layout) and "layout" not in plain.hparams


def test_genea2023_wav_files_not_in_the_metadata_are_reported(tmp_path, caplog):
    root = genea2023_split(tmp_path)
    touch(root / "trn" / "main-agent", "wav/trn_2023_v0_099_main-agent.wav")
    with caplog.at_level("WARNING", logger="gesture.data.layouts.genea2023"):
        scan = Genea2023Layout("main-agent", "keep").scan(root, {"train": "trn"}, "train", True)
    assert len(scan.recordings) == 3
    assert "1 wav file(s) not in metadata.csv left out: ['trn_2023_v0_099_main-agent.wav']" in caplog.text


def test_a_run_config_from_before_layouts_reads_as_the_genea2022_layout():
    """A checkpoint written before layouts existed resumes without a changed-settings warning for
    them: its config implies the GENEA 2022 layout and no word tier."""
    current = OmegaConf.to_container(
        compose_config("train", ["+experiment=genea22", "paths.output_dir=unused"]).data, resolve=True
    )
    before = {key: value for key, value in current.items() if key not in ("layout", "word_tier")}
    updated = updated_run_config({"data": before})["data"]
    assert [c for c in changed_settings(updated, current, "data") if "layout" in c or "word_tier" in c] == []
