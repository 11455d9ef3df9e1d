"""How many streams this machine steps in real time: a probe at the server's start-up (docs/streaming.md,
Capacity).

A tick steps every stream's new frames together, one batched decoder step per frame
(`StreamScheduler._decode`), plus per-stream work outside the decoder (features, encoder, BVH
values). The probe times both on the loaded model: the decoder's step at batch sizes 1, 2, 4, 8, ...
up to `max_connections` (after a warm-up, the median of a few repetitions each), and one real
stream's tick minus its decoder step. N streams keep real time when the decoder's step at N (the
next size probed at or above N) plus N times the per-stream work fits within `capacity_margin` of
a frame's time (1 / fps) at every count up to N. The decoder's speed depends on the CPU class: on a
2-core AVX2 EPYC, MKL's path for the step's column-block products at batch 2-12 is several times
slower per product than at batch 1, so float32 serves fewer streams there than on an AVX-512 Xeon,
and int8 decoder weights (`Int8FrameStepper`) more; the start-up line says which, with int8's
accuracy cost (`INT8_COST`).
"""

from __future__ import annotations

import logging
import platform
import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from gesture.decoding.build import build_stepper
from gesture.decoding.float_step import FrameStepper
from gesture.decoding.int8_step import Int8FrameStepper, full_range_is_exact, int8_engine_available
from gesture.streaming.model import StreamingModel
from gesture.streaming.scheduler import StreamScheduler
from gesture.streaming.settings import ServeSettings

log = logging.getLogger(__name__)
INT8_COST = {
    8: "3.8% of the feature spread, at most 0.11 cm of joint position",
    7: "6.6% of the feature spread, at most 0.25 cm of joint position",
}
"""int8 decoding's difference from float32 on a `make demo` model's output, by activation bits
(`experiments/compare_decoding.py`, as docs/generation.md and experiments/RESULTS.md report it)."""
PROBE_AMPLITUDE = 0.01
"""The probe stream's audio: Gaussian noise of this standard deviation (full scale 1.0)."""


def cpu_class() -> str:
    """This CPU in words for a log or results line: its model name, its widest vector class
    ("AVX-512", "AVX2 only" or "no AVX2") and whether it has VNNI instructions (AVX-512 VNNI or
    AVX-VNNI); from /proc/cpuinfo, else (not Linux) PyTorch's dispatch capability."""
    cpuinfo = Path("/proc/cpuinfo")
    text = cpuinfo.read_text() if cpuinfo.exists() else ""
    lines = text.splitlines()
    name = next((line.split(":", 1)[1].strip() for line in lines if line.startswith("model name")), "")
    flags = next((set(line.split(":", 1)[1].split()) for line in lines if line.startswith("flags")), None)
    if flags is None:
        return f"{name or platform.processor() or 'unknown CPU'}, {torch.backends.cpu.get_cpu_capability()}"
    vectors = "AVX-512" if "avx512f" in flags else "AVX2 only" if "avx2" in flags else "no AVX2"
    vnni = "VNNI" if flags & {"avx512_vnni", "avx_vnni"} else "no VNNI"
    return f"{name or 'unknown CPU'}, {vectors}, {vnni}"


@dataclass(frozen=True)
class Capacity:
    """One precision's probe: the median decoder step in ms by batch size probed (`step_ms`), the
    tick's work outside the decoder (`outside`), a frame's ms and the share of it a tick may take
    (`margin`); `cut_short` when the probe's time ran out before a size failed."""

    weights: str
    step_ms: dict[int, float]
    outside: Outside
    frame_ms: float
    margin: float
    cut_short: bool

    def tick_ms(self, streams: int) -> float:
        """A tick's estimated ms for one frame of `streams` streams: the decoder's step at the
        smallest probed batch size of at least `streams`, plus the work outside the decoder."""
        size = min(size for size in self.step_ms if size >= streams)
        return self.step_ms[size] + self.outside.ms(streams)

    @property
    def streams(self) -> int:
        """The most streams N such that every count up to N fits a tick within `margin` of a
        frame (0: not even one; at most the largest size probed)."""
        count = 0
        while count < max(self.step_ms) and self.tick_ms(count + 1) <= self.margin * self.frame_ms:
            count += 1
        return count

    @property
    def steps(self) -> str:
        """The decoder's step by batch size, e.g. "decoder step ms by streams 1: 11.0, 2: 25.3"."""
        cut = ", probe stopped at capacity_probe_s" if self.cut_short else ""
        return (
            "decoder step ms by streams "
            + ", ".join(f"{n}: {ms:.1f}" for n, ms in self.step_ms.items())
            + cut
        )

    def summary(self) -> str:
        """The measurements behind `streams`, for the start-up line."""
        return (
            f"{self.steps}, plus outside the decoder {self.outside.ms(1):.1f} ms at 1 stream and "
            f"{self.outside.per_stream_ms:.1f} ms per further one, within {self.margin:.0%} of each "
            f"{self.frame_ms:.1f} ms frame"
        )


