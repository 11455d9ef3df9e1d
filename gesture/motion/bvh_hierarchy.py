"""A BVH file's HIERARCHY block, parsed token by token (it is small) into a `Skeleton`."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from gesture.errors import InputError
from gesture.motion.skeleton import POSITION_CHANNELS, ROTATION_CHANNELS, EndSite, Skeleton

CHANNEL_NAMES = POSITION_CHANNELS + ROTATION_CHANNELS
MAX_DEPTH = 256
"""The deepest joint nesting read (the root: 1): far beyond any real skeleton (a human one is ~10
deep), so that a hostile file cannot exhaust the parser's stack."""


class BVHError(InputError):
    """A malformed BVH file; the message names the file, the line where it applies, and the problem."""


@dataclass
class _Tokens:
    """The HIERARCHY as a token stream with line numbers, read front to back."""

    items: list[tuple[str, int]]
    end_line: int
    source: str
    position: int = 0

    def peek(self) -> tuple[str, int] | None:
        return self.items[self.position] if self.position < len(self.items) else None

    def take(self, what: str) -> tuple[str, int]:
        """The next token; a BVHError saying `what` was expected if the HIERARCHY ends first."""
        item = self.peek()
        if item is None:
            raise BVHError(f"{self.source}: line {self.end_line}: expected {what} before MOTION")
        self.position += 1
        return item

    def expect(self, keyword: str, purpose: str = "") -> int:
        """Consume `keyword` (`purpose` says what it is for, in messages); returns its line."""
        token, line = self.take(f"{keyword!r}{purpose}")
        if token != keyword:
            raise BVHError(f"{self.source}: line {line}: expected {keyword!r}{purpose}, found {token!r}")
        return line

    def rest_of_line(self, line: int) -> list[str]:
        """Consume and return the remaining tokens on `line`."""
        found = []
        while (item := self.peek()) is not None and item[1] == line:
            found.append(item[0])
            self.position += 1
        return found

    def words_before_brace(self, line: int) -> list[str]:
        """Like `rest_of_line`, but leaves a trailing '{' (`JOINT name {` on one line) unread."""
        words = self.rest_of_line(line)
        if len(words) > 1 and words[-1] == "{":
            self.position -= 1
            words.pop()
        return words


@dataclass
class _Hierarchy:
    """Joints collected while parsing, in file order."""

    names: list[str] = field(default_factory=list)
    parents: list[int] = field(default_factory=list)
    offsets: list[list[float]] = field(default_factory=list)
    channels: list[tuple[str, ...]] = field(default_factory=list)
    end_sites: list[EndSite] = field(default_factory=list)


def parse_hierarchy(lines: list[str], motion_line: int, source: str) -> Skeleton:
    """The skeleton of a BVH file's HIERARCHY block, `lines` up to its MOTION line (line `motion_line`)."""
    tokens = _Tokens(
        [(t, n) for n, line in enumerate(lines, start=1) for t in line.split()], motion_line, source
    )
    tokens.expect("HIERARCHY")
    found = _Hierarchy()
    while (item := tokens.peek()) is not None:
        token, line = item
        if token == "}":
            raise BVHError(f"{source}: line {line}: unbalanced braces: '}}' closes nothing")
        if token != "ROOT":
            raise BVHError(f"{source}: line {line}: expected 'ROOT', found {token!r} (unbalanced braces?)")
        tokens.position += 1
        _parse_joint(tokens, line, -1, found, 1)
    if not found.names:
        raise BVHError(f"{source}: line {motion_line}: the HIERARCHY has no ROOT joint")
    return Skeleton(
        names=tuple(found.names),
        parents=tuple(found.parents),
        offsets=np.array(found.offsets, dtype=np.float64).reshape(-1, 3),
        channels=tuple(found.channels),
        end_sites=tuple(found.end_sites),
    )


def _parse_joint(tokens: _Tokens, keyword_line: int, parent: int, found: _Hierarchy, depth: int) -> None:
    """Parse `NAME { OFFSET .. CHANNELS .. children }` after its ROOT/JOINT keyword, `depth` joints
    deep (the root: 1); BVHError beyond MAX_DEPTH."""
    source = tokens.source
    if depth > MAX_DEPTH:
        raise BVHError(
            f"{source}: line {keyword_line}: joints nested more than {MAX_DEPTH} deep (the most a BVH "
            "skeleton is read with)"
        )
    name_tokens = tokens.words_before_brace(keyword_line)
    if len(name_tokens) != 1 or name_tokens[0] == "{":
        raise BVHError(
            f"{source}: line {keyword_line}: expected one joint name after ROOT/JOINT, found {name_tokens}"
        )
    name = name_tokens[0]
    if name in found.names:
        raise BVHError(f"{source}: line {keyword_line}: joint name {name!r} appears twice")
    open_line = tokens.expect("{", f" opening joint {name!r}")
    index = len(found.names)
    found.names.append(name)
    found.parents.append(parent)
    found.offsets.append(_parse_offset(tokens))
    found.channels.append(_parse_channels(tokens))
    while True:
        token, line = tokens.take(
            f"'}}' closing joint {name!r} opened at line {open_line} (unbalanced braces)"
        )
        if token == "}":
            return
        if token == "JOINT":
            _parse_joint(tokens, line, index, found, depth + 1)
        elif token == "End":
            if tokens.words_before_brace(line) != ["Site"]:
                raise BVHError(f"{source}: line {line}: expected 'End Site'")
            tokens.expect("{", " opening an End Site")
            offset = _parse_offset(tokens)
            tokens.expect("}", f" closing the End Site of {name!r} (unbalanced braces)")
            found.end_sites.append(EndSite(parent=index, offset=np.array(offset, dtype=np.float64)))
        else:
            raise BVHError(
                f"{source}: line {line}: expected 'JOINT', 'End Site' or '}}' in joint {name!r}, found {token!r}"
            )


def _parse_offset(tokens: _Tokens) -> list[float]:
    line = tokens.expect("OFFSET")
    parts = tokens.rest_of_line(line)
    if len(parts) != 3:
        raise BVHError(f"{tokens.source}: line {line}: OFFSET needs 3 numbers, found {len(parts)}")
    return [finite_number(part, line, tokens.source) for part in parts]


def _parse_channels(tokens: _Tokens) -> tuple[str, ...]:
    line = tokens.expect("CHANNELS")
    parts = tokens.rest_of_line(line)
    source = tokens.source
    if not parts or not parts[0].isdigit():
        raise BVHError(f"{source}: line {line}: CHANNELS needs a channel count, found {parts[:1]}")
    names = tuple(parts[1:])
    if int(parts[0]) != len(names):
        raise BVHError(f"{source}: line {line}: CHANNELS says {parts[0]} but lists {len(names)} names")
    for channel in names:
        if channel not in CHANNEL_NAMES:
            raise BVHError(
                f"{source}: line {line}: unknown channel name {channel!r} (known: {', '.join(CHANNEL_NAMES)})"
            )
    if len(set(names)) != len(names):
        raise BVHError(f"{source}: line {line}: a channel is listed twice in {' '.join(names)}")
    return names


def finite_number(token: str, line: int, source: str) -> float:
    """`token` (on `line`) as a finite float; BVHError otherwise."""
    try:
        value = float(token)
    except ValueError:
        raise BVHError(f"{source}: line {line}: {token!r} is not a number") from None
    if not np.isfinite(value):
        raise BVHError(f"{source}: line {line}: {token!r} is not a finite number")
    return value
