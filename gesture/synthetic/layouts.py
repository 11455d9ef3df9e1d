"""Where the demo builder writes each recording in each dataset layout (`gesture.data.layouts`),
and in which transcript format: `LAYOUTS[name]` is a `LayoutWriter`.

- `genea2022`: `{trn,val,tst}/{wav,bvh,tsv}/NAME.ext` (the demo dataset itself).
- `genea2023`: `{split}/main-agent/{wav,bvh,tsv}/NAME_main-agent.ext` and each split's
  `metadata.csv`; `tst` without main-agent BVH, as in the release.
- `beat`: one speaker folder, `2/2_demo_0_K_K.{wav,bvh,TextGrid}` (Praat long text form).
- `zeggs`: `NNN_Style_0_x_1_0.{wav,bvh}`, no transcripts.
- `folder`: `demo_NNN.{wav,bvh,tsv}`.

The flat layouts (beat, zeggs, folder) hold every split's recordings in one pool, which
`data.splits` divides again when training.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from gesture.data.transcripts import Word
from gesture.errors import InputError
from gesture.files import atomic_write_bytes

DEFAULT_LAYOUT = "genea2022"
"""The demo dataset's own layout (its manifest then names no layout)."""
AGENT = "main-agent"
BEAT_SPEAKER = 2
ZEGGS_STYLES = ("Neutral", "Happy", "Sad", "Relaxed")
METADATA_HEADER = "prefix,main-agent_id,main-agent_has_finger,interloctr_id,interloctr_has_finger\n"
"""GENEA 2023's metadata.csv header row (the rows: prefix, ids 1-based, finger_incl/no_finger)."""


def write_tsv(path: Path, words: Sequence[Word]) -> None:
    """The words as GENEA TSV rows `start<TAB>end<TAB>word` (milliseconds), atomically."""
    rows = "".join(f"{word.start:.3f}\t{word.end:.3f}\t{word.text}\n" for word in words)
    atomic_write_bytes(path, rows.encode("utf-8"))


def write_textgrid(path: Path, words: Sequence[Word], duration_s: float) -> None:
    """The words as the `words` interval tier of a Praat TextGrid in the long text form, the gaps
    between them as empty intervals (as aligners write them), atomically."""
    intervals, cursor = [], 0.0
    for word in words:
        if word.start > cursor:
            intervals.append((cursor, word.start, ""))
        intervals.append((word.start, word.end, word.text))
        cursor = word.end
    if duration_s > cursor:
        intervals.append((cursor, duration_s, ""))
    lines = [
        'File type = "ooTextFile"', 'Object class = "TextGrid"', "", "xmin = 0", f"xmax = {duration_s:.3f}",
        "tiers? <exists>", "size = 1", "item []:", "    item [1]:", '        class = "IntervalTier"',
        '        name = "words"', "        xmin = 0", f"        xmax = {duration_s:.3f}",
        f"        intervals: size = {len(intervals)}",
    ]  # fmt: skip
    for index, (start, end, text) in enumerate(intervals, start=1):
        lines += [f"        intervals [{index}]:", f"            xmin = {start:.3f}"]
        lines += [f"            xmax = {end:.3f}", f'            text = "{text}"']
    atomic_write_bytes(path, ("\n".join(lines) + "\n").encode("utf-8"))


@dataclass(frozen=True)
class LayoutWriter:
    """One layout's file places: `name_of(split, index)` the recording's name, `paths(split, name)`
    its `{"audio", "motion", "transcript"}` paths relative to the root (a part absent: missing),
    `transcript` the writer of its transcript (`(path, words, duration_s)`), and `finish(root,
    recordings)` what the split folders need besides (GENEA 2023's metadata.csv). `name_of` gets
    the split, the index in the split and the index in the whole pool."""

    name_of: Callable[[str, int, int], str]
    paths: Callable[[str, str], Mapping[str, Path]]
    transcript: Callable[[Path, Sequence[Word], float], None] | None = None
    finish: Callable[[Path, Mapping[str, Sequence[str]]], None] | None = None


def _tsv(path: Path, words: Sequence[Word], duration_s: float) -> None:
    write_tsv(path, words)


def _genea2023_paths(split: str, name: str) -> dict[str, Path]:
    agent = Path(split) / AGENT
    paths = {"audio": agent / "wav" / f"{name}.wav", "transcript": agent / "tsv" / f"{name}.tsv"}
    return paths if split == "tst" else {**paths, "motion": agent / "bvh" / f"{name}.bvh"}


def _flat(folder: str, suffixes: Mapping[str, str]) -> Callable[[str, str], dict[str, Path]]:
    return lambda split, name: {role: Path(folder) / f"{name}{suffix}" for role, suffix in suffixes.items()}


def write_metadata(root: Path, recordings: Mapping[str, Sequence[str]]) -> None:
    """GENEA 2023's `metadata.csv` in each split folder of `root`: one row per recording, speaker 1
    with fingers talking to speaker 2 with fingers."""
    suffix = f"_{AGENT}"
    for split, names in recordings.items():
        rows = "".join(f"{name.removesuffix(suffix)},1,finger_incl,2,finger_incl\n" for name in names)
        atomic_write_bytes(root / split / "metadata.csv", (METADATA_HEADER + rows).encode("utf-8"))


LAYOUTS: dict[str, LayoutWriter] = {
    "genea2022": LayoutWriter(
        lambda split, index, pool: f"{split}_demo_{index:03d}",
        lambda split, name: {
            "audio": Path(split, "wav", f"{name}.wav"),
            "motion": Path(split, "bvh", f"{name}.bvh"),
            "transcript": Path(split, "tsv", f"{name}.tsv"),
        },
        _tsv,
    ),
    "genea2023": LayoutWriter(
        lambda split, index, pool: f"{split}_demo_{index:03d}_{AGENT}", _genea2023_paths, _tsv, write_metadata
    ),
    "beat": LayoutWriter(
        lambda split, index, pool: f"{BEAT_SPEAKER}_demo_0_{pool + 1}_{pool + 1}",
        _flat(str(BEAT_SPEAKER), {"audio": ".wav", "motion": ".bvh", "transcript": ".TextGrid"}),
        write_textgrid,
    ),
    "zeggs": LayoutWriter(
        lambda split, index, pool: f"{pool + 1:03d}_{ZEGGS_STYLES[pool % len(ZEGGS_STYLES)]}_0_x_1_0",
        _flat(".", {"audio": ".wav", "motion": ".bvh"}),
    ),
    "folder": LayoutWriter(
        lambda split, index, pool: f"demo_{pool:03d}",
        _flat(".", {"audio": ".wav", "motion": ".bvh", "transcript": ".tsv"}),
        _tsv,
    ),
}


def layout_writer(name: str) -> LayoutWriter:
    """The writer of layout `name`; InputError listing the known ones for another name."""
    if name not in LAYOUTS:
        raise InputError(
            f"demo dataset: layout={name} is not one the builder writes (known: {', '.join(LAYOUTS)})"
        )
    return LAYOUTS[name]
