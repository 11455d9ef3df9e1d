"""The GENEA 2022 layout: a split folder (`trn/`, `val/`, `tst/`, named by `data.splits`) holds
`wav/NAME.wav`, `bvh/NAME.bvh` and `tsv/NAME.tsv`, paired by name. A usable recording has audio and
transcript, and motion unless `require_motion=False` (the test split has no `bvh/`)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from gesture.data.layouts.recordings import Part, SplitScan, files_by_stem, pair_parts
from gesture.errors import DataNotFoundError

PARTS = (
    Part("audio", "wav", "wav/NAME.wav"),
    Part("motion", "bvh", "bvh/NAME.bvh"),
    Part("transcript", "tsv", "tsv/NAME.tsv"),
)


def scan_split(
    split_dir: Path | str, require_motion: bool = True, parts: tuple[Part, ...] = PARTS
) -> SplitScan:
    """Pair the files of one GENEA split folder (each part in its `Part.label` subfolder) by stem.

    Returns a SplitScan of the usable recordings and, per required part, the names that lack it
    (both are logged). Raises DataNotFoundError when the folder does not exist and InputError when it
    holds no usable recording (both ValueErrors naming the folder).
    """
    split_dir = Path(split_dir)
    required = [part.label for part in parts if require_motion or part.role != "motion"]
    if not split_dir.is_dir():
        expected = ", ".join(part.pattern for part in parts if part.label in required)
        raise DataNotFoundError(f"{split_dir}: split folder not found (expected a folder holding {expected})")
    files = {part.label: files_by_stem(split_dir / part.label, (f".{part.label}",)) for part in parts}
    hint = " (a split without motion, e.g. tst/, needs require_motion=False)"
    return pair_parts(split_dir, parts, files, required, hint_without_motion=hint)


@dataclass(frozen=True)
class Genea2022Layout:
    """`data.splits` names each split's folder under the root (`trn`, `val`, `tst`)."""

    def scan(self, root: Path, splits: Mapping[str, object], split: str, require_motion: bool) -> SplitScan:
        """The SplitScan of folder `root / splits[split]` (`scan_split`)."""
        return scan_split(Path(root) / str(splits[split]), require_motion)
