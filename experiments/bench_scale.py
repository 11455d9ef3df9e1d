"""Benchmark: the data pipeline's time and memory against the amount of training audio, projected to GENEA 2022's 18 hours.

Demo datasets (`python -m gesture.synthetic output=OUT minutes=M seed=0`) of `SIZES_MIN` minutes of
training audio (modest sizes: the benchmark machine has 2 cores, often shared), with the GENEA 2022
data settings (`+experiment=genea22`). Each measurement runs in a fresh process and times only the
data calls: cold = `setup("fit")` (`prepare_data` first) on an empty cache (features computed by
`data.cache_workers` processes, one per core; the fastest of `COLD_RUNS`, and its CPU seconds,
which other jobs on the cores do not change), warm = the same on the filled cache, epoch = a warm
setup, then one epoch of the train loader with `data.num_workers=2`. Memory is read from /proc every
`SAMPLE_S` seconds over the process and its children (caching and loader workers): peak RSS of the
largest process (which counts the cache pages it maps), and the peak private memory of all of them
(anonymous PSS summed: pages a fork shares count once). Each quantity gets a least-squares line in
the hours of training audio, projected to 18 hours beside the goals. Those datasets are of 1-minute
recordings; a caching worker holds one recording at a time, so cold memory grows with recording
length instead: one more cold run, on recordings of `LONG_RECORDING_MIN` minutes (GENEA 2022's
longest), gives the peak per worker, and times the workers (one per core) give the machine's.
The DDP rows are computed, not measured with N ranks: the ranks of a node map one cache, so by
this model N ranks hold N x one rank's private memory (measured: the epoch's, which covers the data
pipeline only, no model, optimizer or activations) and the cache (measured: its size) once;
counting the cache the ratio is `(4 private + cache) / (private + cache)`, beyond it `4 private /
private`, 4 whatever the sizes.
Run as `python -m experiments.bench_scale` (or `python -m experiments.run_benchmarks scale`).
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from experiments.targets import BenchReport, Target

REPO = Path(__file__).resolve().parents[1]
SIZES_MIN = (5.0, 10.0, 20.0)
LONG_RECORDING_MIN = 9.0
DEMO_SEED = 0
GENEA_HOURS = 18.0
SAMPLE_S = 0.05
DDP_RANKS = 4
GOAL_RSS_GB = 3.0
GOAL_DDP_RATIO = 1.5
GOAL_WARM_S = 10.0
GOAL_COLD_S = 360.0
PHASES = ("cold", "warm", "epoch")
COLD_RUNS = 3
"""Cold setups per size (each on an empty cache): the fastest counts, the others' time went to other
jobs on the shared cores; memory peaks are the highest of them."""
QUICK = {"sizes_min": (1.0, 2.0), "long_recording_min": 2.0, "cold_runs": 1}
"""`main`'s sizes in `make bench-quick`."""


def data_config(root: Path, cache: Path, loader_workers: int):
    """The GENEA 2022 experiment's data settings on the dataset at `root`."""
    from gesture.config import compose_config

    cfg = compose_config(
        "train",
        ["+experiment=genea22", f"data.root={root}", f"data.cache_dir={cache}",
         f"data.num_workers={loader_workers}", "paths.output_dir=unused"],
    )  # fmt: skip
    return cfg.data


def measure(phase: str, root: Path, cache: Path) -> dict:
    """In the measured process: seconds of the data calls of `phase`."""
    import hydra

    datamodule = hydra.utils.instantiate(data_config(root, cache, 2 if phase == "epoch" else 0))
    start, cpu_start = time.perf_counter(), cpu_seconds()
    datamodule.setup("fit")  # without a Trainer, it prepares the data first
    result = {"setup_s": time.perf_counter() - start, "setup_cpu_s": cpu_seconds() - cpu_start}
    if phase == "epoch":
        start = time.perf_counter()
        batches = sum(1 for _ in datamodule.train_dataloader())
        result |= {"epoch_s": time.perf_counter() - start, "batches": batches}
    return result


