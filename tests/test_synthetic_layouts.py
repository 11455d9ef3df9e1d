"""The demo builder in each dataset layout (`gesture.synthetic.layouts`): the same recordings for
a seed whatever the layout, each in its layout's places and transcript format, the default layout
unchanged."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from gesture.data.layouts.beat import BeatLayout
from gesture.data.layouts.genea2023 import Genea2023Layout
from gesture.data.transcripts import read_transcript
from gesture.errors import InputError
from gesture.synthetic.dataset import MANIFEST, ensure_demo_dataset

SMALL = {"minutes": 0.25, "seed": 3, "recording_minutes": 0.25, "eval_recordings": 1}


@pytest.fixture(scope="module")
def built(tmp_path_factory) -> dict[str, Path]:
    top = tmp_path_factory.mktemp("synthetic_layouts")
    return {
        name: ensure_demo_dataset(top / name, layout=name, **SMALL)
        for name in ("genea2022", "genea2023", "beat")
    }


def test_every_layout_holds_the_same_speech_and_words(built):
    genea = built["genea2022"]
    beat = BeatLayout((0,)).scan(built["beat"], {"train": None}, "train", True).recordings
    assert [r.name for r in beat] == ["2_demo_0_1_1", "2_demo_0_2_2", "2_demo_0_3_3"]
    for recording, split in zip(beat, ("trn", "val", "tst"), strict=True):
        twin = f"{split}_demo_000"
        assert recording.audio.read_bytes() == (genea / split / "wav" / f"{twin}.wav").read_bytes()
        assert recording.motion.read_bytes() == (genea / split / "bvh" / f"{twin}.bvh").read_bytes()
        assert read_transcript(recording.transcript) == read_transcript(genea / split / "tsv" / f"{twin}.tsv")


def test_genea2023_has_metadata_and_no_test_motion(built):
    root = built["genea2023"]
    layout = Genea2023Layout("main-agent", "keep")
    (train,) = layout.scan(root, {"train": "trn"}, "train", True).recordings
    assert train.name == "trn_demo_000_main-agent" and dict(train.labels)["fingers"] is True
    (test,) = layout.scan(root, {"test": "tst"}, "test", False).recordings
    assert test.motion is None and test.transcript.is_file()
    assert (root / "trn" / "metadata.csv").read_text().splitlines()[
        1
    ] == "trn_demo_000,1,finger_incl,2,finger_incl"


def test_the_manifest_names_a_layout_other_than_the_default(built):
    assert "layout" not in json.loads((built["genea2022"] / MANIFEST).read_text())
    assert json.loads((built["beat"] / MANIFEST).read_text())["layout"] == "beat"
    before = sorted(path.stat().st_mtime_ns for path in built["beat"].rglob("*"))
    ensure_demo_dataset(built["beat"], layout="beat", **SMALL)
    assert sorted(path.stat().st_mtime_ns for path in built["beat"].rglob("*")) == before


def test_an_unknown_layout_is_refused(tmp_path):
    with pytest.raises(
        InputError,
        match=r"layout=beat2 is not one the builder writes \(known: genea2022, genea2023, beat, zeggs, folder\)",
    ):
        ensure_demo_dataset(tmp_path / "x", layout="beat2", **SMALL)
