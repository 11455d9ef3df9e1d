"""Benchmark: real-time factor of free-running generation at paper size (random weights).

RTF = wall time / audio duration, per file. Measured in the same run: the naive per-frame loop
(one LSTM call per frame with oneDNN left on, 5 s of input, as oneDNN makes it slow), then what
`gesture.generate` runs (`gesture.decoding.build_decoding`: one-frame steps on a snapshot of the
decoder's weights built once, the encoder's share of the first layer's gates precomputed, oneDNN off)
with float32 weights and with `decoder_weights=int8` (CPU), for one 60 s input and for 16 one-minute
inputs in one batch; on CUDA, plain steps and steps replayed as CUDA graphs (`gesture.generate`'s
default `cuda_graph_frames`). Each
time includes encoding; each is the best of three rounds in which all cases take turns (the targets
table gives the range over the rounds too).
The floor of batch-1 decoding is reading the decoder's weights once per frame: the bandwidth is
measured in every round, taking its turn with the decodings, by back-to-back matrix-vector products
over as many bytes as the float32 decoder reads per frame, and each decoding's floor is its bytes
per frame at the best round's bandwidth. int8 results differ from
float32 ones; the table gives by how much, relative to the spread of the float32 poses.
Run as `python -m experiments.bench_generate [--threads N] [--device cuda]` (default: torch's
thread count). On a machine shared with other jobs use --threads 1: threads that wait for each
other at every one of the per-frame products make multi-threaded stepping many times slower when
a core is busy.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import torch

from experiments.configs import paper_net
from experiments.profiling import operator_summary, operator_table, profile_operators
from experiments.targets import BenchReport, Target
from gesture.config import compose_config
from gesture.decoding.build import Decoding, build_stepper, decoding_with
from gesture.decoding.float_step import FrameStepper
from gesture.decoding.int8_step import Int8FrameStepper, full_range_is_exact, int8_engine_available
from gesture.model.seq2seq import HybridSeq2Seq

FPS, SECONDS, FILES, NAIVE_SECONDS, ROUNDS = 30, 60, 16, 5, 3
QUICK = {"seconds": 10, "files": 4, "naive_seconds": 2, "rounds": 1}
"""`main`'s sizes in `make bench-quick`."""
PROBE, PROBE_PRODUCTS = "bandwidth probe", 20
"""The run that measures memory bandwidth in every round, and its number of matrix-vector products."""
RTF_TARGET, BATCHED_TARGET = 0.03, 0.01
"""Batch-1 RTF and batched RTF per file should be at most these (issue 5)."""


def int8_path_note() -> str:
    """Which activation path this CPU's int8 products take, as a sentence."""
    if full_range_is_exact():
        return "int8 here: 8-bit activations (the CPU has VNNI). "
    return "int8 here: 7-bit activations (no VNNI on this CPU). "


def tensor_bytes(*tensors: torch.Tensor) -> int:
    """Bytes held by `tensors`."""
    return sum(t.numel() * t.element_size() for t in tensors)


def layer_bytes(stepper: FrameStepper) -> int:
    """Bytes of the LSTM layers' matrices that every step of `stepper` reads: the float32 ones, or
    the int8 ones (range-pin columns included) with their float64 row scales."""
    if isinstance(stepper, Int8FrameStepper):
        weights = [torch.ops.quantized.linear_unpack(packed)[0] for packed in stepper.packed]
        return sum(weight.numel() + 8 * weight.shape[0] for weight in weights)
    return tensor_bytes(*stepper.recurrent_weights, *stepper.input_weights)


def weight_bytes_per_frame(stepper: FrameStepper) -> int:
    """Bytes of weights every step of `stepper` reads (what bounds the speed of batch-1 stepping)."""
    embedding_and_output = (stepper.embedding_weight, stepper.pose_input_weight, stepper.output_weight)
    return tensor_bytes(*embedding_and_output) + layer_bytes(stepper)


def naive_generate(net: HybridSeq2Seq, audio: torch.Tensor, start_pose: torch.Tensor) -> torch.Tensor:
    """The per-frame loop with oneDNN on: `audio (B, T, A)`, `start_pose (B, P)` -> `(B, T, P)`."""
    with torch.inference_mode():
        encoding = net.encode(audio)
        decoder = net.decoder
        state = decoder.initial_state(audio.shape[0], audio)
        pose, poses = start_pose, []
        for t in range(audio.shape[1]):
            hidden, state = decoder.lstm(decoder.lstm_input(pose, encoding[:, t])[:, None], state)
            pose = decoder.output(hidden[:, 0])
            poses.append(pose)
    return torch.stack(poses, dim=1)


