"""Benchmark: `GestureDataModule.setup()` on a cold against a warm feature cache, and feature-extraction speed.

On the embedded demo dataset (4 minutes of training speech, seed 0, built in a temporary folder),
with the demo config's data settings (`+experiment=demo`): cold = an empty cache folder, so every
recording's audio features and pose features are computed and cached; warm = a new DataModule on the
same cache (first and best of a few), which should only read the cache (target: warm <= 2% of cold). Feature
extraction (`extract_audio_features`) is timed over every demo WAV after one warm-up call, so the
numba compile (or numba cache load) of librosa is reported apart from the seconds per hour of audio.
When warm setup misses its target, it is profiled and the notes name what dominates. The cost a warm
start avoids by remembering input-file digests per (size, mtime, ctime, inode) is measured too:
hashing every input file's bytes (`FileDigests` with an empty index), against the warm setup.
Run as `python -m experiments.bench_data`.
"""

from __future__ import annotations

import cProfile
import io
import pstats
import tempfile
import time
from pathlib import Path

import hydra
import soundfile
from omegaconf import DictConfig

from experiments.configs import build_demo_dataset, demo_data_config
from experiments.targets import BenchReport, Target
from gesture.audio import extract_audio_features
from gesture.data.datamodule import GestureDataModule
from gesture.data.digests import FileDigests

DEMO_MINUTES = 4.0
WARM_REPEATS = 3
QUICK = {"minutes": 1.0, "warm_repeats": 1}
"""`main`'s sizes in `make bench-quick`."""
WARM_TARGET = 0.02
"""Warm setup should take at most this fraction of the cold setup's wall time (issue 3)."""
PROFILE_ROWS = 5


def timed_setup(cfg: DictConfig) -> float:
    """Wall seconds of `setup("fit")` on a new DataModule built from `cfg`."""
    datamodule: GestureDataModule = hydra.utils.instantiate(cfg)
    start = time.perf_counter()
    datamodule.setup("fit")
    return time.perf_counter() - start


def profile_summary(cfg: DictConfig) -> str:
    """The functions with the most own time in one warm `setup("fit")`, as `name (seconds)` text."""
    datamodule: GestureDataModule = hydra.utils.instantiate(cfg)
    profiler = cProfile.Profile()
    profiler.runcall(datamodule.setup, "fit")
    stats = pstats.Stats(profiler, stream=io.StringIO())
    rows = sorted(stats.stats.items(), key=lambda item: item[1][2], reverse=True)[:PROFILE_ROWS]
    total = stats.total_tt
    parts = [f"{_where(file, line, name)} {own:.3f} s" for (file, line, name), (_, _, own, _, _) in rows]
    return f"profile of one warm setup ({total:.3f} s), most own time: " + "; ".join(parts)


def _where(file: str, line: int, name: str) -> str:
    """`file.py:line name` of a profiled function, or just the name of a built-in."""
    return name if file == "~" else f"{Path(file).name}:{line} {name}"


def feature_timings(wavs: list[Path], cfg: DictConfig) -> tuple[float, float]:
    """`(first call s, steady s)`: one warm-up `extract_audio_features` call on `wavs[0]` (numba
    compile or cache load included), then the wall seconds of extracting every file in `wavs`."""
    settings = {"fps": int(cfg.fps), **dict(cfg.audio)}
    start = time.perf_counter()
    extract_audio_features(wavs[0], **settings)
    first = time.perf_counter() - start
    start = time.perf_counter()
    for wav in wavs:
        extract_audio_features(wav, **settings)
    return first, time.perf_counter() - start


def hashing_every_file(root: Path, index_dir: Path) -> float:
    """Wall seconds of content digests of every file under the dataset `root`, none remembered."""
    index_dir.mkdir()
    digests = FileDigests(index_dir)
    start = time.perf_counter()
    for path in sorted(p for p in root.rglob("*") if p.is_file()):
        digests.digest(path)
    return time.perf_counter() - start


def main(minutes: float = DEMO_MINUTES, warm_repeats: int = WARM_REPEATS) -> BenchReport:
    """Run the measurement (a demo dataset of `minutes`, `warm_repeats` warm setups); a Markdown
    table of cold/warm setup and feature-extraction wall times."""
    with tempfile.TemporaryDirectory(prefix="bench-data-") as folder:
        tmp = Path(folder)
        start = time.perf_counter()
        root = build_demo_dataset(tmp / "demo", minutes)
        build = time.perf_counter() - start
        cfg = demo_data_config(root, tmp / "cache")
        wavs = sorted(root.glob("*/wav/*.wav"))
        hours = sum(soundfile.info(wav).duration for wav in wavs) / 3600
        first_call, extraction = feature_timings(wavs, cfg)
        cold = timed_setup(cfg)
        warm = [timed_setup(cfg) for _ in range(warm_repeats)]
        ratio = warm[0] / cold
        hashing = hashing_every_file(root, tmp / "no_index")
        notes = [
            f"Demo dataset: {len(wavs)} recordings, {hours * 60:.1f} min of audio in all splits "
            f"(built in {build:.1f} s). Audio features: fps {cfg.fps}, {dict(cfg.audio)}.",
            f"Feature extraction was warmed up before the cold setup, so cold excludes the numba compile "
            f"(first call {first_call:.2f} s).",
        ]
        if ratio > WARM_TARGET:
            notes.append(profile_summary(cfg))
    verdict = "met" if ratio <= WARM_TARGET else "MISSED"
    rows = [
        ("setup(), cold cache (features computed and cached)", f"{cold:.3f} s"),
        ("setup(), warm cache (a new DataModule, first time)", f"{warm[0]:.3f} s"),
        (f"setup(), warm cache (best of {warm_repeats} new DataModules)", f"{min(warm):.3f} s"),
        ("first warm / cold", f"{ratio:.2%} (target <= {WARM_TARGET:.0%}: {verdict})"),
        (
            "hashing every input file's bytes (what a warm start would add without the digest index)",
            f"{hashing:.3f} s ({hashing / min(warm):.1f}x the best warm setup)",
        ),
        (
            "extract_audio_features, first call (numba compile or cache load, lazy imports)",
            f"{first_call:.2f} s",
        ),
        (f"extract_audio_features over {len(wavs)} WAVs after warm-up", f"{extraction:.2f} s"),
        ("feature extraction per hour of audio", f"{extraction / hours:.1f} s/h"),
    ]
    lines = ["| measurement | value |", "|---|---|"]
    lines += [f"| {name} | {value} |" for name, value in rows]
    limit = "" if ratio <= WARM_TARGET else notes[-1]
    target = Target("warm setup() / cold setup()", ratio, WARM_TARGET, "{:.2%}", limit=limit)
    return BenchReport("\n".join(lines + [""] + [f"- {note}" for note in notes]), [target])


if __name__ == "__main__":
    print(main())
