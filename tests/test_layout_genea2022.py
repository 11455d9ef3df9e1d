"""The GENEA split layout: pairing wav/bvh/tsv by name, reporting incomplete recordings, clear errors."""

from __future__ import annotations

import logging
from pathlib import Path

import pytest

from gesture.data.layouts.genea2022 import scan_split
from gesture.data.layouts.recordings import Recording
from gesture.errors import DataNotFoundError


def _make_split(root: Path, files: dict[str, list[str]]) -> Path:
    """Create ``root/PART/NAME`` placeholder files (the scan pairs paths; it reads no content)."""
    for part, names in files.items():
        (root / part).mkdir(parents=True, exist_ok=True)
        for name in names:
            (root / part / name).write_bytes(b"")
    return root


def test_complete_recordings_are_paired_by_stem(tmp_path: Path) -> None:
    split = _make_split(
        tmp_path / "trn",
        {"wav": ["b.wav", "a.wav"], "bvh": ["a.bvh", "b.bvh"], "tsv": ["a.tsv", "b.tsv", "notes.txt"]},
    )
    scan = scan_split(split)
    assert scan.recordings == (
        Recording("a", split / "wav" / "a.wav", split / "bvh" / "a.bvh", split / "tsv" / "a.tsv"),
        Recording("b", split / "wav" / "b.wav", split / "bvh" / "b.bvh", split / "tsv" / "b.tsv"),
    )
    assert scan.incomplete == ()
    assert "2 usable recording(s)" in scan.summary()


def test_bvh_without_wav_and_wav_without_tsv_are_reported(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    split = _make_split(
        tmp_path / "trn",
        {"wav": ["a.wav", "c.wav"], "bvh": ["a.bvh", "b.bvh", "c.bvh"], "tsv": ["a.tsv", "b.tsv"]},
    )
    with caplog.at_level(logging.INFO, logger="gesture.data.layouts.recordings"):
        scan = scan_split(split)
    assert [recording.name for recording in scan.recordings] == ["a"]
    assert scan.missing["wav"] == ("b",)
    assert scan.missing["tsv"] == ("c",)
    assert scan.missing["bvh"] == ()
    assert scan.incomplete == ("b", "c")
    assert "1 without wav/NAME.wav: b" in scan.summary()
    assert "1 without tsv/NAME.tsv: c" in scan.summary()
    assert "found 2 wav, 3 bvh, 2 tsv; 1 usable recording(s)" in caplog.text
    warnings = [record for record in caplog.records if record.levelno == logging.WARNING]
    assert warnings and "without wav/NAME.wav: b" in warnings[0].getMessage()


def test_test_split_without_bvh_folder_needs_require_motion_false(tmp_path: Path) -> None:
    split = _make_split(tmp_path / "tst", {"wav": ["t0.wav", "t1.wav"], "tsv": ["t0.tsv", "t1.tsv"]})
    scan = scan_split(split, require_motion=False)
    assert [(recording.name, recording.motion) for recording in scan.recordings] == [
        ("t0", None),
        ("t1", None),
    ]
    assert set(scan.missing) == {"wav", "tsv"}
    with pytest.raises(ValueError, match="require_motion=False") as caught:
        scan_split(split)
    assert str(split) in str(caught.value) and "2 without bvh/NAME.bvh" in str(caught.value)


def test_motion_is_paired_when_present_even_if_not_required(tmp_path: Path) -> None:
    split = _make_split(tmp_path / "val", {"wav": ["v.wav"], "bvh": ["v.bvh"], "tsv": ["v.tsv"]})
    (recording,) = scan_split(split, require_motion=False).recordings
    assert recording.motion == split / "bvh" / "v.bvh"


def test_long_missing_lists_are_shortened_in_summary(tmp_path: Path) -> None:
    names = [f"r{index:02d}" for index in range(8)]
    split = _make_split(
        tmp_path / "trn",
        {"wav": [f"{n}.wav" for n in names] + ["ok.wav"], "bvh": ["ok.bvh"], "tsv": ["ok.tsv"]},
    )
    summary = scan_split(split).summary()
    assert "8 without bvh/NAME.bvh: r00, r01, r02, r03, r04, ... (3 more)" in summary


def test_empty_split_folder_raises_naming_it(tmp_path: Path) -> None:
    split = tmp_path / "trn"
    split.mkdir()
    with pytest.raises(
        ValueError, match="no usable recording: expected wav/NAME.wav, bvh/NAME.bvh, tsv/NAME.tsv"
    ):
        scan_split(split)
    with pytest.raises(ValueError, match=str(split)):
        scan_split(split, require_motion=False)


def test_missing_split_folder_raises_naming_it(tmp_path: Path) -> None:
    with pytest.raises(DataNotFoundError, match="split folder not found") as caught:
        scan_split(tmp_path / "absent")
    assert str(tmp_path / "absent") in str(caught.value)


def test_split_whose_recordings_all_lack_transcripts_raises(tmp_path: Path) -> None:
    split = _make_split(tmp_path / "trn", {"wav": ["a.wav"], "bvh": ["a.bvh"]})
    with pytest.raises(ValueError, match="1 without tsv/NAME.tsv: a"):
        scan_split(split)
