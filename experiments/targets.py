"""What a benchmark returns: its Markdown section and the targets it measured against their goals.

`experiments.run_benchmarks` gathers every benchmark's targets into the summary table at the top of
RESULTS.md; each missed target carries the benchmark's statement of what limits it, written from
numbers measured in the same run (and backed by the profile table in the benchmark's section).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field


@dataclass(frozen=True)
class Target:
    """One measured quantity against its goal: `measured <= goal` (or `>=` when `higher_is_better`),
    printed with `fmt`; `limit` says what bounds it (shown when the goal is missed, else as a note)."""

    name: str
    measured: float
    goal: float
    fmt: str = "{:.3f}"
    higher_is_better: bool = False
    limit: str = ""

    @property
    def met(self) -> bool:
        return self.measured >= self.goal if self.higher_is_better else self.measured <= self.goal

    def row(self) -> str:
        """A Markdown table row: name, goal, measured, met, limit."""
        relation = ">=" if self.higher_is_better else "<="
        verdict = "met" if self.met else "**missed**"
        goal = f"{relation} {self.fmt.format(self.goal)}"
        return f"| {self.name} | {goal} | {self.fmt.format(self.measured)} | {verdict} | {self.limit} |"


@dataclass(frozen=True)
class BenchReport:
    """A benchmark's Markdown section (`markdown`) and its `targets`; prints as the Markdown."""

    markdown: str
    targets: list[Target] = field(default_factory=list)

    def __str__(self) -> str:
        return self.markdown


def targets_table(targets: Sequence[Target]) -> str:
    """The summary table of `targets` (a line saying there are none when empty)."""
    if not targets:
        return "No benchmark with a target ran."
    lines = ["| target | goal | measured | | what limits it |", "|---|---|---|---|---|"]
    return "\n".join(lines + [target.row() for target in targets])