def timed_rounds(
    runs: dict[str, Callable[[], torch.Tensor]], rounds: int
) -> tuple[dict[str, list[float]], dict]:
    """Wall seconds of each run in each of `rounds` rounds that take turns (so that every run gets
    the quiet moments of a shared machine alike), and each run's last result."""
    seconds: dict[str, list[float]] = {name: [] for name in runs}
    results = {}
    for _ in range(rounds):
        for name, run in runs.items():
            start = time.perf_counter()
            results[name] = run()
            if results[name].is_cuda:
                torch.cuda.synchronize()
            seconds[name].append(time.perf_counter() - start)
    return seconds, results


def bandwidth_probe(weight_bytes: int, device: str, repeats: int) -> Callable[[], torch.Tensor]:
    """A run for `timed_rounds`: `repeats` back-to-back float32 matrix-vector products over
    `weight_bytes` of matrix (a run's wall time over `repeats` is one product's time at the
    sustained bandwidth)."""
    matrix = torch.randn(weight_bytes // 4 // 1024, 1024, device=device)
    vector = torch.randn(1024, device=device)

    def products() -> torch.Tensor:
        for _ in range(repeats - 1):
            matrix @ vector
        return matrix @ vector

    return products


def decodings(net: HybridSeq2Seq, device: str) -> dict[str, tuple[Decoding, int, str]]:
    """The decodings to time, by name: each function, the weight bytes it reads per frame and its
    weights ("float32" or "int8")."""
    cases = {"float32": ("float32", 0)}
    if device == "cpu" and int8_engine_available():
        cases["int8"] = ("int8", 0)
    if device == "cuda":
        frames = compose_config("generate", ["checkpoint=unused", "input=unused"]).cuda_graph_frames
        cases[f"float32, CUDA graphs of {frames} frames"] = ("float32", frames)
    built = {}
    for name, (weights, frames) in cases.items():
        stepper = build_stepper(net.decoder, weights)
        built[name] = (decoding_with(net, stepper, frames), weight_bytes_per_frame(stepper), weights)
    return built


@torch.inference_mode()
def one_step_error(net: HybridSeq2Seq, weights: str, audio: torch.Tensor, start_pose: torch.Tensor) -> float:
    """Mean over frames of `|step - reference step| / |reference step|`: a `weights` stepper's
    one-frame prediction from the float32 stepper's own pose and state, against the float32
    prediction (the error of one step, before autoregression compounds it)."""
    reference, stepper = build_stepper(net.decoder, "float32"), build_stepper(net.decoder, weights)
    encoding = net.encode(audio)
    gates, other_gates = reference.encoder_gates(encoding), stepper.encoder_gates(encoding)
    pose, state = start_pose, reference.initial_state(audio.shape[0], audio)
    errors = []
    for t in range(audio.shape[1]):
        other, _ = stepper.step(pose, other_gates[:, t], state)
        pose, state = reference.step(pose, gates[:, t], state)
        errors.append(float((other - pose).norm() / pose.norm()))
    return sum(errors) / len(errors)


def relative_rms(poses: torch.Tensor, reference: torch.Tensor) -> float:
    """RMS of `poses - reference` over the mean per-feature standard deviation of `reference`."""
    spread = reference.flatten(0, 1).std(dim=0).mean()
    return float((poses - reference).pow(2).mean().sqrt() / spread)


def main(
    threads: int | None = None,
    device: str = "cpu",
    seconds: int = SECONDS,
    files: int = FILES,
    naive_seconds: int = NAIVE_SECONDS,
    rounds: int = ROUNDS,
) -> BenchReport:
    """Run the measurement (on `threads` torch threads, None: the default; on `device`; inputs of
    `seconds`, `files` of them batched, the naive loop over `naive_seconds`, best of `rounds`); a
    Markdown table of wall times, RTF per file and speed-ups, and the RTF targets."""
    if device == "cuda" and not torch.cuda.is_available():
        return BenchReport("bench_generate: SKIPPED, --device cuda asked for but no CUDA device is available")
    if threads is not None:
        torch.set_num_threads(threads)
    torch.manual_seed(0)
    net = paper_net().eval().to(device)
    frames, naive_frames = seconds * FPS, naive_seconds * FPS
    one = torch.randn(1, frames, net.encoder.audio_dim, device=device)
    many = torch.randn(files, frames, net.encoder.audio_dim, device=device)
    start_one = torch.zeros(1, net.decoder.pose_dim, device=device)
    start_many = torch.zeros(files, net.decoder.pose_dim, device=device)
    cases = decodings(net, device)

    def generate(decode: Decoding, audio: torch.Tensor, start: torch.Tensor) -> torch.Tensor:
        with torch.inference_mode():
            return decode(net.encode(audio), start)

    runs: dict[str, Callable[[], torch.Tensor]] = {
        "naive": lambda: naive_generate(net, one[:, :naive_frames], start_one)
    }
    for name, (decode, _, _) in cases.items():
        runs[name] = lambda decode=decode: generate(decode, one, start_one)
        runs[f"{name}, batched"] = lambda decode=decode: generate(decode, many, start_many)
    float32_bytes = cases["float32"][1]
    runs[PROBE] = bandwidth_probe(float32_bytes, device, PROBE_PRODUCTS)
    round_seconds, results = timed_rounds(runs, rounds)
    times = {name: min(seconds) for name, seconds in round_seconds.items()}
    round_bandwidths = [float32_bytes * PROBE_PRODUCTS / seconds for seconds in round_seconds[PROBE]]
    bytes_per_second = max(round_bandwidths)

    def rtf(name: str, audio_seconds: float = seconds, inputs: int = 1) -> float:
        return times[name] / (audio_seconds * inputs)

    def round_rtfs(name: str, inputs: int = 1) -> tuple[float, ...]:
        return tuple(wall / (seconds * inputs) for wall in round_seconds[name])

    def floor_rtf(weight_bytes: int) -> float:
        return weight_bytes / bytes_per_second * FPS

    baseline = rtf("naive", naive_seconds)
    lines = [
        "| decoding | files | audio per file (s) | wall (s) | RTF per file | speed-up vs naive loop "
        "| weights read per frame | batch-1 floor RTF | one-step error | free-running difference |",
        "|---|---|---|---|---|---|---|---|---|---|",
        f"| naive loop, oneDNN on (baseline) | 1 | {naive_seconds} | {times['naive']:.2f} | {baseline:.4f} | 1.00x | "
        f"{float32_bytes / 1e6:.1f} MB | | | {relative_rms(results['naive'], results['float32'][:, :naive_frames]):.1e} |",
    ]
    for name, (_, weight_bytes, weights) in cases.items():
        step_error = one_step_error(net, weights, one[:, :naive_frames], start_one)
        for label, inputs in ((name, 1), (f"{name}, batched", files)):
            value = rtf(label, inputs=inputs)
            floor = f"{floor_rtf(weight_bytes):.4f}" if inputs == 1 else ""
            reference = results["float32" if inputs == 1 else "float32, batched"]
            lines.append(
                f"| {label} | {inputs} | {seconds} | {times[label]:.2f} | {value:.4f} | {baseline / value:.2f}x | "
                f"{weight_bytes / 1e6:.1f} MB | {floor} | {step_error:.1e} | {relative_rms(results[label], reference):.1e} |"
            )
    lines += [
        "",
        f"Measured bandwidth (float32 mat-vec over {float32_bytes / 1e6:.1f} MB, {PROBE_PRODUCTS} back to back, "
        f"in each round): {bytes_per_second / 1e9:.1f} GB/s (rounds {min(round_bandwidths) / 1e9:.1f}-"
        f"{max(round_bandwidths) / 1e9:.1f}); "
        f"float32 batch-1 decoding reads its weights at {float32_bytes * frames / times['float32'] / 1e9:.1f} GB/s. "
        f"One-step error: the mean over {naive_frames} frames of |pose - float32 pose| / |float32 pose| for one step "
        "from the float32 decoding's own pose and state. Free-running difference: the RMS difference from the float32 "
        "decoding's poses over their mean per-feature standard deviation, after the whole input. With random weights "
        "the poses barely vary, and every frame feeds the next, so even float rounding (the naive loop's oneDNN "
        "kernels against ours) compounds to a visible free-running difference. For a trained checkpoint, "
        "`python -m experiments.compare_decoding CHECKPOINT AUDIO` measures int8 against float32 on real output, "
        "per file (for a `make demo` model: with 8-bit activations 3.8% of the feature spread and at most 0.11 cm "
        "of joint position, jerk within 0.1%; with 7-bit ones 6.6% and 0.25 cm, jerk within 0.5%; a file's int8 "
        "motion decoded alone instead of in a batch of 2 moves by up to 0.012 cm (8-bit) / 0.054 cm (7-bit), "
        "its float32 motion by under 0.001 cm). "
        f"{int8_path_note() if 'int8' in cases else ''}Torch threads: {torch.get_num_threads()}.",
    ]
    profile_frames = naive_frames
    profiles = {
        name: profile_operators(
            lambda decode=decode: generate(decode, one[:, :profile_frames], start_one), device
        )
        for name, (decode, _, _) in cases.items()
    }
    for name, operators in profiles.items():
        lines += [
            "",
            f"Where batch-1 generation of {naive_seconds} s with {name} decoding spends its time (torch.profiler):",
            "",
            operator_table(operators),
        ]
    return BenchReport(
        "\n".join(lines),
        generation_targets(cases, rtf, round_rtfs, floor_rtf, bytes_per_second, profiles, device, files),
    )


def above_floor(measured: float, floor: float) -> str:
    """What a batch-1 RTF `measured` spends above its bandwidth `floor` (RTF units), in words; a
    measurement at or below the floor (bandwidth varies from round to round) says so."""
    if measured <= floor:
        return (
            f"it runs at that floor ({measured / floor:.2f}x of it; the bandwidth varies from round to round)"
        )
    return (
        f"the other {measured - floor:.4f}: the per-frame products stream their weights below that bandwidth, "
        "and the small per-frame operators (LSTM cells, copies) and their dispatch add the rest"
    )


def generation_targets(
    cases: dict[str, tuple[Decoding, int, str]],
    rtf: Callable[..., float],
    round_rtfs: Callable[..., tuple[float, ...]],
    floor_rtf: Callable[[int], float],
    bytes_per_second: float,
    profiles: dict,
    device: str,
    files: int,
) -> list[Target]:
    """The batch-1 and batched RTF targets of every decoding (the best round, and every round's
    value; batched: `files` inputs), each with what bounds it."""
    targets = []
    multiply_adds = cases["float32"][1] / 4  # per frame and file: one per float32 weight
    for name, (_, weight_bytes, _) in cases.items():
        floor = floor_rtf(weight_bytes)
        batch_one = (
            f"reading {weight_bytes / 1e6:.1f} MB of weights per frame at the measured {bytes_per_second / 1e9:.1f} GB/s "
            f"sets a floor of RTF {floor:.4f}; {above_floor(rtf(name), floor)}; "
            f"profile: {operator_summary(profiles[name])}"
        )
        batched_rtf = rtf(f"{name}, batched", inputs=files)
        operations = 2 * multiply_adds * FPS / batched_rtf  # per second of wall time
        if device == "cpu":
            bound = (
                f"so the per-frame matrix products' arithmetic bounds it: {operations / 1e9:.0f} G operations"
            )
            where = f"{torch.get_num_threads()} threads"
        else:  # a neutral statement: which bound holds on a GPU is for its profile to say
            bound = f"at {operations / 1e9:.0f} G operations"
            where = torch.cuda.get_device_name()
        batched = (
            f"{files} files share each weight read, {bound} per second (a multiply and an add per weight, "
            f"file and frame) on {where}, {batched_rtf / rtf(name):.2f}x the batch-1 cost per file"
        )
        targets += [
            Target(
                f"batch-1 RTF, {name} ({device})",
                rtf(name),
                RTF_TARGET,
                "{:.4f}",
                limit=batch_one,
                rounds=round_rtfs(name),
            ),
            Target(
                f"batched RTF per file, {name} ({device})",
                batched_rtf,
                BATCHED_TARGET,
                "{:.4f}",
                limit=batched,
                rounds=round_rtfs(f"{name}, batched", inputs=files),
            ),
        ]
    return targets


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description="generation speed at paper size")
    parser.add_argument("--threads", type=int, default=None, help="torch threads (default: torch's own)")
    parser.add_argument(
        "--device", choices=["cpu", "cuda"], default="cpu", help="cuda is skipped when no GPU is present"
    )
    args = parser.parse_args()
    print(main(args.threads, args.device))
