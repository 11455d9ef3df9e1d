"""Benchmark: seconds per training step of the paper-size net, teacher forcing against a 10/10 curriculum.

One step = forward + L1 + backward + Adam step, batch 8 x 300 frames, random inputs. Three ways to
run the decoder, measured in the same run: plain teacher forcing (one fused LSTM call); the
Dance Revolution curriculum with p = 10 self-fed and q = 10 teacher-forced frames through the
net's exact fast path (a no-grad pass that finds the self-fed poses, then one fused call with
gradients); and the same curriculum stepped frame by frame with gradients (the naive baseline).
On CUDA the fast path's self-fed steps replay CUDA graphs, and a fourth row runs them without.
Each round also times the fast path's two parts apart (the no-grad look-ahead alone, then a
teacher-forced step right after it), so that the targets table accounts for the curriculum's extra cost.
As in training, the teacher pattern stays on the host, float32 products follow the config's
`model.float32_precision`, and on CUDA every timer starts and stops on a synchronised device.
Last, the cost of the whole-recording validation metric (`val/recording_l1`): the genea22 default
`data.val_recordings` recordings of one minute (GENEA's val recordings last about a minute), decoded
and scored as validation does it (`score_recordings` on a generator of a paper-size checkpoint),
against a GENEA training epoch of teacher-forced steps of this size (18 h of training audio, every
frame in a sentence: an upper bound on the epoch's frames).
Run as `python -m experiments.bench_train [--device cuda] [--steps N]`; torch's default thread count.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch

from experiments.bench_streaming import paper_checkpoint
from experiments.configs import paper_net
from experiments.profiling import operator_summary, operator_table, profile_operators
from experiments.targets import BenchReport, Target
from gesture.config import compose_config
from gesture.data.batching import SentenceSample
from gesture.decoding.look_ahead import LookAheadSteps
from gesture.generator import load_generator
from gesture.model.precision import set_float32_precision
from gesture.model.seq2seq import HybridSeq2Seq, prediction_segments
from gesture.training.curriculum import curriculum_teacher_mask
from gesture.training.whole_recordings import score_recordings

BATCH, FRAMES, SELF_FED, TEACHER = 8, 300, 10, 10
CURRICULUM_TARGET = 1.5
"""A curriculum step should cost at most this many teacher-forced steps (issue 4)."""
RECORDING_SECONDS = 60.0
GENEA_TRAIN_HOURS = 18.0
VALIDATION_TARGET = 0.1
"""The whole-recording validation should cost at most this fraction of a training epoch."""
QUICK = {"steps": 1, "recording_seconds": 10.0, "frames": 100}
"""`main`'s sizes in `make bench-quick`."""


def naive_curriculum_forward(
    net: HybridSeq2Seq, audio: torch.Tensor, poses: torch.Tensor, pattern: torch.Tensor
) -> torch.Tensor:
    """The baseline: every frame one one-frame `decoder.run` with gradients and oneDNN off (on CPU
    it makes one-frame LSTM calls several times slower, DESIGN.md section 6); frame t is fed
    `poses[:, t-1]` where `pattern[t]`, else the previous prediction, detached (zeros at t = 0) ->
    `(B, T, P)`. The pattern is read once into a list: indexing a tensor per frame would cost a sync
    each on CUDA."""
    teacher = pattern.tolist()
    encoding = net.encoder(audio)
    state = net.decoder.initial_state(audio.shape[0], audio)
    predictions: list[torch.Tensor] = []
    for t in range(audio.shape[1]):
        if t == 0:
            previous = poses.new_zeros(poses.shape[0], poses.shape[2])
        else:
            previous = poses[:, t - 1] if teacher[t] else predictions[-1].detach()
        with torch.backends.mkldnn.flags(enabled=False, allow_tf32=None):
            pose, state = net.decoder.run(previous[:, None], encoding[:, t : t + 1], state)
        predictions.append(pose[:, 0])
    return torch.stack(predictions, dim=1)


def eager_look_ahead(
    net: HybridSeq2Seq,
    audio: torch.Tensor,
    poses: torch.Tensor,
    padding: torch.Tensor,
    teacher_mask: torch.Tensor,
) -> torch.Tensor:
    """The fast path with the look-ahead's self-fed steps as one step call per frame (CUDA only:
    elsewhere that is the fast path itself)."""
    return net(audio, poses, padding, teacher_mask, look_ahead=LookAheadSteps(cuda_graphs=False))


def training_step(
    net: HybridSeq2Seq,
    optimizer: torch.optim.Optimizer,
    forward: Callable[[], torch.Tensor],
    target: torch.Tensor,
) -> float:
    """Wall seconds of one step: forward, L1, backward, Adam step."""
    synchronize(target.device)
    start = time.perf_counter()
    optimizer.zero_grad(set_to_none=True)
    loss = (forward() - target).abs().mean()
    loss.backward()
    optimizer.step()
    synchronize(target.device)
    return time.perf_counter() - start


