"""BEAT (v0.2.x): one folder per speaker, `SPEAKER_ID/NAME.{bvh,wav,TextGrid}`, names
`ID_NAME_TYPE_START_END` (e.g. `2_scott_0_1_1`: speaker 2, scott, type 0, takes 1 to 1). Types
0 and 1 are English speech and conversation, 2-7 other languages (`types` keeps some); other
names and types are left out with a log line. The labels `speaker`, `speaker_name` and `type` are
kept. Split by `data.splits`, fractions spread over speakers (`gesture.data.layouts.splits`)."""

from __future__ import annotations

import logging
import re
from dataclasses import dataclass
from pathlib import Path

from gesture.data.layouts.recordings import Part, files_by_stem
from gesture.data.layouts.splits import FlatLayout, keep_named

log = logging.getLogger(__name__)

NAME = re.compile(r"^(?P<speaker>\d+)_(?P<speaker_name>[A-Za-z]+)_(?P<type>\d+)_(?P<start>\d+)_(?P<end>\d+)$")
SUFFIXES = {"wav": (".wav",), "bvh": (".bvh",), "TextGrid": (".textgrid",)}


def beat_labels(name: str) -> dict | None:
    """`{"speaker", "speaker_name", "type"}` of a BEAT name; None for another name."""
    match = NAME.match(name)
    return match and {
        "speaker": int(match["speaker"]),
        "speaker_name": match["speaker_name"],
        "type": int(match["type"]),
    }


@dataclass(frozen=True)
class BeatLayout(FlatLayout):
    """`types`: the recording types kept (BEAT's 0: English speech, 1: English conversation)."""

    types: tuple[int, ...]
    parts = (
        Part("audio", "wav", "SPEAKER/NAME.wav"),
        Part("motion", "bvh", "SPEAKER/NAME.bvh"),
        Part("transcript", "TextGrid", "SPEAKER/NAME.TextGrid"),
    )
    group = "speaker"

    def find(self, root: Path) -> tuple[dict[str, dict[str, Path]], dict[str, dict]]:
        """The speaker folders' files whose names parse as BEAT names of a kept type, and their labels."""
        found = {label: files_by_stem(root, suffixes, recursive=True) for label, suffixes in SUFFIXES.items()}
        files, labels = keep_named(root, found, beat_labels, "ID_NAME_TYPE_START_END")
        other = sorted(name for name, label in labels.items() if label["type"] not in self.types)
        if other:
            log.info(
                "%s: %d recording(s) of types other than %s left out", root, len(other), list(self.types)
            )
        kept = {name: label for name, label in labels.items() if label["type"] in self.types}
        return {
            label: {n: p for n, p in by_name.items() if n in kept} for label, by_name in files.items()
        }, kept
