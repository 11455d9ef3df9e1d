"""The GENEA 2023 layout: a split folder (`trn/`, `val/`, `tst/`, named by `data.splits`) holds
`metadata.csv` and, per agent, `{main-agent,interloctr}/{wav,bvh,tsv}/NAME_{agent}.ext`.

`metadata.csv` has a header row, then one row per recording: prefix (`trn_2023_v0_000`), main
agent's speaker id, its finger flag (`finger_incl` or `no_finger`), the interlocutor's id and
finger flag; ids are 1-based. The recordings are the rows, trained on one agent (`agent`,
`main-agent` by default); each keeps the labels `speaker` (that agent's id), `fingers` (its flag)
and `interlocutor` (the other's id). `no_fingers` says what is done with recordings whose agent
has no finger motion: `keep` (trained on, flagged, counted in a log line) or `drop` (left out, with
a log line). `tst` has no main-agent BVH. A row naming a missing file is an InputError naming the
file and the row.
"""

from __future__ import annotations

import csv
import logging
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from gesture.data.layouts.recordings import Part, Recording, SplitScan
from gesture.errors import DataNotFoundError, InputError

log = logging.getLogger(__name__)

METADATA = "metadata.csv"
AGENT_COLUMNS = {"main-agent": (1, 2, 3), "interloctr": (3, 4, 1)}
"""Per agent, the metadata columns of its speaker id, its finger flag and the other agent's id."""
FINGER_FLAGS = {"finger_incl": True, "no_finger": False}
NO_FINGERS = ("keep", "drop")
PARTS = (
    Part("audio", "wav", "AGENT/wav/NAME_AGENT.wav"),
    Part("motion", "bvh", "AGENT/bvh/NAME_AGENT.bvh"),
    Part("transcript", "tsv", "AGENT/tsv/NAME_AGENT.tsv"),
)


@dataclass(frozen=True)
class Genea2023Layout:
    """`agent`: `main-agent` or `interloctr`; `no_fingers`: `keep` or `drop` (module docstring)."""

    agent: str
    no_fingers: str

    def __post_init__(self) -> None:
        if self.agent not in AGENT_COLUMNS:
            raise InputError(f"data.layout.agent={self.agent}: expected one of {', '.join(AGENT_COLUMNS)}")
        if self.no_fingers not in NO_FINGERS:
            raise InputError(
                f"data.layout.no_fingers={self.no_fingers}: expected one of {', '.join(NO_FINGERS)}"
            )

    def scan(self, root: Path, splits: Mapping[str, object], split: str, require_motion: bool) -> SplitScan:
        """The recordings of the rows of `root / splits[split] / metadata.csv` (module docstring).
        DataNotFoundError for a missing split folder or metadata.csv; InputError naming the file and
        row for a malformed row or a missing file, and for a split without recordings."""
        split_dir = Path(root) / str(splits[split])
        metadata = split_dir / METADATA
        if not metadata.is_file():
            raise DataNotFoundError(f"{metadata}: not found (a GENEA 2023 split folder holds {METADATA})")
        recordings = [
            self.recording(split_dir, row, metadata, number, require_motion) for number, row in rows(metadata)
        ]
        listed = {r.audio for r in recordings}
        unlisted = sorted(p.name for p in (split_dir / self.agent / "wav").glob("*.wav") if p not in listed)
        if unlisted:
            log.warning(
                "%s: %d wav file(s) not in %s left out: %s", split_dir, len(unlisted), METADATA, unlisted[:5]
            )
        without_fingers = [r.name for r in recordings if not r.labels["fingers"]]
        if without_fingers:
            done = "left out (data.layout.no_fingers=drop)" if self.no_fingers == "drop" else "kept, flagged"
            log.info("%s: %d recording(s) without finger motion %s", split_dir, len(without_fingers), done)
        if self.no_fingers == "drop":
            recordings = [r for r in recordings if r.labels["fingers"]]
        if not recordings:
            raise InputError(
                f"{metadata}: no recording to use (rows: {len(without_fingers)} without fingers)"
            )
        log.info("%s: %d recording(s) of the %s", split_dir, len(recordings), self.agent)
        return SplitScan(split_dir, tuple(sorted(recordings, key=lambda r: r.name)), {}, PARTS)

    def recording(
        self, split_dir: Path, row: list[str], metadata: Path, number: int, require_motion: bool
    ) -> Recording:
        """The Recording of one metadata row (line `number`); InputError naming the file and row for
        a malformed row or a file it names that is missing (motion only when `require_motion`)."""
        where = f"{metadata}:{number}"
        if len(row) < max(max(columns) for columns in AGENT_COLUMNS.values()) + 1:
            raise InputError(
                f"{where}: expected prefix, speaker id, finger flag, interlocutor id, finger flag; found {row}"
            )
        speaker, fingers, other = (row[column].strip() for column in AGENT_COLUMNS[self.agent])
        if fingers not in FINGER_FLAGS or not speaker.isdigit() or not other.isdigit():
            raise InputError(
                f"{where}: expected 1-based speaker ids and a finger flag ({' or '.join(FINGER_FLAGS)}), found {row}"
            )
        name = f"{row[0].strip()}_{self.agent}"
        paths = {part.role: split_dir / self.agent / part.label / f"{name}.{part.label}" for part in PARTS}
        for role, path in paths.items():
            if not path.is_file() and (role != "motion" or require_motion):
                raise InputError(f"{where}: row {row[0].strip()!r} names {path}, which does not exist")
        labels = {"speaker": int(speaker), "fingers": FINGER_FLAGS[fingers], "interlocutor": int(other)}
        motion = paths["motion"] if paths["motion"].is_file() else None
        return Recording(name, paths["audio"], motion, paths["transcript"], labels)


def rows(metadata: Path) -> list[tuple[int, list[str]]]:
    """`(line number, cells)` of each non-blank row of `metadata` after its header row;
    InputError naming the file when it cannot be read."""
    try:
        with metadata.open(newline="", encoding="utf-8-sig") as handle:
            table = list(csv.reader(handle))
    except (OSError, UnicodeDecodeError, csv.Error) as error:
        raise InputError(f"{metadata}: cannot read ({error})") from error
    return [
        (number, row)
        for number, row in enumerate(table, start=1)
        if number > 1 and any(c.strip() for c in row)
    ]
