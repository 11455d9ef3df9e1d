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
    printed with `fmt`; `limit` says what bounds it (shown when the goal is missed, else as a note).

    `rounds`: the same quantity in each round of the measurement, when the benchmark repeats it
    (`measured` is the benchmark's summary of them, e.g. the best or the median). The row then
    shows their range and, when some rounds meet the goal and others miss it, how many met it, so
    that a verdict that timing noise can flip reads as such.
    """

    name: str
    measured: float
    goal: float
    fmt: str = "{:.3f}"
    higher_is_better: bool = False
    limit: str = ""
    rounds: tuple[float, ...] = ()

    @property
    def met(self) -> bool:
        return self.meets(self.measured)

    def meets(self, value: float) -> bool:
        """Whether `value` reaches the goal."""
        return value >= self.goal if self.higher_is_better else value <= self.goal

    def row(self) -> str:
        """A Markdown table row: name, goal, measured (and the rounds' range), met, limit."""
        relation = ">=" if self.higher_is_better else "<="
        verdict = "met" if self.met else "**missed**"
        measured = self.fmt.format(self.measured)
        if measured == self.fmt.format(self.goal):
            measured = f"{self.measured:.6g}"  # so that a value next to the goal shows its side
        if self.rounds:
            low, high = min(self.rounds), max(self.rounds)
            measured += f" (rounds {self.fmt.format(low)}-{self.fmt.format(high)})"
            rounds_met = sum(self.meets(value) for value in self.rounds)
            if 0 < rounds_met < len(self.rounds):
                verdict += f", {rounds_met} of {len(self.rounds)} rounds met"
        goal = f"{relation} {self.fmt.format(self.goal)}"
        return f"| {self.name} | {goal} | {measured} | {verdict} | {self.limit} |"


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
