"""The GENEA 2022 folder layout: pair a split's ``wav/``, ``bvh/`` and ``tsv/`` files by name.

A split folder (``trn/``, ``val/``, ``tst/``) holds ``wav/NAME.wav``, ``bvh/NAME.bvh`` and
``tsv/NAME.tsv``. A recording is usable when it has every required part: audio and transcript
always (sentences are cut from the transcript), motion unless ``require_motion=False`` (the test
split has no ``bvh/``). Recordings that lack a required part are reported in the scan and the log,
never dropped silently.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from gesture.errors import DataNotFoundError, InputError

logger = logging.getLogger(__name__)

PART_SUFFIXES: Mapping[str, str] = {"wav": ".wav", "bvh": ".bvh", "tsv": ".tsv"}
"""Each part's subfolder of a split and the suffix of its files."""


@dataclass(frozen=True)
class Recording:
    """One recording's files; ``bvh`` is None when motion is absent (test split), ``tsv`` likewise."""

    name: str
    wav: Path
    bvh: Path | None
    tsv: Path | None


@dataclass(frozen=True)
class SplitScan:
    """What ``scan_split`` found in one split folder.

    ``recordings``: the usable recordings, sorted by name. ``missing``: for each required part
    (``"wav"``, ``"tsv"``, and ``"bvh"`` when motion is required), the names of recordings that have
    other parts but lack this one, sorted.
    """

    split_dir: Path
    recordings: tuple[Recording, ...]
    missing: Mapping[str, tuple[str, ...]]

    @property
    def incomplete(self) -> tuple[str, ...]:
        """Names of recordings left out because they lack a required part, sorted."""
        return tuple(sorted({name for names in self.missing.values() for name in names}))

    def summary(self) -> str:
        """One line per fact: usable count, then each missing part with (up to 5 of) the names."""
        lines = [f"{self.split_dir}: {len(self.recordings)} usable recording(s)"]
        for part, names in self.missing.items():
            if names:
                shown = ", ".join(names[:5]) + (f", ... ({len(names) - 5} more)" if len(names) > 5 else "")
                lines.append(f"  {len(names)} without {part}/NAME{PART_SUFFIXES[part]}: {shown}")
        return "\n".join(lines)


def scan_split(split_dir: Path | str, require_motion: bool = True) -> SplitScan:
    """Pair the files of one GENEA split folder by file stem.

    Returns a SplitScan of the usable recordings and, per required part, the names that lack it
    (both are logged). Raises DataNotFoundError when the folder does not exist and InputError when it
    holds no usable recording (both ValueErrors naming the folder).
    """
    split_dir = Path(split_dir)
    required = ("wav", "bvh", "tsv") if require_motion else ("wav", "tsv")
    expected = ", ".join(f"{part}/NAME{PART_SUFFIXES[part]}" for part in required)
    if not split_dir.is_dir():
        raise DataNotFoundError(f"{split_dir}: split folder not found (expected a folder holding {expected})")
    files = {part: _files_by_stem(split_dir / part, suffix) for part, suffix in PART_SUFFIXES.items()}
    names = sorted(set().union(*(files[part] for part in required)))
    missing = {part: tuple(name for name in names if name not in files[part]) for part in required}
    recordings = tuple(
        Recording(name, files["wav"][name], files["bvh"].get(name), files["tsv"].get(name))
        for name in names
        if all(name in files[part] for part in required)
    )
    scan = SplitScan(split_dir, recordings, missing)
    logger.info(
        "%s: found %s; %d usable recording(s)",
        split_dir,
        ", ".join(f"{len(files[part])} {part}" for part in PART_SUFFIXES),
        len(recordings),
    )
    if scan.incomplete:
        logger.warning("%s", scan.summary())
    if not recordings:
        hint = (
            " (a split without motion, e.g. tst/, needs require_motion=False)" if missing.get("bvh") else ""
        )
        raise InputError(f"{scan.summary()}\n{split_dir}: no usable recording: expected {expected}{hint}")
    return scan


def _files_by_stem(folder: Path, suffix: str) -> dict[str, Path]:
    """``{stem: path}`` of the files in ``folder`` ending in ``suffix`` (any case); empty if absent."""
    if not folder.is_dir():
        return {}
    return {
        path.stem: path
        for path in sorted(folder.iterdir())
        if path.is_file() and path.suffix.lower() == suffix and not path.name.startswith(".")
    }