def cpu_seconds() -> float:
    """CPU seconds (user + system) of this process and of its children that have ended (the caching
    workers, once setup has joined them)."""
    own, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def process_tree(pid: int) -> list[int]:
    """`pid` and its descendants (from /proc/PID/task/*/children)."""
    found, pending = [], [pid]
    while pending:
        current = pending.pop()
        found.append(current)
        for children in Path(f"/proc/{current}/task").glob("*/children"):
            try:
                pending += [int(child) for child in children.read_text().split()]
            except OSError:
                continue
    return found


def memory_kb(pid: int) -> tuple[int, int]:
    """(RSS, anonymous PSS) of one process in KiB, (0, 0) once it is gone."""
    values = {}
    try:
        for line in Path(f"/proc/{pid}/smaps_rollup").read_text().splitlines()[1:]:
            name, amount = line.split(":", 1)
            values[name] = int(amount.split()[0])
    except (OSError, ValueError):
        return 0, 0
    return values.get("Rss", 0), values.get("Pss_Anon", 0)


@dataclass
class Measurement:
    """One phase at one size: seconds (setup, epoch, setup's CPU) and peaks in GB."""

    setup_s: float
    peak_rss_gb: float
    peak_private_gb: float
    epoch_s: float = 0.0
    setup_cpu_s: float = 0.0


def run_phase(phase: str, root: Path, cache: Path, fresh: bool = False) -> Measurement:
    """Run `phase` in a fresh process, sampling its process tree's memory until it exits; `fresh`:
    on an empty cache (the folder is deleted first)."""
    if fresh:
        shutil.rmtree(cache, ignore_errors=True)
    command = [sys.executable, "-m", "experiments.bench_scale", "--measure", phase, str(root), str(cache)]
    process = subprocess.Popen(
        command, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True
    )
    peak_rss = peak_private = 0
    while process.poll() is None:
        samples = [memory_kb(pid) for pid in process_tree(process.pid)]
        peak_rss = max(peak_rss, max(rss for rss, _ in samples))
        peak_private = max(peak_private, sum(private for _, private in samples))
        time.sleep(SAMPLE_S)
    output = process.stdout.read()
    if process.returncode != 0:
        raise RuntimeError(f"bench_scale {phase} on {root} failed (exit {process.returncode})")
    result = json.loads(output.strip().splitlines()[-1])
    gb = 1024**2
    return Measurement(
        result["setup_s"], peak_rss / gb, peak_private / gb, result.get("epoch_s", 0.0), result["setup_cpu_s"]
    )


def fastest(runs: list[Measurement]) -> Measurement:
    """The fastest run's times and the highest memory peaks of all `runs`."""
    best = min(runs, key=lambda m: m.setup_s)
    peak_rss, peak_private = max(m.peak_rss_gb for m in runs), max(m.peak_private_gb for m in runs)
    return Measurement(best.setup_s, peak_rss, peak_private, best.epoch_s, min(m.setup_cpu_s for m in runs))


def folder_gb(folder: Path) -> float:
    return sum(path.stat().st_size for path in folder.rglob("*") if path.is_file()) / 1024**3


def training_hours(root: Path) -> float:
    """Hours of training audio in the dataset's trn split."""
    import soundfile

    return sum(soundfile.info(wav).duration for wav in (root / "trn" / "wav").glob("*.wav")) / 3600


def projected(hours: list[float], values: list[float]) -> tuple[float, float]:
    """(slope per hour, value at GENEA_HOURS) of the least-squares line through the points."""
    slope, intercept = np.polyfit(hours, values, 1)
    return float(slope), float(intercept + slope * GENEA_HOURS)


def build_demo(root: Path, *settings: str) -> None:
    subprocess.run(
        [sys.executable, "-m", "gesture.synthetic", f"output={root}", f"seed={DEMO_SEED}", *settings],
        cwd=REPO, check=True, capture_output=True,
    )  # fmt: skip