def batch_sizes(most: int) -> list[int]:
    """1, 2, 4, 8, ... below `most`, then `most` itself."""
    sizes = [1]
    while sizes[-1] * 2 < most:
        sizes.append(sizes[-1] * 2)
    return sizes + ([most] if most > 1 else [])


def median_ms(run: Callable[[], object], warmup: int, repeats: int) -> float:
    """`run()` called `warmup` times, then the median ms of `repeats` further calls."""
    for _ in range(warmup):
        run()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        run()
        times.append((time.perf_counter() - start) * 1e3)
    return statistics.median(times)


@torch.inference_mode()
def step_ms(stepper: FrameStepper, batch: int, like: torch.Tensor, settings: ServeSettings) -> float:
    """The median ms of one decoder step of `batch` streams (random poses and gates, zero state)."""
    pose = torch.randn(batch, stepper.pose_dim, dtype=like.dtype, device=like.device)
    gates = torch.randn(batch, 4 * stepper.hidden_size, dtype=like.dtype, device=like.device)
    state = stepper.initial_state(batch, like)
    return median_ms(
        lambda: stepper.step(pose, gates, state), settings.capacity_warmup, settings.capacity_repeats
    )


@dataclass(frozen=True)
class Outside:
    """A tick's ms outside the decoder's steps (features, encoder, BVH values, Python) for one frame
    of N streams, as a line through two measured counts: `fixed_ms + per_stream_ms * N`."""

    fixed_ms: float
    per_stream_ms: float

    def ms(self, streams: int) -> float:
        return max(0.0, self.fixed_ms + self.per_stream_ms * streams)


@torch.inference_mode()
def outside_ms(model: StreamingModel, settings: ServeSettings) -> Outside:
    """`Outside` from real ticks of `capacity_tick_streams` streams of noise and of one, a frame's
    audio per stream and tick (after the look-ahead's ticks, which give no frames), each minus
    the decoder's step at its batch size. The streams skip the pre-roll before their first frame."""
    scheduler = StreamScheduler(model)
    many = settings.capacity_tick_streams
    streams = [scheduler.open() for _ in range(many)]
    for stream in streams:
        scheduler.streams[stream].frames_out = 1  # no pre-roll: a stream's once, not a tick's work
    samples = round(model.sample_rate / model.fps)
    noise = np.random.default_rng(0).standard_normal(samples).astype(np.float32) * PROBE_AMPLITUDE
    for _ in range(round(model.algorithmic_latency_s * model.fps) + 1):
        scheduler.step(dict.fromkeys(streams, noise))
    like = model.generator.audio_mean
    tick = {
        n: median_ms(lambda n=n: scheduler.step(dict.fromkeys(streams[:n], noise)), settings.capacity_warmup,
                     settings.capacity_repeats) - step_ms(model.stepper, n, like, settings)
        for n in (1, many)
    }  # fmt: skip
    per_stream = (tick[many] - tick[1]) / (many - 1)
    return Outside(tick[1] - per_stream, per_stream)


