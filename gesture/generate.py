"""`python -m gesture.generate checkpoint=PATH input=WAV_OR_DIR output=DIR`: speech -> BVH files.

Composes `conf/generate.yaml`, loads the checkpoint, writes one BVH per audio file and, with
`render=true`, a stick-figure video and contact sheet beside the first (or every) BVH.
"""

from __future__ import annotations

import logging
import math
import os
import time
from pathlib import Path

import torch
from omegaconf import DictConfig

from gesture.character.outputs import check_map_needs_target, motion_writer, parse_formats
from gesture.cli import command
from gesture.errors import InputError
from gesture.generation_files import GenerationFailures, audio_inputs, generate_files
from gesture.generator import load_generator

log = logging.getLogger(__name__)

CGROUP_CPU_MAX = Path("/sys/fs/cgroup/cpu.max")


def cgroup_core_quota(path: Path) -> float | None:
    """The cgroup v2 CPU quota in cores of a cpu.max file (`quota period`), None when unlimited or unreadable."""
    try:
        quota, period = path.read_text().split()[:2]
        return None if quota == "max" else int(quota) / int(period)
    except (OSError, ValueError):
        return None


def usable_cores() -> int:
    """Cores this process may run on: its CPU affinity set (taskset, cpusets) where the platform
    reports one, else every core of the machine; at most its cgroup CPU quota, rounded up."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
    quota = cgroup_core_quota(CGROUP_CPU_MAX)
    return cores if quota is None else max(1, min(cores, math.ceil(quota)))


def idle_cores(sample_s: float) -> float:
    """Cores left idle over the next `sample_s` seconds (the machine's idle fraction from
    /proc/stat), at most the cores this process may use; all of those where it cannot be read."""
    cores = usable_cores()

    def busy_and_total() -> tuple[int, int]:
        fields = [int(v) for v in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:]]
        idle = fields[3] + (fields[4] if len(fields) > 4 else 0)  # idle + iowait
        return sum(fields) - idle, sum(fields)

    try:
        busy_before, total_before = busy_and_total()
        time.sleep(sample_s)
        busy_after, total_after = busy_and_total()
    except (OSError, ValueError, IndexError):
        return float(cores)
    elapsed = max(total_after - total_before, 1)
    idle = (os.cpu_count() or cores) * (1.0 - (busy_after - busy_before) / elapsed)
    return min(float(cores), idle)


def decoding_threads(threads: int | str | None, sample_s: float) -> int | None:
    """Torch threads for decoding: `threads` when a number, None (torch's default) for null, and for
    `idle` the cores idle right now, rounded, at least 1. Each frame is a chain of small products
    at which threads wait for each other, so a thread on a busy core slows every frame."""
    if threads is None or isinstance(threads, int):
        return threads
    if threads != "idle":
        raise InputError(f"threads: a number, null or idle, got {threads!r}")
    return max(1, round(idle_cores(sample_s)))


def generate(cfg: DictConfig) -> list[Path]:
    """Generate the files `cfg` describes (each of `cfg.format` per input); returns every file
    written (input order, then format order).

    Files that cannot be read are skipped: the others are written (and rendered), then the
    `GenerationFailures` error naming the skipped ones is raised.
    """
    check_map_needs_target(cfg)
    if cfg.render and "bvh" not in parse_formats(cfg.format):
        raise InputError(
            f"render=true draws the BVH files: format={cfg.format} writes none (use format=[bvh,glb])"
        )
    torch.manual_seed(cfg.seed)
    threads = decoding_threads(cfg.threads, cfg.threads_idle_sample_s)
    if threads is not None:
        torch.set_num_threads(threads)
        log.info("decoding on %d torch thread(s) (threads=%s)", threads, cfg.threads)
    generator = load_generator(
        cfg.checkpoint,
        device=cfg.device,
        smoothing_sigma=cfg.smoothing_sigma,
        decoder_weights=cfg.decoder_weights,
        cuda_graph_frames=cfg.cuda_graph_frames,
    )
    inputs = audio_inputs(cfg.input, cfg.extensions)
    writer = motion_writer(cfg, generator.template.skeleton)  # on the user's skeleton: docs/character.md
    files: dict[Path, list[Path]] = {}

    def write(motion, path: Path) -> Path:
        """Every format's file; the BVH one stands for them (it is what render=true draws)."""
        written_now = writer(motion, path)
        primary = next((f for f in written_now if f.suffix == ".bvh"), written_now[0])
        files[primary] = written_now
        return primary

    try:
        written = generate_files(
            generator, inputs, Path(cfg.output), cfg.batch_size, progress=cfg.progress, write=write
        )
    except GenerationFailures as failures:
        render_outputs(cfg, failures.written, inputs)
        raise
    render_outputs(cfg, written, inputs)
    every = [f for primary in written for f in files[primary]]
    print(
        f"wrote {len(written)} {'+'.join(writer.formats).upper()} file(s) to {cfg.output}: "
        + ", ".join(f.name for f in every)
    )
    return every


def render_outputs(cfg: DictConfig, written: list[Path], inputs: list[Path]) -> None:
    """With `cfg.render`, write NAME.mp4 (with its speech) and NAME.png beside the first written
    NAME.bvh, or beside each with `cfg.render_all`; natural motion from `cfg.natural` when present."""
    if not cfg.render or not written:
        return
    from gesture.motion import read_bvh
    from gesture.render import render_contact_sheet, render_video  # matplotlib only when rendering

    audio = {path.stem: path for path in inputs}
    for bvh in written if cfg.render_all else written[:1]:
        natural_path = Path(cfg.natural) / bvh.name if cfg.natural else None
        natural = read_bvh(natural_path) if natural_path is not None and natural_path.is_file() else None
        motion = read_bvh(bvh)
        render_video(motion, audio[bvh.stem], bvh.with_suffix(".mp4"), natural)
        render_contact_sheet(motion, bvh.with_suffix(".png"), cfg.contact_sheet.frames)
        log.info("rendered %s", bvh.with_suffix(".mp4"))


main = command("generate")(generate)


if __name__ == "__main__":
    main()