def main(
    sizes_min: tuple[float, ...] = SIZES_MIN,
    long_recording_min: float = LONG_RECORDING_MIN,
    cold_runs: int = COLD_RUNS,
) -> BenchReport:
    """Measure demo datasets of `sizes_min` minutes of training audio (at least two: the lines need
    them), cold runs on recordings of `long_recording_min`, the fastest of `cold_runs` cold setups."""
    rows: dict[str, list[float]] = {}
    hours: list[float] = []
    load_before = os.getloadavg()[0]
    with tempfile.TemporaryDirectory(prefix="bench_scale_") as scratch:
        long_root = Path(scratch) / "demo_long"
        build_demo(long_root, f"minutes={long_recording_min}", f"recording_minutes={long_recording_min}",
                   "eval_recordings=1")  # fmt: skip
        long = run_phase("cold", long_root, Path(scratch) / "cache_long")
        for minutes in sizes_min:
            root, cache = Path(scratch) / f"demo_{minutes:g}", Path(scratch) / f"cache_{minutes:g}"
            build_demo(root, f"minutes={minutes}")
            hours.append(training_hours(root))
            colds = [run_phase("cold", root, cache, fresh=True) for _ in range(cold_runs)]
            measured = {"cold": fastest(colds)} | {
                phase: run_phase(phase, root, cache) for phase in PHASES[1:]
            }
            for phase, m in measured.items():
                rows.setdefault(f"{phase} setup (s)", []).append(m.setup_s)
                rows.setdefault(f"{phase}: peak RSS of one process (GB)", []).append(m.peak_rss_gb)
                rows.setdefault(f"{phase}: peak private memory, all processes (GB)", []).append(
                    m.peak_private_gb
                )
            rows.setdefault("epoch of the train loader, num_workers=2 (s)", []).append(
                measured["epoch"].epoch_s
            )
            rows.setdefault("cold setup, CPU of all processes (s)", []).append(measured["cold"].setup_cpu_s)
            rows.setdefault("cache size (GB)", []).append(folder_gb(cache))
    fits = {name: projected(hours, values) for name, values in rows.items()}
    header = "| quantity | " + " | ".join(f"{h * 60:.1f} min" for h in hours) + " | per hour | at 18 h |"
    lines = [header, "|---|" + "---|" * (len(hours) + 2)]
    for name, values in rows.items():
        slope, at_genea = fits[name]
        lines.append(
            f"| {name} | " + " | ".join(f"{v:.3g}" for v in values) + f" | {slope:.3g} | {at_genea:.3g} |"
        )
    short = (rows["cold setup (s)"][0], rows["cold: peak RSS of one process (GB)"][0],
             rows["cold: peak private memory, all processes (GB)"][0])  # fmt: skip
    lines += [
        "",
        f"Cold setup against recording length (3 recordings of {long_recording_min:g} minutes: trn, val, tst; "
        f"{available_workers()} caching workers):",
        "",
        "| recordings | cold setup (s) | cold: peak RSS of one process (GB) | cold: peak private memory, all processes (GB) |",
        "|---|---|---|---|",
        f"| 1 minute ({sizes_min[0]:g} min of training audio) | {short[0]:.3g} | {short[1]:.3g} | {short[2]:.3g} |",
        f"| {long_recording_min:g} minutes | {long.setup_s:.3g} | {long.peak_rss_gb:.3g} | {long.peak_private_gb:.3g} |",
        "",
        f"(run {datetime.date.today().isoformat()} on {os.cpu_count()} cores, 1-minute load average "
        f"{load_before:.1f} before and {os.getloadavg()[0]:.1f} after; OMP_NUM_THREADS="
        f"{os.environ.get('OMP_NUM_THREADS', 'unset')}; `python -m experiments.run_benchmarks scale`)",
    ]  # fmt: skip
    return BenchReport("\n".join(lines), targets(fits, long, short[1], long_recording_min))


