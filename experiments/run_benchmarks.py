"""`make bench`: run every `experiments/bench_*.py` and write `experiments/RESULTS.md`.

Each benchmark module has `main() -> str` returning a Markdown table of measured wall times and
ratios against a baseline measured in the same run. Pass names to run a subset:
`python -m experiments.run_benchmarks bvh train`.
"""

from __future__ import annotations

import argparse
import datetime
import importlib
import os
import platform
import sys
import time
from pathlib import Path

import torch

HERE = Path(__file__).resolve().parent


def machine_summary() -> str:
    """Cores, CPU model, torch version and thread count of this machine."""
    cpu = platform.processor() or "unknown CPU"
    cpuinfo = Path("/proc/cpuinfo")
    if cpuinfo.exists():
        for line in cpuinfo.read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    return (
        f"- date: {datetime.date.today().isoformat()}\n"
        f"- machine: {os.cpu_count()} cores, {cpu}\n"
        f"- python {platform.python_version()}, torch {torch.__version__}, torch threads {torch.get_num_threads()}\n"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("names", nargs="*", help="benchmarks to run (default: all), e.g. bvh train")
    parser.add_argument("--output", type=Path, default=HERE / "RESULTS.md")
    args = parser.parse_args()
    names = args.names or sorted(p.stem.removeprefix("bench_") for p in HERE.glob("bench_*.py"))
    sections = [f"# Benchmark results\n\n{machine_summary()}"]
    for name in names:
        start = time.perf_counter()
        module = importlib.import_module(f"experiments.bench_{name}")
        table = module.main()
        took = time.perf_counter() - start
        print(f"## {name} ({took:.0f} s)\n{table}\n", flush=True)
        sections.append(
            f"## {name}\n\n{module.__doc__.strip()}\n\n{table}\n\n(benchmark took {took:.0f} s)\n"
        )
    args.output.write_text("\n".join(sections))
    print(f"wrote {args.output}", file=sys.stderr)


if __name__ == "__main__":
    main()
