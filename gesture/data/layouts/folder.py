"""Any folder of `NAME.wav` + `NAME.bvh`, with an optional transcript beside each
(`NAME.tsv`, `NAME.TextGrid` or `NAME.json`); split by `data.splits` (`gesture.data.layouts.splits`)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from gesture.data.layouts.recordings import TRANSCRIPT_SUFFIXES, Part, files_by_stem
from gesture.data.layouts.splits import FlatLayout
from gesture.errors import InputError

AUDIO_SUFFIXES = (".wav",)
MOTION_SUFFIXES = (".bvh",)


@dataclass(frozen=True)
class FolderLayout(FlatLayout):
    """The recordings of one folder, paired by file stem (no labels)."""

    parts = (
        Part("audio", "wav", "NAME.wav"),
        Part("motion", "bvh", "NAME.bvh"),
        Part("transcript", "transcript", "NAME.tsv/.TextGrid/.json"),
    )

    def find(self, root: Path) -> tuple[dict[str, dict[str, Path]], dict[str, dict]]:
        """Each part's `{stem: path}` in `root`; no labels. InputError when `root` holds no
        NAME.wav or NAME.bvh at its top level but its subfolders do (they are not searched)."""
        suffixes = {"wav": AUDIO_SUFFIXES, "bvh": MOTION_SUFFIXES, "transcript": TRANSCRIPT_SUFFIXES}
        files = {label: files_by_stem(root, found) for label, found in suffixes.items()}
        if not files["wav"] and not files["bvh"]:
            nested = next((p for p in sorted(root.rglob("*")) if p.suffix.lower() in AUDIO_SUFFIXES), None)
            if nested is not None:
                raise InputError(
                    f"{root}: no NAME.wav found at the top level of {root}, and subfolders are not searched "
                    f"(found {nested.relative_to(root)}): put the files of every recording in {root} itself, "
                    "or use a layout that reads subfolders (data/layout=beat: one folder per speaker)"
                )
        return files, {}