def available_workers() -> int:
    """The caching workers of a cold setup: `data.cache_workers`, one per core by default."""
    from gesture.data.cache import available_cores

    return available_cores()


def targets(
    fits: dict[str, tuple[float, float]], long: Measurement, short_rss_gb: float, long_minutes: float
) -> list[Target]:
    """The goals against the projections to 18 hours, and the cold run on recordings of
    `long_minutes` (`long`; `short_rss_gb`: the same peak on 1-minute recordings)."""
    at = {name: value for name, (_, value) in fits.items()}
    slope = {name: value for name, (value, _) in fits.items()}
    private, cache = at["epoch: peak private memory, all processes (GB)"], at["cache size (GB)"]
    ddp = (DDP_RANKS * private + cache) / (private + cache)
    workers = available_workers()
    ddp_model = (
        f"computed, not measured with {DDP_RANKS} ranks: {private:.2f} GB private memory per rank (interpreter, "
        "torch, loader workers: the data pipeline only, no model, optimizer or activations)"
    )
    cold_rate, cold_cpu = slope["cold setup (s)"], slope["cold setup, CPU of all processes (s)"]
    rss_note = (
        "RSS counts the mapped cache pages a process touched; they are page cache, shared and reclaimable"
    )
    return [
        Target("18 h projected: peak RSS of one process, cold setup (GB)", at["cold: peak RSS of one process (GB)"],
               GOAL_RSS_GB, "{:.2f}", limit=rss_note),
        Target("18 h projected: peak RSS of one process, warm setup (GB)", at["warm: peak RSS of one process (GB)"],
               GOAL_RSS_GB, "{:.2f}", limit=rss_note),
        Target(f"cold: peak RSS of one process, {long_minutes:g}-minute recordings (GB)", long.peak_rss_gb,
               GOAL_RSS_GB, "{:.2f}",
               limit=f"a caching worker holds one recording's audio, features and motion at once: {short_rss_gb:.2f} GB "
                     f"at 1-minute recordings; x {workers} workers (one per core) = {workers * long.peak_rss_gb:.2f} GB "
                     f"on this machine (measured, all processes: {long.peak_private_gb:.2f} GB private)"),
        Target(f"18 h projected: {DDP_RANKS} DDP ranks' memory / one rank's, counting the shared cache", ddp,
               GOAL_DDP_RATIO, "{:.2f}", limit=f"{ddp_model}, against a {cache:.2f} GB cache mapped once"),
        Target(f"18 h projected: {DDP_RANKS} DDP ranks' memory / one rank's, beyond the shared cache", float(DDP_RANKS),
               GOAL_DDP_RATIO, "{:.2f}",
               limit=f"{ddp_model}: each rank holds its own, so {DDP_RANKS} ranks hold {DDP_RANKS}x; the cache is "
                     "the only part they share"),
        Target("18 h projected: warm setup (s)", at["warm setup (s)"], GOAL_WARM_S, "{:.1f}",
               limit=f"{slope['warm setup (s)']:.2f} s per hour of audio: scanning, keying and segmenting every recording"),
        Target("18 h projected: cold caching (s)", at["cold setup (s)"], GOAL_COLD_S, "{:.0f}",
               limit=f"{cold_rate:.0f} s per hour of audio on the cores' caching workers, {cold_cpu:.0f} CPU s "
                     f"({cold_cpu / workers:.0f} s on {workers} idle cores): BVH number parsing, MFCCs and "
                     "resampling, pose features per recording"),
    ]  # fmt: skip


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument(
        "--measure", nargs=3, metavar=("PHASE", "ROOT", "CACHE"), help="(internal) one measurement"
    )
    args = parser.parse_args()
    if args.measure:
        phase, root, cache = args.measure
        print(json.dumps(measure(phase, Path(root), Path(cache))))
    else:
        print(main())