def synchronize(device: torch.device) -> None:
    """Wait for the work queued on `device` (a CUDA device; nothing to wait for elsewhere), so that
    a timer measures the work between two calls, not the queueing of it."""
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def look_ahead_seconds(
    net: HybridSeq2Seq,
    audio: torch.Tensor,
    poses: torch.Tensor,
    pattern: torch.Tensor,
    look_ahead: LookAheadSteps,
) -> float:
    """Wall seconds of the curriculum's no-grad look-ahead alone (finding the self-fed poses), its
    stepped runs by `look_ahead`'s runner."""
    with torch.no_grad():
        encoding = net.encoder(audio)
        previous = torch.cat([poses.new_zeros(poses.shape[0], 1, poses.shape[2]), poses[:, :-1]], dim=1)
        synchronize(audio.device)
        start = time.perf_counter()
        net._with_self_fed_poses(previous, encoding, pattern, look_ahead.runner(net.decoder, encoding))
        synchronize(audio.device)
    return time.perf_counter() - start


def validation_seconds(device: str, recording_seconds: float) -> tuple[float, int, int]:
    """`(seconds, recordings, batch size)` of one whole-recording validation as the genea22 config
    runs it (its `data.val_recordings` recordings of `recording_seconds` each, decoded
    `data.batch_size` at a time), by a paper-size checkpoint with random weights."""
    cfg = compose_config("train", ["+experiment=genea22", "paths.output_dir=unused"])
    recordings, batch_size = int(cfg.data.val_recordings), int(cfg.data.batch_size)
    with tempfile.TemporaryDirectory() as folder:
        generator = load_generator(paper_checkpoint(Path(folder) / "paper.ckpt", "genea22"), device)
    frames = int(recording_seconds * cfg.data.fps)
    rng = np.random.default_rng(0)
    poses = np.tile(generator.pose_mean.cpu().numpy(), (frames, 1))
    samples = [
        SentenceSample(
            f"r{i}",
            0,
            frames,
            rng.normal(0, 50, (frames, generator.net.encoder.audio_dim)).astype(np.float32),
            poses,
        )
        for i in range(recordings)
    ]
    synchronize(torch.device(device))
    started = time.perf_counter()
    score_recordings(generator, samples, batch_size, generator.pose_std.cpu().numpy())
    synchronize(torch.device(device))
    return time.perf_counter() - started, recordings, batch_size


