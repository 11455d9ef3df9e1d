"""A torch.profiler breakdown for the benchmarks: where one call spends its time, by operator."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import torch
from torch.profiler import ProfilerActivity, profile


@dataclass(frozen=True)
class OperatorTime:
    """One operator's self CPU time in a profiled call: milliseconds, share of the total, calls."""

    name: str
    self_ms: float
    share: float
    calls: int


def profile_operators(call: Callable[[], object]) -> list[OperatorTime]:
    """Run `call` once under torch.profiler (CPU, and CUDA when available); its operators, most
    self CPU time first."""
    activities = [ProfilerActivity.CPU] + ([ProfilerActivity.CUDA] if torch.cuda.is_available() else [])
    with profile(activities=activities) as prof:
        call()
    events = sorted(prof.key_averages(), key=lambda e: e.self_cpu_time_total, reverse=True)
    total = sum(e.self_cpu_time_total for e in events) or 1
    return [
        OperatorTime(e.key, e.self_cpu_time_total / 1e3, e.self_cpu_time_total / total, e.count)
        for e in events
    ]


def operator_table(operators: list[OperatorTime], rows: int = 8) -> str:
    """A Markdown table of the first `rows` operators."""
    lines = ["| operator | self CPU (ms) | share | calls |", "|---|---|---|---|"]
    lines += [f"| `{op.name}` | {op.self_ms:.1f} | {op.share:.0%} | {op.calls} |" for op in operators[:rows]]
    return "\n".join(lines)


def operator_summary(operators: list[OperatorTime], count: int = 3) -> str:
    """`name share, ...` of the first `count` operators, for a sentence."""
    return ", ".join(f"`{op.name}` {op.share:.0%}" for op in operators[:count])
