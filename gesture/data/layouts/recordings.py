"""What every layout returns: a split's `Recording`s (audio, motion, transcript, labels) in a
`SplitScan` that also says which recordings lack a required part, and the pairing of part files by
name that the layouts share.

A recording is usable when it has every required part; those that lack one are reported in the
scan and the log, never dropped silently.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

from gesture.errors import InputError

log = logging.getLogger(__name__)

ROLES = ("audio", "motion", "transcript")
"""The parts of a recording (`Recording`'s fields after its name)."""

TRANSCRIPT_SUFFIXES = (".tsv", ".textgrid", ".json")
"""The suffixes (any case) of a transcript file beside its audio (`gesture.data.transcripts`)."""


@dataclass(frozen=True)
class Recording:
    """One recording's files. `motion` is None when absent (a test split), `transcript` likewise
    (sentences then come from the audio). `labels`: what the layout knows of the recording
    (speaker, style, fingers, ...), kept for conditioning; they do not enter the cache key."""

    name: str
    audio: Path
    motion: Path | None
    transcript: Path | None
    labels: Mapping[str, str | int | bool] = field(default_factory=dict, hash=False)


@dataclass(frozen=True)
class Part:
    """One part of a recording as a layout stores it: `role` ("audio", "motion" or "transcript"),
    `label` (its word in logs, e.g. "wav") and `pattern` (where it is, e.g. "wav/NAME.wav")."""

    role: str
    label: str
    pattern: str


@dataclass(frozen=True)
class SplitScan:
    """What a layout found for one split.

    `source`: the folder scanned. `recordings`: the usable recordings, sorted by name. `missing`:
    for each required part's label, the names of recordings that have other parts but lack this
    one, sorted. `parts`: the layout's parts (where each is found, for messages).
    """

    source: Path
    recordings: tuple[Recording, ...]
    missing: Mapping[str, tuple[str, ...]]
    parts: tuple[Part, ...]

    def pattern(self, label_or_role: str) -> str:
        """Where the part of this label (or role) is found, e.g. `bvh/NAME.bvh`."""
        return next(p.pattern for p in self.parts if label_or_role in (p.label, p.role))

    @property
    def incomplete(self) -> tuple[str, ...]:
        """Names of recordings left out because they lack a required part, sorted."""
        return tuple(sorted({name for names in self.missing.values() for name in names}))

    def summary(self) -> str:
        """One line per fact: usable count, then each missing part with (up to 5 of) the names."""
        lines = [f"{self.source}: {len(self.recordings)} usable recording(s)"]
        for part, names in self.missing.items():
            if names:
                shown = ", ".join(names[:5]) + (f", ... ({len(names) - 5} more)" if len(names) > 5 else "")
                lines.append(f"  {len(names)} without {self.pattern(part)}: {shown}")
        return "\n".join(lines)


class Layout(Protocol):
    """A dataset layout (conf/data/layout/): `scan(root, splits, split, require_motion)` is the
    SplitScan of `split` ("train", "val" or "test"), `splits` being `data.splits` (what each split
    is, in the layout's terms). Raises DataNotFoundError for a missing folder and InputError for a
    split without usable recordings."""

    def scan(
        self, root: Path, splits: Mapping[str, object], split: str, require_motion: bool
    ) -> SplitScan: ...


def files_by_stem(folder: Path, suffixes: Sequence[str], recursive: bool = False) -> dict[str, Path]:
    """`{stem: path}` of the files in `folder` (and below it when `recursive`) ending in one of
    `suffixes` (lower case; files match in any case), hidden files left out; empty if the folder is
    absent. InputError naming both files when two share a stem."""
    if not folder.is_dir():
        return {}
    found: dict[str, Path] = {}
    for path in sorted(folder.rglob("*") if recursive else folder.iterdir()):
        if not path.is_file() or path.suffix.lower() not in suffixes or path.name.startswith("."):
            continue
        if path.stem in found:
            raise InputError(
                f"{path} and {found[path.stem]}: two files for recording {path.stem!r}; keep one"
            )
        found[path.stem] = path
    return found


def pair_parts(
    source: Path,
    parts: Sequence[Part],
    files: Mapping[str, Mapping[str, Path]],
    required: Iterable[str],
    labels: Mapping[str, Mapping[str, str | int | bool]] | None = None,
    hint_without_motion: str = "",
) -> SplitScan:
    """Pair the part files of one split by name into a logged SplitScan.

    `files`: each part label's `{name: path}`; `required`: the labels a usable recording needs;
    `labels`: each name's labels. Raises InputError naming `source` when no recording is usable
    (with `hint_without_motion` appended when some lack a required motion part).
    """
    required = tuple(required)
    roles = {part.label: part.role for part in parts}
    names = sorted(set().union(*(files[label] for label in required)))
    missing = {label: tuple(name for name in names if name not in files[label]) for label in required}
    recordings = tuple(
        Recording(
            name,
            **({role: None for role in ROLES} | {roles[label]: files[label].get(name) for label in roles}),
            labels=dict((labels or {}).get(name, {})),
        )
        for name in names
        if all(name in files[label] for label in required)
    )
    scan = SplitScan(source, recordings, missing, tuple(parts))
    log.info(
        "%s: found %s; %d usable recording(s)",
        source,
        ", ".join(f"{len(files[part.label])} {part.label}" for part in parts),
        len(recordings),
    )
    if scan.incomplete:
        log.warning("%s", scan.summary())
    if not recordings:
        expected = ", ".join(scan.pattern(label) for label in required)
        hint = (
            hint_without_motion
            if any(missing[label] for label in required if roles[label] == "motion")
            else ""
        )
        raise InputError(f"{scan.summary()}\n{source}: no usable recording: expected {expected}{hint}")
    return scan
