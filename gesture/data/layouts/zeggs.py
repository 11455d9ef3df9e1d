"""ZEGGS (ubisoft-laforge-ZeroEGGS): one folder of `NNN_Style_k....{bvh,wav}` (e.g.
`001_Neutral_0_x_1_0`), one speaker, no transcripts (a `NAME.tsv`/`.TextGrid`/`.json` beside is
read when present). The style is parsed from the name and kept as the `style` label; a name of
another form is left out with a log line. Split by `data.splits`, fractions spread over styles."""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from gesture.data.layouts.folder import FolderLayout
from gesture.data.layouts.splits import keep_named

NAME = re.compile(r"^(?P<index>\d+)_(?P<style>[A-Za-z]+)_(?P<take>\d+)(_.*)?$")
"""`NNN_Style_k` and what ZEGGS appends (`_x_1_0`, `_mirror_x_1_0`)."""


def zeggs_labels(name: str) -> dict | None:
    """`{"index", "style", "take"}` of a ZEGGS name; None for another name."""
    match = NAME.match(name)
    return match and {"index": int(match["index"]), "style": match["style"], "take": int(match["take"])}


@dataclass(frozen=True)
class ZeggsLayout(FolderLayout):
    """Labels: `style` (e.g. `Neutral`), `take` (k) and `index` (NNN)."""

    group = "style"

    def find(self, root: Path) -> tuple[dict[str, dict[str, Path]], dict[str, dict]]:
        """The folder's files whose names parse as ZEGGS names, and their labels."""
        return keep_named(root, super().find(root)[0], zeggs_labels, "NNN_Style_k...")