def main(
    device: str = "cpu", steps: int = 5, recording_seconds: float = RECORDING_SECONDS, frames: int = FRAMES
) -> BenchReport:
    """Run the measurement (`steps` timed steps per mode on batches of BATCH x `frames`; validation
    recordings of `recording_seconds`, scaled to one minute in the epoch share); a Markdown table of
    seconds per step and ratios to teacher forcing."""
    if device == "cuda" and not torch.cuda.is_available():
        return BenchReport("bench_train: SKIPPED, --device cuda asked for but no CUDA device is available")
    set_float32_precision(compose_config("train", ["paths.output_dir=unused"]).model.float32_precision)
    torch.manual_seed(0)
    net = paper_net().to(device).train()
    audio = torch.randn(BATCH, frames, net.encoder.audio_dim, device=device)
    poses = torch.randn(BATCH, frames, net.decoder.pose_dim, device=device)
    padding = torch.zeros(BATCH, frames, dtype=torch.bool, device=device)
    pattern = curriculum_teacher_mask(frames, SELF_FED, TEACHER)  # on the host, as GestureModule makes it
    teacher_mask = pattern[None].expand(BATCH, frames)
    look_ahead = LookAheadSteps()  # as GestureModule keeps one for the whole training
    modes = [
        ("teacher forcing (fused LSTM)", lambda: net(audio, poses, padding)),
        (
            f"curriculum {SELF_FED}/{TEACHER}, fast path",
            lambda: net(audio, poses, padding, teacher_mask, look_ahead=look_ahead),
        ),
        (
            f"curriculum {SELF_FED}/{TEACHER}, naive stepping",
            lambda: naive_curriculum_forward(net, audio, poses, pattern),
        ),
    ]
    if device == "cuda":
        modes.append(
            (
                f"curriculum {SELF_FED}/{TEACHER}, fast path without CUDA graphs",
                lambda: eager_look_ahead(net, audio, poses, padding, teacher_mask),
            )
        )
    optimizer = torch.optim.Adam(net.parameters(), lr=1e-3)
    times: dict[str, list[float]] = {name: [] for name, _ in modes}
    look_aheads: list[float] = []
    after_look_ahead: list[float] = []
    # Round robin, so that a burst of load from other processes hits every mode alike; the first
    # round warms up (Adam state, allocator, oneDNN primitives) and is not counted. Each round
    # ends with the look-ahead alone, then a teacher-forced step right after it: the two parts
    # of a curriculum step, timed apart.
    for round_index in range(steps + 1):
        for name, forward in modes:
            seconds = training_step(net, optimizer, forward, poses)
            if round_index > 0:
                times[name].append(seconds)
        look_ahead_part = look_ahead_seconds(net, audio, poses, pattern, look_ahead)
        teacher_part = training_step(net, optimizer, modes[0][1], poses)
        if round_index > 0:
            look_aheads.append(look_ahead_part)
            after_look_ahead.append(teacher_part)
    baseline = statistics.median(times[modes[0][0]])
    curriculum = statistics.median(times[modes[1][0]]) / baseline
    look_ahead_s = statistics.median(look_aheads)
    slower_after = statistics.median(after_look_ahead) / baseline - 1
    lines = [
        f"Training step, paper-size net ({sum(p.numel() for p in net.parameters()) / 1e6:.1f} M parameters), "
        f"batch {BATCH} x {frames} frames, {device}, {torch.get_num_threads()} torch threads; "
        f"median and min of {steps} steps per mode, run round robin after a warm-up round",
        "",
        "| mode | median s/step | min s/step | x teacher forcing |",
        "|---|---|---|---|",
    ]
    lines += [
        f"| {name} | {statistics.median(seconds):.3f} | {min(seconds):.3f} | {statistics.median(seconds) / baseline:.2f}x |"
        for name, seconds in times.items()
    ]
    segments = prediction_segments(pattern)
    stepped = sum(stop - start == 1 for start, stop in segments)
    operators = profile_operators(lambda: training_step(net, optimizer, modes[1][1], poses), device)
    limit = (
        f"the exact look-ahead, a no-grad pass that steps {stepped} self-fed frames one at a time at batch {BATCH} "
        f"(each step reads every decoder weight) and runs {len(segments) - stepped} teacher-forced spans fused, "
        f"takes {look_ahead_s:.2f} s = {look_ahead_s / baseline:.2f} teacher-forced steps, and a teacher-forced step "
        f"right after a look-ahead differs from one alone by {slower_after:+.2f} teacher-forced steps "
        f"(together {look_ahead_s / baseline + slower_after:.2f} teacher-forced steps against the measured "
        f"{curriculum - 1:.2f} extra: medians of separate timings, which need not add up exactly); "
        f"profile: {operator_summary(operators)}"
    )
    lines += [
        "",
        f"The no-grad look-ahead alone (median of {steps}): {look_ahead_s:.3f} s, {look_ahead_s / baseline:.2f}x a "
        f"teacher-forced step; {stepped} frames stepped one at a time, {len(segments) - stepped} fused spans. "
        f"A teacher-forced step run right after it (median of {steps}): {statistics.median(after_look_ahead):.3f} s, "
        f"{1 + slower_after:.2f}x one run after other steps.",
        "",
        f"Where a curriculum {SELF_FED}/{TEACHER} training step spends its time (torch.profiler, one step):",
        "",
        operator_table(operators),
    ]
    name = f"training step, curriculum {SELF_FED}/{TEACHER} / teacher forcing ({device})"
    # Each round's curriculum step against that round's teacher-forced step.
    rounds = tuple(c / t for c, t in zip(times[modes[1][0]], times[modes[0][0]], strict=True))
    target = Target(name, curriculum, CURRICULUM_TARGET, "{:.2f}x", limit=limit, rounds=rounds)
    measured, recordings, batch_size = validation_seconds(device, recording_seconds)
    seconds = measured * RECORDING_SECONDS / recording_seconds
    epoch_steps = GENEA_TRAIN_HOURS * 3600 * 30 / (BATCH * frames)
    share = seconds / (epoch_steps * baseline)
    lines += [
        "",
        f"Whole-recording validation (val/recording_l1), genea22 defaults: {recordings} recordings of "
        f"{RECORDING_SECONDS:.0f} s decoded {batch_size} at a time: {seconds:.1f} s = {seconds / baseline:.1f} "
        f"(measured on recordings of {recording_seconds:.0f} s: {measured:.1f} s, scaled by the frame count) "
        f"teacher-forced steps; a GENEA training epoch holds at most {epoch_steps:.0f} such steps, so "
        f"validating every epoch costs at most {share:.1%} of its training time (fewer recordings: "
        "data.val_recordings; less often: trainer.check_val_every_n_epoch).",
    ]
    validation = Target(
        f"whole-recording validation / a GENEA training epoch ({device})",
        share,
        VALIDATION_TARGET,
        "{:.3f}",
        limit=f"{recordings} x {RECORDING_SECONDS:.0f} s decoded frame by frame, {seconds:.1f} s",
    )
    return BenchReport("\n".join(lines), [target, validation])


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--device", choices=["cpu", "cuda"], default="cpu")
    parser.add_argument("--steps", type=int, default=5, help="timed steps per mode, after one warm-up step")
    arguments = parser.parse_args()
    print(main(arguments.device, arguments.steps))
