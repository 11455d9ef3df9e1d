"""Bad input of the dataset layouts and transcript formats through `gesture.train`, as a user runs
it: exit status 2 and one `error:` line naming the file and the problem (docs/bad_input.md).
Each case writes a small dataset in its layout with the demo builder and breaks one thing."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import pytest

from gesture.cli import check_command_line, run_reporting_input_errors
from gesture.synthetic.dataset import ensure_demo_dataset
from tests.test_bad_input_matrix import assert_error, run

pytestmark = pytest.mark.slow

SMALL = {"minutes": 0.25, "seed": 0, "recording_minutes": 0.25, "eval_recordings": 1}
ONLY_POINTS = """File type = "ooTextFile"
Object class = "TextGrid"

0
15
<exists>
1
"TextTier"
"bell"
0
15
1
0.9
"ding"
"""


@pytest.fixture(scope="module")
def datasets(tmp_path_factory) -> dict[str, Path]:
    """One small dataset per layout, built once; each case breaks a copy."""
    top = tmp_path_factory.mktemp("layouts")
    return {
        name: ensure_demo_dataset(top / name, layout=name, **SMALL)
        for name in ("beat", "genea2023", "folder")
    }


def copy_of(datasets: dict[str, Path], layout: str, tmp_path: Path) -> Path:
    return Path(shutil.copytree(datasets[layout], tmp_path / layout))


def train(layout: str, root: Path, tmp_path: Path):
    return run(
        "gesture.train", "+experiment=demo", f"data/layout={layout}", f"data.root={root}", "data.builder=null",
        f"data.cache_dir={tmp_path / 'cache'}", f"paths.log_dir={tmp_path / 'logs'}", "data.cache_workers=1",
        "trainer.max_epochs=1", "logger=none",
    )  # fmt: skip


def test_a_textgrid_without_a_word_tier(datasets, tmp_path):
    root = copy_of(datasets, "beat", tmp_path)
    broken = root / "2" / "2_demo_0_2_2.TextGrid"  # the first training recording: cached first
    broken.write_text(ONLY_POINTS)
    assert_error(train("beat", root, tmp_path), broken, r"TextGrid has no interval tier to read words from")


def test_a_metadata_row_for_a_missing_file(datasets, tmp_path):
    root = copy_of(datasets, "genea2023", tmp_path)
    missing = root / "trn" / "main-agent" / "bvh" / "trn_demo_000_main-agent.bvh"
    missing.unlink()
    done = train("genea2023", root, tmp_path)
    assert_error(
        done,
        root / "trn" / "metadata.csv",
        rf"metadata\.csv:2: row 'trn_demo_000' names {missing}, which does not exist",
    )


def test_a_folder_with_wavs_but_no_bvh(datasets, tmp_path):
    root = copy_of(datasets, "folder", tmp_path)
    for path in root.glob("*.bvh"):
        path.unlink()
    assert_error(train("folder", root, tmp_path), root, r"3 NAME\.wav file\(s\) but no NAME\.bvh")


def test_a_folder_with_its_files_only_in_subfolders(datasets, tmp_path):
    """Subfolders are not searched: the error says so instead of an empty train split."""
    root = copy_of(datasets, "folder", tmp_path)
    sub = root / "session1"
    sub.mkdir()
    for path in list(root.iterdir()):
        if path.is_file():
            path.rename(sub / path.name)
    assert_error(
        train("folder", root, tmp_path),
        root,
        r"no NAME\.wav found at the top level of .*subfolders are not searched",
    )


@pytest.mark.parametrize(
    ("document", "problem"),
    [
        ({"words": [{"word": "hi", "case": "success", "start": 0.5}]}, r"word 0: aligned word 'hi' has no 'start' and 'end'"),
        ([{"alternatives": [{"words": [{"word": "hi", "start_time": "0.1s"}]}]}], r"result 0, word 0: expected keys 'start_time', 'end_time', 'word'"),
    ],
    ids=["Gentle", "Google"],
)  # fmt: skip
def test_a_malformed_speech_json_transcript(document, problem, datasets, tmp_path):
    root = copy_of(datasets, "folder", tmp_path)
    (root / "demo_001.tsv").unlink()
    broken = root / "demo_001.json"
    broken.write_text(json.dumps(document))
    assert_error(train("folder", root, tmp_path), broken, problem)


def test_an_unknown_layout_and_a_layout_set_as_a_value(datasets, tmp_path, capsys):
    """The first as `python -m gesture.train` checks its command line before Hydra runs, the second
    when the DataModule is made."""
    with pytest.raises(SystemExit) as stopped:
        run_reporting_input_errors(
            lambda: check_command_line("train", ["data/layout=genea2099"]), debug=False
        )
    (line,) = capsys.readouterr().err.splitlines()
    assert stopped.value.code == 2 and line.startswith("error: ")
    assert re.search(
        r"Could not find 'data/layout/genea2099'.*Available options in 'data/layout'.*beat", line
    )
    assert_error(
        train_as_value(datasets["beat"], tmp_path), "data.layout=beat", r"pick it with data/layout=beat"
    )


def train_as_value(root: Path, tmp_path: Path):
    return run(
        "gesture.train", "+experiment=demo", "data.layout=beat", f"data.root={root}", "data.builder=null",
        f"data.cache_dir={tmp_path / 'cache'}", f"paths.log_dir={tmp_path / 'logs'}",
    )  # fmt: skip