def probe(
    model: StreamingModel,
    stepper: FrameStepper,
    weights: str,
    outside: Outside,
    settings: ServeSettings,
    seconds: float,
) -> Capacity:
    """`stepper`'s `Capacity` (named `weights`) with `outside` the work outside the decoder:
    batch sizes up to `max_connections`, until one does not keep real time or `seconds` have passed."""
    deadline = time.perf_counter() + seconds
    frame_ms = 1e3 / model.fps
    steps: dict[int, float] = {}
    for size in batch_sizes(settings.max_connections):
        if steps and time.perf_counter() > deadline:
            return Capacity(weights, steps, outside, frame_ms, settings.capacity_margin, cut_short=True)
        steps[size] = step_ms(stepper, size, model.generator.audio_mean, settings)
        if steps[size] + outside.ms(size) > settings.capacity_margin * frame_ms:
            break
    return Capacity(weights, steps, outside, frame_ms, settings.capacity_margin, cut_short=False)


def capacities(model: StreamingModel, settings: ServeSettings) -> list[Capacity]:
    """The serving precision's `Capacity`, then int8's where the server serves float32 and int8
    runs here (a CPU model with a quantized engine), within about `capacity_probe_s` in all."""
    start = time.perf_counter()
    weights = "int8" if isinstance(model.stepper, Int8FrameStepper) else "float32"
    steppers = {weights: model.stepper}
    if weights == "float32" and model.generator.audio_mean.device.type == "cpu" and int8_engine_available():
        steppers["int8"] = build_stepper(model.generator.net.decoder, "int8")
    outside = outside_ms(model, settings)
    share = (settings.capacity_probe_s - (time.perf_counter() - start)) / len(steppers)
    return [probe(model, stepper, name, outside, settings, share) for name, stepper in steppers.items()]


def streams_phrase(capacity: Capacity, weights: bool = True) -> str:
    """ "about N float32 streams" ("all N" when every size probed kept real time, "at least N" when
    they did but the probe's time ran out first: a lower bound; without the precision unless
    `weights`)."""
    n = capacity.streams
    every = n == max(capacity.step_ms)
    bound = "at least" if every and capacity.cut_short else "all" if every else "about"
    kind = f" {capacity.weights}" if weights else ""
    return f"{bound} {n}{kind} stream{'s' if n != 1 else ''}"


def int8_cost() -> str:
    """int8's accuracy cost with the activation bits this CPU's int8 kernel takes (`full_range_is_exact`)."""
    bits = 8 if full_range_is_exact() else 7
    return f"{INT8_COST[bits]} with the {bits}-bit activations of this CPU"


def capacity_line(measured: list[Capacity], settings: ServeSettings) -> tuple[int, str]:
    """The start-up line (and its log level): the serving precision's real-time streams and the
    measurements, int8's count beside float32's, and, where float32 serves fewer than
    `int8_advice_below` streams and int8 more, the advice to serve `decoder_weights=int8` with
    its accuracy cost."""
    served = measured[0]
    line = f"capacity: {streams_phrase(served)} in real time on this CPU ({cpu_class()}; {served.summary()})"
    if served.weights == "int8":
        return logging.INFO, f"{line}; int8's accuracy cost against float32: {int8_cost()}"
    if len(measured) == 1:
        return logging.INFO, line
    int8 = measured[1]
    if served.streams < settings.int8_advice_below and int8.streams > served.streams:
        return logging.WARNING, (
            f"{line}; fewer than int8_advice_below={settings.int8_advice_below}: int8 decoder weights "
            f"serve {streams_phrase(int8, weights=False)} ({int8.steps}); serve decoder_weights=int8 for "
            f"more (its accuracy cost against float32: {int8_cost()})"
        )
    return logging.INFO, (
        f"{line}; int8 decoder weights (decoder_weights=int8) would serve {streams_phrase(int8, weights=False)}"
    )


def log_capacity(model: StreamingModel, settings: ServeSettings) -> list[Capacity]:
    """Probe (`capacities`) and log the start-up line (a warning when it advises int8); nothing
    when `capacity_probe_s` is 0."""
    if settings.capacity_probe_s == 0:
        return []
    measured = capacities(model, settings)
    level, line = capacity_line(measured, settings)
    log.log(level, line)
    return measured
