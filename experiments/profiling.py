"""A torch.profiler breakdown for the benchmarks: where one call spends its time, by operator."""

from __future__ import annotations

from collections.abc import Callable

import torch
from torch.profiler import ProfilerActivity, profile


def operator_profile(call: Callable[[], object], rows: int = 8) -> str:
    """Run `call` once under torch.profiler; a Markdown table of the `rows` operators with the most
    self time (CPU, and CUDA when available), with their share of the total and call counts."""
    activities = [ProfilerActivity.CPU] + ([ProfilerActivity.CUDA] if torch.cuda.is_available() else [])
    with profile(activities=activities) as prof:
        call()
    events = sorted(prof.key_averages(), key=lambda e: e.self_cpu_time_total, reverse=True)
    total = sum(e.self_cpu_time_total for e in events) or 1
    lines = ["| operator | self CPU (ms) | share | calls |", "|---|---|---|---|"]
    lines += [
        f"| `{e.key}` | {e.self_cpu_time_total / 1e3:.1f} | {e.self_cpu_time_total / total:.0%} | {e.count} |"
        for e in events[:rows]
    ]
    return "\n".join(lines)
