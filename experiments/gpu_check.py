"""GPU readiness: the CUDA behaviour that CPU tests cannot settle, one PASS/FAIL line per check.

Run as `python -m experiments.gpu_check [--skip-bench] [--bench-steps N]` on a machine with a CUDA
GPU (under 2 minutes on one GPU; `--skip-bench` leaves out the last check). It exits with status 1
if any check fails; without a CUDA device it prints one SKIP line and exits with status 0. Checks:
- `graphs cuda:N`: CUDA-graph decoding (`cuda_graph_frames`) and the graphed curriculum
  look-ahead against plain stepping on cuda:0, and on cuda:1 if present (recorded while cuda:0
  is the current device), while another thread pins host memory and copies it to the GPU (as
  the DataLoader's pin-memory thread does); the graphs must really be recorded and replayed, not
  fallen back from.
- `lstm bf16`: the dtype cuDNN's LSTM computes in under bf16 autocast, torch's and the decoder's.
- `bf16 curriculum step`: one bf16-mixed training step with a curriculum mask: finite loss, a
  finite, non-zero gradient on every decoder parameter.
- `look-ahead vs fused`: under `model.float32_precision`, the look-ahead's self-fed poses against
  the fused pass's predictions for the same frames (and, for comparison, under torch's defaults).
- `2-epoch fit`: `+experiment=demo trainer=gpu` (a tiny net, pinned memory filled by the
  DataLoader's pin-memory thread, the curriculum from epoch 1) through `gesture.train.train`: the training batch order must differ between the epochs
  and the look-ahead must run on recorded graphs.
- `syncs per step`: host synchronisations in one curriculum training step (pinned batch copy,
  forward with the look-ahead, backward, Adam), counted by torch.profiler; none are expected.
- `bench`: `make bench BENCH_ARGS="--device cuda"`'s figures (bench_train, bench_generate), compactly.
"""

from __future__ import annotations

import argparse
import logging
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass

import torch
from lightning.pytorch import Callback

SIZES = {"batch": 4, "frames": 120, "self_fed": 10, "teacher": 10}
"""The inputs of the paper-size checks: batch x frames, and the curriculum's p / q (genea22's at its cap)."""
GRAPH_TOLERANCE = 1e-4
"""Relative error allowed between graphed and plain stepping (the same kernels; only rounding)."""
LOOK_AHEAD_TOLERANCE = {"ieee": 1e-4, "tf32": 2e-2}
"""Relative error allowed between the look-ahead and the fused pass, by float32 precision policy."""
SYNC_CALLS = ("cudaStreamSynchronize", "cudaDeviceSynchronize", "cudaEventSynchronize", "cudaMemcpy")
"""CUDA runtime calls that make the host wait for the GPU (cudaMemcpy: the blocking copy)."""
STEP_LABEL = "gpu_check: curriculum training step"
TINY_NET = [
    "model.decoder.hidden_size=64", "model.encoder.model_dim=32", "model.encoder.num_heads=2",
    "model.encoder.key_dim=16", "model.encoder.value_dim=16", "model.decoder.pose_embedding_dim=32",
    "model.encoder.feedforward_dim=64",
]  # fmt: skip
FIT_EPOCHS, FIT_DATA_MINUTES, FIT_BATCH = 2, 1.0, 2
"""The fit: its epochs, minutes of demo training speech, and a batch size that makes several batches."""


@dataclass(frozen=True)
class Outcome:
    """A check's verdict, its one-line detail and further lines (figures) printed indented below."""

    passed: bool
    detail: str
    notes: tuple[str, ...] = ()


def gpu(index: int = 0) -> torch.device:
    """The CUDA device `index`."""
    return torch.device("cuda", index)


def relative_error(approximate: torch.Tensor, exact: torch.Tensor) -> float:
    """`|approximate - exact| / |exact|` (Frobenius norms, in float32)."""
    return float((approximate.float() - exact.float()).norm() / exact.float().norm().clamp_min(1e-12))


@contextmanager
def cuda_work_in_another_thread(device: torch.device) -> Iterator[list[BaseException]]:
    """Meanwhile, another thread keeps pinning host memory and copying it to `device`, as the
    DataLoader's pin-memory thread and the batch transfer do; yields the errors it met."""
    stop, errors = threading.Event(), []

    def work() -> None:
        try:
            while not stop.is_set():
                torch.randn(1 << 16).pin_memory().to(device, non_blocking=True)
        except BaseException as error:  # reported by the check, not lost in the thread
            errors.append(error)

    thread = threading.Thread(target=work, daemon=True)
    thread.start()
    try:
        yield errors
    finally:
        stop.set()
        thread.join()
        torch.cuda.synchronize(device)


