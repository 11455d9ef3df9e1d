"""A torch.profiler breakdown for the benchmarks: where one call spends its time, by operator."""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass

import torch
from torch.profiler import ProfilerActivity, profile


@dataclass(frozen=True)
class OperatorTime:
    """One operator's self time in a profiled call on `clock` ("CPU" or "CUDA"): milliseconds,
    share of the total, calls."""

    name: str
    self_ms: float
    share: float
    calls: int
    clock: str = "CPU"


def rank_operators(events: Iterable, clock: str) -> list[OperatorTime]:
    """torch.profiler's per-operator averages (`key_averages()`) as `OperatorTime`s, most self time
    on `clock` first: "CPU" (host time) or "CUDA" (GPU kernel time, which on a GPU is what the
    operators cost; their host time is mostly launch overhead)."""
    attribute = "self_device_time_total" if clock == "CUDA" else "self_cpu_time_total"
    events = sorted(events, key=lambda e: getattr(e, attribute), reverse=True)
    total = sum(getattr(e, attribute) for e in events) or 1
    return [
        OperatorTime(e.key, getattr(e, attribute) / 1e3, getattr(e, attribute) / total, e.count, clock)
        for e in events
    ]


def profile_operators(call: Callable[[], object], device: str = "cpu") -> list[OperatorTime]:
    """Run `call` once under torch.profiler; its operators, most self time first: host time on
    `device="cpu"`, GPU time on "cuda" (`rank_operators`)."""
    on_cuda = device.startswith("cuda")
    activities = [ProfilerActivity.CPU] + ([ProfilerActivity.CUDA] if on_cuda else [])
    with profile(activities=activities) as prof:
        call()
        if on_cuda:
            torch.cuda.synchronize()
    return rank_operators(prof.key_averages(), "CUDA" if on_cuda else "CPU")


def operator_table(operators: list[OperatorTime], rows: int = 8) -> str:
    """A Markdown table of the first `rows` operators."""
    clock = operators[0].clock if operators else "CPU"
    lines = [f"| operator | self {clock} (ms) | share | calls |", "|---|---|---|---|"]
    lines += [f"| `{op.name}` | {op.self_ms:.1f} | {op.share:.0%} | {op.calls} |" for op in operators[:rows]]
    return "\n".join(lines)


def operator_summary(operators: list[OperatorTime], count: int = 3) -> str:
    """`name share, ...` of the first `count` operators, for a sentence."""
    return ", ".join(f"`{op.name}` {op.share:.0%}" for op in operators[:count])
