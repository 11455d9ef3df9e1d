"""`make bench`: run every `experiments/bench_*.py` and write `experiments/RESULTS.md`.

Each benchmark module has `main() -> BenchReport`: a Markdown section of measured wall times and
ratios against a baseline measured in the same run, and the targets it measured. RESULTS.md opens
with every target of the run (goal, measured value, met or missed, and what limits it, in numbers
from the same run), then one section per benchmark. Pass names to run a subset:
`python -m experiments.run_benchmarks bvh train`. `--device cuda` runs the benchmarks that take a
device (training step, generation) on the GPU; each says SKIPPED when no CUDA device is present.
`--quick` (`make bench-quick`) runs each benchmark once at the reduced sizes of its module's `QUICK`
(keyword arguments of its `main`), with the same tables and ratios, into `QUICK_OUTPUT` unless
`--output` says otherwise: a check that every benchmark runs, not numbers to compare with a full run.
"""

from __future__ import annotations

import argparse
import datetime
import importlib
import inspect
import os
import platform
import sys
import time
from pathlib import Path

import torch

from experiments.targets import Target, targets_table
from gesture.streaming.capacity import cpu_class

HERE = Path(__file__).resolve().parent
QUICK_OUTPUT = HERE.parent / "outputs" / "bench_quick" / "RESULTS.md"


def machine_summary() -> str:
    """Cores, CPU class (`gesture.streaming.capacity.cpu_class`), torch version and thread count."""
    return (
        f"- date: {datetime.date.today().isoformat()}\n"
        f"- machine: {os.cpu_count()} cores, {cpu_class()}\n"
        f"- python {platform.python_version()}, torch {torch.__version__}, torch threads {torch.get_num_threads()}\n"
    )


def kept_sections(results: Path, rewritten: set[str]) -> list[str]:
    """The `## NAME` sections of an existing results file whose NAME is not in `rewritten` (an
    experiment's own section, such as experiments/whole_recording.py's), in file order."""
    if not results.is_file():
        return []
    parts = ("\n" + results.read_text()).split("\n## ")[1:]
    return [
        f"## {part.rstrip()}\n" for part in parts if part.split("\n", 1)[0].split(" (")[0] not in rewritten
    ]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("names", nargs="*", help="benchmarks to run (default: all), e.g. bvh train")
    parser.add_argument("--output", type=Path, default=None, help="default: RESULTS.md, or QUICK_OUTPUT")
    parser.add_argument(
        "--device", choices=["cpu", "cuda"], default="cpu", help="for the benchmarks that take one"
    )
    parser.add_argument("--quick", action="store_true", help="one round at each benchmark's QUICK sizes")
    args = parser.parse_args()
    output = args.output or (QUICK_OUTPUT if args.quick else HERE / "RESULTS.md")
    started = time.perf_counter()
    names = args.names or sorted(p.stem.removeprefix("bench_") for p in HERE.glob("bench_*.py"))
    sections: list[str] = []
    targets: list[Target] = []
    for name in names:
        start = time.perf_counter()
        module = importlib.import_module(f"experiments.bench_{name}")
        takes_device = "device" in inspect.signature(module.main).parameters
        settings = {
            **(module.QUICK if args.quick else {}),
            **({"device": args.device} if takes_device else {}),
        }
        report = module.main(**settings)
        took = time.perf_counter() - start
        print(f"## {name} ({took:.0f} s)\n{report}\n", flush=True)
        targets += report.targets
        sizes = (
            f"Quick run: `main` with {module.QUICK or 'its full sizes'}, not the sizes the text above gives.\n\n"
            if args.quick
            else ""
        )
        sections.append(
            f"## {name}\n\n{module.__doc__.strip()}\n\n{sizes}{report}\n\n(benchmark took {took:.0f} s)\n"
        )
    verdicts = " Quick run: the verdicts hold at the reduced sizes only." if args.quick else ""
    summary = (
        "## Targets\n\nWritten from this run's measurements; the sections below hold the tables and profiles."
        f"{verdicts}\n\n{targets_table(targets)}\n"
    )
    took = time.perf_counter() - started
    title = (
        "# Benchmark results, quick run (reduced sizes, one round)" if args.quick else "# Benchmark results"
    )
    run = f"- {'quick' if args.quick else 'full'} run of {len(names)} benchmarks: {took / 60:.1f} min\n"
    kept = kept_sections(output, {"Targets", *names})
    output.parent.mkdir(parents=True, exist_ok=True)
    output.write_text("\n".join([f"{title}\n\n{machine_summary()}{run}", summary, *sections, *kept]))
    print(f"wrote {output} ({took / 60:.1f} min)", file=sys.stderr)


if __name__ == "__main__":
    main()