def curriculum_inputs(net, device: torch.device) -> dict[str, torch.Tensor]:
    """Random audio, poses, padding (the last sequence's final quarter), start pose and the host
    teacher mask of `SIZES` for `net` on `device`."""
    batch, frames = SIZES["batch"], SIZES["frames"]
    from gesture.training.curriculum import curriculum_teacher_mask

    padding = torch.zeros(batch, frames, dtype=torch.bool, device=device)
    padding[-1, frames * 3 // 4 :] = True
    pattern = curriculum_teacher_mask(frames, SIZES["self_fed"], SIZES["teacher"])
    return {
        "audio": torch.randn(batch, frames, net.encoder.audio_dim, device=device),
        "poses": torch.randn(batch, frames, net.decoder.pose_dim, device=device),
        "padding": padding,
        "start": torch.zeros(batch, net.decoder.pose_dim, device=device),
        "mask": pattern[None].expand(batch, frames),
    }


def graphs_recorded(steps) -> bool:
    """Whether a `GraphedSteps` still records and every block it holds replays a graph."""
    return steps.capture and bool(steps.blocks) and all(b.graph is not None for b in steps.blocks.values())


def check_graphs(index: int) -> Outcome:
    """Graphed decoding and the graphed look-ahead on cuda:`index` against plain stepping."""
    from experiments.configs import paper_net
    from gesture.config import compose_config
    from gesture.decoding.build import build_stepper
    from gesture.decoding.cuda_graphs import GraphedDecoding, GraphedSteps
    from gesture.decoding.float_step import FrameStepper
    from gesture.decoding.frame_loop import EagerSteps, decode

    device = gpu(index)
    torch.cuda.set_device(gpu(0))
    frames = compose_config("generate", ["checkpoint=unused", "input=unused"]).cuda_graph_frames
    torch.manual_seed(0)
    net = paper_net().eval().to(device)
    inputs = curriculum_inputs(net, device)
    stepper = build_stepper(net.decoder, "float32")
    decoding, look_ahead = GraphedDecoding(stepper, frames), GraphedSteps(FrameStepper(net.decoder))
    with torch.no_grad():
        encoding = net.encode(inputs["audio"])
        previous = torch.cat([inputs["start"][:, None], inputs["poses"][:, :-1]], dim=1)
        pattern = inputs["mask"][0]
        with cuda_work_in_another_thread(device) as thread_errors:
            graphed = decoding.decode(encoding, inputs["start"])
            graphed_look_ahead = net._with_self_fed_poses(previous, encoding, pattern, look_ahead)
        plain = decode(stepper, encoding, inputs["start"])
        eager_look_ahead = net._with_self_fed_poses(previous, encoding, pattern, EagerSteps(stepper))
    decoding_error, look_ahead_error = (
        relative_error(graphed, plain),
        relative_error(graphed_look_ahead, eager_look_ahead),
    )
    recorded = graphs_recorded(decoding.steps) and graphs_recorded(look_ahead)
    passed = recorded and not thread_errors and max(decoding_error, look_ahead_error) <= GRAPH_TOLERANCE
    detail = (
        f"decoding ({frames}-frame graphs) vs plain: {decoding_error:.1e}, look-ahead vs plain: "
        f"{look_ahead_error:.1e} (<= {GRAPH_TOLERANCE:.0e}); graphs {'recorded' if recorded else 'NOT recorded (fell back)'}"
        f", current device cuda:{torch.cuda.current_device()}"
    )
    if thread_errors:
        detail += f"; the other thread's CUDA calls failed: {thread_errors[0]}"
    return Outcome(passed, detail)


def check_lstm_under_bf16() -> Outcome:
    """The dtype cuDNN's LSTM computes in under bf16 autocast: torch's own and the decoder's."""
    from gesture.model.decoder import LSTMDecoder

    device = gpu(0)
    decoder = LSTMDecoder(pose_dim=12, encoding_dim=8, pose_embedding_dim=8, hidden_size=32, num_layers=2).to(
        device
    )
    seen: dict[str, torch.dtype] = {}

    def record(module: torch.nn.Module, args: tuple, output: tuple) -> None:
        seen["decoder"] = output[0].dtype

    hook = decoder.lstm.register_forward_hook(record)
    poses, encoding = torch.randn(2, 7, 12, device=device), torch.randn(2, 7, 8, device=device)
    with torch.autocast("cuda", dtype=torch.bfloat16):
        torch_lstm, _ = decoder.lstm(torch.randn(2, 7, decoder.lstm.input_size, device=device))
        predicted, _ = decoder.run(poses, encoding, decoder.initial_state(2, poses))
    hook.remove()
    ours = seen["decoder"]
    note = (
        " (torch keeps bfloat16 there: the decoder's float32 fallback could go)"
        if torch_lstm.dtype == torch.bfloat16
        else ""
    )
    detail = (
        f"torch's cuDNN LSTM under bf16 autocast gives {torch_lstm.dtype}; the decoder's fused LSTM computes in "
        f"{ours}, its poses come out {predicted.dtype}{note}"
    )
    return Outcome(ours != torch.float16 and torch.isfinite(predicted).all().item(), detail)


def check_bf16_curriculum_step() -> Outcome:
    """One bf16-mixed training step with the curriculum: finite loss, finite non-zero decoder gradients."""
    from experiments.configs import paper_net
    from gesture.decoding.look_ahead import LookAheadSteps
    from gesture.training.module import masked_l1

    device = gpu(0)
    torch.manual_seed(0)
    net = paper_net().train().to(device)
    inputs = curriculum_inputs(net, device)
    batch = (inputs[name] for name in ("audio", "poses", "padding", "mask", "start"))
    with torch.autocast("cuda", dtype=torch.bfloat16):
        predicted = net(*batch, look_ahead=LookAheadSteps())
        loss = masked_l1(predicted, inputs["poses"], inputs["padding"])
    loss.backward()
    bad = [
        name
        for name, parameter in net.decoder.named_parameters()
        if parameter.grad is None
        or not torch.isfinite(parameter.grad).all()
        or not parameter.grad.abs().sum()
    ]
    norm = torch.stack([p.grad.float().norm() for p in net.decoder.parameters() if p.grad is not None]).norm()
    detail = (
        f"loss {loss.item():.4f} ({predicted.dtype} predictions), decoder gradient norm {norm.item():.3g}"
    )
    if bad:
        detail += f"; zero, missing or non-finite gradients: {', '.join(bad[:4])}"
    return Outcome(bool(torch.isfinite(loss)) and not bad, detail)


def look_ahead_error(net, inputs: dict[str, torch.Tensor], look_ahead) -> float:
    """Relative error of the look-ahead's self-fed poses (its stepped runs by `look_ahead`'s runner)
    against the fused pass's predictions of the frames before them (both on the inputs the
    look-ahead filled in)."""
    pattern = inputs["mask"][0]
    with torch.no_grad():
        encoding = net.encode(inputs["audio"])
        previous = torch.cat([inputs["start"][:, None], inputs["poses"][:, :-1]], dim=1)
        filled = net._with_self_fed_poses(
            previous, encoding, pattern, look_ahead.runner(net.decoder, encoding)
        )
        fused, _ = net.decoder.run(filled, encoding, net.decoder.initial_state(filled.shape[0], filled))
    self_fed = [t for t in range(1, len(pattern)) if not pattern[t]]
    return relative_error(filled[:, self_fed], fused[:, [t - 1 for t in self_fed]])


def check_look_ahead_against_fused() -> Outcome:
    """The look-ahead against the fused pass under the config's precision policy (and torch's defaults)."""
    from experiments.configs import paper_net
    from gesture.config import compose_config
    from gesture.decoding.look_ahead import LookAheadSteps
    from gesture.model.precision import set_float32_precision

    policy = compose_config("train", ["paths.output_dir=unused"]).model.float32_precision
    device = gpu(0)
    torch.manual_seed(0)
    net = paper_net().eval().to(device)
    inputs = curriculum_inputs(net, device)
    torch.backends.cuda.matmul.allow_tf32 = False  # torch's defaults: cuBLAS IEEE, cuDNN TF32
    torch.backends.cudnn.allow_tf32 = True
    default_error = look_ahead_error(net, inputs, LookAheadSteps())
    set_float32_precision(policy)
    # A new LookAheadSteps: graphs keep the precision they were recorded under, so record anew.
    error = look_ahead_error(net, inputs, LookAheadSteps())
    detail = (
        f"model.float32_precision={policy}: {error:.1e} (<= {LOOK_AHEAD_TOLERANCE[policy]:.0e}); "
        f"with torch's defaults (cuDNN TF32, cuBLAS IEEE): {default_error:.1e}"
    )
    return Outcome(error <= LOOK_AHEAD_TOLERANCE[policy], detail)


class BatchOrder(Callback):
    """Records each epoch's training batches (their sentence names) and, at the end, the module's
    look-ahead runner. Named in the fit's config, so every instance registers in `BatchOrder.made`."""

    made: list[BatchOrder] = []

    def __init__(self) -> None:
        super().__init__()
        self.epochs: dict[int, list[tuple[str, ...]]] = {}
        self.look_ahead = None
        BatchOrder.made.append(self)

    def on_train_batch_start(self, trainer, pl_module, batch, batch_idx) -> None:
        self.epochs.setdefault(trainer.current_epoch, []).append(tuple(batch["names"]))

    def on_train_end(self, trainer, pl_module) -> None:
        self.look_ahead = pl_module.look_ahead.graphed


def check_two_epoch_fit() -> Outcome:
    """`+experiment=demo trainer=gpu` for 2 epochs: the batch order changes, the look-ahead is graphed."""
    from gesture.config import compose_config
    from gesture.train import train

    with tempfile.TemporaryDirectory() as folder:
        cfg = compose_config(
            "train",
            ["+experiment=demo", "trainer=gpu", f"trainer.max_epochs={FIT_EPOCHS}", "logger=csv",
             "++trainer.enable_model_summary=false",
             f"paths.output_dir={folder}/run", f"data.root={folder}/demo", f"data.cache_dir={folder}/cache",
             f"data.builder.minutes={FIT_DATA_MINUTES}", f"data.batch_size={FIT_BATCH}", "data.num_workers=2",
             "+callbacks.batch_order._target_=experiments.gpu_check.BatchOrder", *TINY_NET],
        )  # fmt: skip
        train(cfg)
    recorder = BatchOrder.made[-1]
    orders = [recorder.epochs.get(epoch, []) for epoch in range(FIT_EPOCHS)]
    changed = len(orders[0]) > 1 and orders[0] != orders[1]
    recorded = recorder.look_ahead is not None and graphs_recorded(recorder.look_ahead)
    detail = (
        f"{len(orders[0])} training batches per epoch, order {'changed' if changed else 'THE SAME'} between "
        f"epochs; curriculum look-ahead {'on recorded graphs' if recorded else 'NOT on recorded graphs'}"
    )
    return Outcome(changed and recorded, detail)


def check_syncs_per_step() -> Outcome:
    """Host synchronisations in one curriculum training step, counted by torch.profiler."""
    import hydra
    from torch.autograd import DeviceType
    from torch.profiler import ProfilerActivity, profile, record_function

    from gesture.config import compose_config
    from gesture.training.module import masked_l1

    device = gpu(0)
    cfg = compose_config("train", ["+experiment=demo", "paths.output_dir=unused"])
    torch.manual_seed(0)
    module = hydra.utils.instantiate(cfg.model)
    net, look_ahead = module.net.train().to(device), module.look_ahead
    optimizer = torch.optim.Adam(net.parameters(), lr=1e-3)
    inputs = curriculum_inputs(net, torch.device("cpu"))
    mask = inputs.pop("mask")
    host = {name: tensor.pin_memory() for name, tensor in inputs.items()}

    def step() -> None:
        batch = {name: tensor.to(device, non_blocking=True) for name, tensor in host.items()}
        optimizer.zero_grad(set_to_none=True)
        predicted = net(batch["audio"], batch["poses"], batch["padding"], mask, batch["start"], look_ahead)
        masked_l1(predicted, batch["poses"], batch["padding"]).backward()
        optimizer.step()

    for _ in range(2):  # warm-up: graphs recorded, Adam's state made, kernels chosen
        step()
    torch.cuda.synchronize(device)
    with profile(activities=[ProfilerActivity.CPU, ProfilerActivity.CUDA]) as prof:
        with record_function(STEP_LABEL):
            step()
        torch.cuda.synchronize(device)  # outside the step: not counted
    events = prof.events()
    # With CUDA activity the label is there twice: the CPU range and its GPU-side user annotation.
    (marked,) = [e for e in events if e.name == STEP_LABEL and e.device_type == DeviceType.CPU]
    within = marked.time_range
    syncs: dict[str, int] = {}
    for event in events:
        name = event.name.split("_v")[0]
        if name in SYNC_CALLS and within.start <= event.time_range.start <= within.end:
            syncs[name] = syncs.get(name, 0) + 1
    graphed = look_ahead.graphed is not None and graphs_recorded(look_ahead.graphed)
    detail = f"{sum(syncs.values())} host syncs in a curriculum step" + (f" ({syncs})" if syncs else "")
    detail += f"; look-ahead {'graphed' if graphed else 'NOT graphed'}"
    return Outcome(not syncs and graphed, detail)


def first_table(markdown: str) -> list[str]:
    """The rows of the first Markdown table in `markdown`, header and rule left out."""
    rows: list[str] = []
    for line in markdown.splitlines():
        if line.startswith("|"):
            rows.append(line)
        elif rows:
            break
    return rows[2:]


def check_benchmarks(steps: int) -> Outcome:
    """bench_train and bench_generate on CUDA: their targets and mode tables, one line each."""
    from experiments import bench_generate, bench_train

    reports = {
        "bench_train": bench_train.main(device="cuda", steps=steps),
        "bench_generate": bench_generate.main(device="cuda"),
    }
    notes = [f"{name} {row}" for name, report in reports.items() for row in first_table(report.markdown)]
    notes += [
        f"target {t.name}: {t.fmt.format(t.measured)} (goal {'>=' if t.higher_is_better else '<='} "
        f"{t.fmt.format(t.goal)}, {'met' if t.met else 'missed'})"
        for report in reports.values()
        for t in report.targets
    ]
    return Outcome(True, f"bench_train ({steps} steps per mode) and bench_generate ran on cuda", tuple(notes))


def run_checks(checks: list[tuple[str, Callable[[], Outcome]]]) -> int:
    """Run every check (a check that raises fails, the others still run); print a line each;
    returns how many failed."""
    failed = 0
    for name, check in checks:
        start = time.perf_counter()
        try:
            outcome = check()
        except Exception as error:  # any failure of a check is its FAIL line
            outcome = Outcome(False, f"raised {type(error).__name__}: {' '.join(str(error).split())[:400]}")
        print(
            f"{'PASS' if outcome.passed else 'FAIL'} {name}: {outcome.detail} ({time.perf_counter() - start:.0f} s)"
        )
        for note in outcome.notes:
            print(f"    {note}")
        sys.stdout.flush()
        failed += not outcome.passed
    return failed


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--skip-bench", action="store_true", help="leave out the benchmark figures")
    parser.add_argument("--bench-steps", type=int, default=2, help="timed bench_train steps per mode")
    arguments = parser.parse_args()
    if not torch.cuda.is_available():
        print(
            f"SKIP gpu_check: no CUDA device available (torch {torch.__version__}, CUDA build {torch.version.cuda})"
        )
        return 0
    logging.basicConfig(level=logging.WARNING)
    print(
        f"gpu_check on {torch.cuda.get_device_name(0)} ({torch.cuda.device_count()} device(s)), torch {torch.__version__}"
    )
    checks: list[tuple[str, Callable[[], Outcome]]] = [("graphs cuda:0", lambda: check_graphs(0))]
    if torch.cuda.device_count() > 1:
        checks.append(("graphs cuda:1", lambda: check_graphs(1)))
    else:
        print("SKIP graphs cuda:1: this machine has one CUDA device")
    checks += [
        ("lstm bf16", check_lstm_under_bf16),
        ("bf16 curriculum step", check_bf16_curriculum_step),
        ("look-ahead vs fused", check_look_ahead_against_fused),
        ("2-epoch fit", check_two_epoch_fit),
        ("syncs per step", check_syncs_per_step),
    ]
    if not arguments.skip_bench:
        checks.append(("bench", lambda: check_benchmarks(arguments.bench_steps)))
    failed = run_checks(checks)
    print(f"{'FAIL' if failed else 'PASS'} gpu_check: {failed} of {len(checks)} checks failed")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
