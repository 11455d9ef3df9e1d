"""The logic of the CUDA code paths, checked on CPU: CUDA-graph failures fall back to plain stepping,
the graph cache is bounded, a missing CUDA device is a one-line error naming it, one float32
precision policy reaches the fused LSTM and the stepper, the curriculum pattern stays on the host,
the GPU trainer configs pin memory, and `experiments/gpu_check.py` skips without a GPU.
`experiments/gpu_check.py` checks on a GPU what these cannot."""

from __future__ import annotations

import contextlib
import logging
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import hydra
import numpy as np
import pytest
import torch
from lightning import Trainer
from torch.utils.data import DataLoader

from gesture.config import compose_config
from gesture.decoding.cuda_graphs import GraphedDecoding, GraphedSteps, StepBlock
from gesture.decoding.float_step import FrameStepper
from gesture.decoding.frame_loop import EagerSteps, decode
from gesture.errors import InputError
from gesture.generator import load_generator
from gesture.model.decoder import LSTMDecoder, autocast_runs_cudnn_lstm_in_half
from gesture.model.encoder import TransformerEncoder
from gesture.model.precision import set_float32_precision
from gesture.model.seq2seq import HybridSeq2Seq
from gesture.train import check_accelerator
from gesture.training.curriculum import curriculum_teacher_mask
from gesture.training.module import GestureModule
from tests.test_inference import run_config, save_checkpoint

REPO = Path(__file__).resolve().parents[1]
RUNNERS_LOG = "gesture.decoding.cuda_graphs"
TINY_MODEL = [
    "model.encoder.audio_dim=6", "model.encoder.model_dim=16", "model.encoder.num_heads=2",
    "model.encoder.key_dim=8", "model.encoder.value_dim=8", "model.encoder.feedforward_dim=32",
    "model.encoder.dropout=0.0", "model.decoder.pose_dim=10", "model.decoder.pose_embedding_dim=12",
    "model.decoder.hidden_size=24", "model.decoder.num_layers=2", "model.encoder_window=64",
    "model.encoder_overlap=16",
]  # fmt: skip


def small_net() -> HybridSeq2Seq:
    torch.manual_seed(0)
    encoder = TransformerEncoder(audio_dim=6, model_dim=16, num_blocks=1, num_heads=2, key_dim=8,
                                 value_dim=8, feedforward_dim=32, dropout=0.0)  # fmt: skip
    decoder = LSTMDecoder(pose_dim=10, encoding_dim=16, pose_embedding_dim=12, hidden_size=24, num_layers=2)
    return HybridSeq2Seq(encoder, decoder, encoder_window=64, encoder_overlap=16).eval()


def step_inputs(stepper: FrameStepper, batch: int, frames: int, seed: int):
    """Gates `(batch, frames, 4H)`, a start pose and an LSTM state for a runner's `run`."""
    generator = torch.Generator().manual_seed(seed)
    gates = stepper.encoder_gates(torch.randn(batch, frames, 16, generator=generator))
    shape = (stepper.num_layers, batch, stepper.hidden_size)
    state = (torch.randn(shape, generator=generator).tanh(), torch.randn(shape, generator=generator))
    return gates, torch.randn(batch, 10, generator=generator), state


def warnings_of(caplog) -> list[str]:
    return [r.getMessage() for r in caplog.records if r.name == RUNNERS_LOG and r.levelno == logging.WARNING]


class StandInCuda:
    """Stand-ins for the CUDA primitives under `StepBlock._record` and `torch.cuda.graph` (streams,
    the current stream, the graph's capture begin/end and replay), so that the real capture code
    runs on CPU tensors: the "captured" steps run eagerly. `fail_at` makes the steps raise while
    they are captured ("steps"; the capture's end then raises too, as cudaStreamEndCapture does
    on an invalidated capture), only the capture's end raise ("end"), or a replay raise
    ("replay"); `error` is what is raised. `current` is the current stream's name; `captures`
    and `replays` count."""

    def __init__(self, monkeypatch, fail_at: str | None, error: RuntimeError | None = None) -> None:
        self.fail_at, self.error = fail_at, error or RuntimeError("CUDA error: simulated failure")
        self.current, self.capturing, self.captures, self.replays = "default", False, 0, 0
        cuda = self

        class Select(contextlib.AbstractContextManager):
            def __init__(self, stream) -> None:
                self.stream = stream

            def __enter__(self):
                self.previous, cuda.current = cuda.current, self.stream.name

            def __exit__(self, *exc):
                cuda.current = self.previous

        class Graph:
            def capture_begin(self, *args, **kwargs) -> None:
                cuda.capturing, cuda.captures = True, cuda.captures + 1

            def capture_end(self) -> None:
                broken, cuda.capturing = cuda.fail_at in ("steps", "end"), False
                if broken:
                    raise RuntimeError("CUDA error: operation failed due to a previous error during capture")

            def replay(self) -> None:
                cuda.replays += 1
                if cuda.fail_at == "replay":
                    raise cuda.error

        stream = lambda device=None: SimpleNamespace(name="side", wait_stream=lambda other: None)  # noqa: E731
        current = lambda device=None: SimpleNamespace(name=cuda.current, wait_stream=lambda other: None)  # noqa: E731
        monkeypatch.setattr(torch.cuda, "device", lambda device: contextlib.nullcontext())
        monkeypatch.setattr(torch.cuda, "Stream", stream)
        monkeypatch.setattr(torch.cuda, "current_stream", current)
        monkeypatch.setattr(torch.cuda, "stream", Select)
        monkeypatch.setattr(torch.cuda, "CUDAGraph", Graph)
        monkeypatch.setattr(torch.cuda, "synchronize", lambda *args, **kwargs: None)
        monkeypatch.setattr(torch.cuda, "empty_cache", lambda: None)
        monkeypatch.setattr(torch._C, "_host_emptyCache", lambda: None, raising=False)
        step = FrameStepper.step

        def step_failing_in_capture(stepper, *args, **kwargs):
            if cuda.capturing and cuda.fail_at == "steps":
                raise self.error
            return step(stepper, *args, **kwargs)

        monkeypatch.setattr(FrameStepper, "step", step_failing_in_capture)


@pytest.fixture
def capture_fails(monkeypatch) -> StandInCuda:
    """Every CUDA-graph capture fails: a step raises while captured, then the capture's end."""
    return StandInCuda(
        monkeypatch,
        "steps",
        RuntimeError("CUDA error: operation not permitted when stream is capturing (simulated)"),
    )


# ----- how a graph is recorded -------------------------------------------------------------------------


class CudaSpy:
    """Stand-ins for the torch.cuda calls a capture makes, recording how they were called; the
    "captured" body runs eagerly (on CPU tensors here)."""

    def __init__(self) -> None:
        self.calls: list[tuple] = []
        self.current = "the current device"

    def device(self, device):
        spy = self

        class Select(contextlib.AbstractContextManager):
            def __enter__(self):
                spy.previous, spy.current = spy.current, device

            def __exit__(self, *exc):
                spy.current = spy.previous

        return Select()

    def stream_of(self, device=None):
        self.calls.append(("Stream", device, self.current))
        return SimpleNamespace(wait_stream=lambda other: None, device=device)

    def graph(self, graph, pool=None, stream=None, capture_error_mode="global"):
        self.calls.append(
            ("graph", stream.device if stream is not None else None, capture_error_mode, self.current)
        )
        return contextlib.nullcontext()


def test_a_graph_is_recorded_on_its_tensors_device_in_thread_local_mode(monkeypatch) -> None:
    """With `device=cuda:1` while cuda:0 is current, the side stream and the capture stream must be
    cuda:1's, and a CUDA call of another thread (the pin-memory thread) must not break the capture."""
    spy = CudaSpy()
    monkeypatch.setattr(torch.cuda, "device", spy.device)
    monkeypatch.setattr(torch.cuda, "Stream", spy.stream_of)
    monkeypatch.setattr(
        torch.cuda, "current_stream", lambda device=None: SimpleNamespace(wait_stream=lambda other: None)
    )
    monkeypatch.setattr(torch.cuda, "stream", lambda stream: contextlib.nullcontext())
    monkeypatch.setattr(torch.cuda, "CUDAGraph", lambda: SimpleNamespace(replay=lambda: None))
    monkeypatch.setattr(torch.cuda, "graph", spy.graph)
    stepper = FrameStepper(small_net().decoder)
    block = StepBlock(stepper, batch=2, frames=4, like=torch.zeros(1), capture=True)
    device = block.gates.device
    assert spy.calls == [("Stream", device, device), ("graph", device, "thread_local", device)]


# ----- CUDA-graph failures fall back to plain stepping ---------------------------------------------------


def test_a_failed_capture_steps_plainly_with_one_warning_and_the_same_poses(capture_fails, caplog) -> None:
    """The real capture path fails as a broken capture does (a step raises, then the capture's end):
    the warning names the first error, the current stream is given back, no capture is tried again."""
    stepper = FrameStepper(small_net().decoder)
    graphed, eager = GraphedSteps(stepper), EagerSteps(stepper)
    with caplog.at_level(logging.WARNING, logger=RUNNERS_LOG):
        for seed, (batch, frames) in enumerate(((2, 5), (2, 7), (3, 5), (2, 5))):
            gates, start, state = step_inputs(stepper, batch, frames, seed)
            poses, (hidden, cell) = graphed.run(gates, start, state)
            expected, (expected_hidden, expected_cell) = eager.run(gates, start, state)
            torch.testing.assert_close(poses, expected, atol=0, rtol=0)
            torch.testing.assert_close(hidden, expected_hidden, atol=0, rtol=0)
            torch.testing.assert_close(cell, expected_cell, atol=0, rtol=0)
    assert capture_fails.captures == 1, "after one failure no further capture is tried"
    assert capture_fails.current == "default", "the failed capture left its side stream current"
    (warning,) = warnings_of(caplog)
    assert "plain" in warning and "not permitted when stream is capturing" in warning
    assert "previous error during capture" not in warning, (
        "the warning names the capture's end, not its cause"
    )


def test_a_capture_that_fails_at_its_end_gives_the_current_stream_back(monkeypatch, caplog) -> None:
    """torch.cuda.graph's exit ends the capture before it restores the current stream, with no
    `finally`: a capture whose end raises (the steps themselves ran) must not leave the side stream
    current for the rest of the process."""
    cuda = StandInCuda(monkeypatch, "end")
    steps = GraphedSteps(FrameStepper(small_net().decoder))
    with caplog.at_level(logging.WARNING, logger=RUNNERS_LOG):
        steps.block(2, 4, torch.zeros(1))
    assert not steps.capture and cuda.captures == 1
    assert cuda.current == "default", "the failed capture left its side stream current"
    (warning,) = warnings_of(caplog)
    assert "previous error during capture" in warning


def test_a_failed_replay_steps_plainly_with_one_warning_and_the_same_poses(monkeypatch, caplog) -> None:
    cuda = StandInCuda(monkeypatch, "replay", RuntimeError("CUDA error: invalid argument (simulated)"))
    stepper = FrameStepper(small_net().decoder)
    graphed, eager = GraphedSteps(stepper), EagerSteps(stepper)
    with caplog.at_level(logging.WARNING, logger=RUNNERS_LOG):
        for seed, frames in enumerate((6, 6, 4)):
            gates, start, state = step_inputs(stepper, 2, frames, seed)
            poses, _ = graphed.run(gates, start, state)
            torch.testing.assert_close(poses, eager.run(gates, start, state)[0], atol=0, rtol=0)
    assert cuda.captures == 1 and cuda.replays == 1 and cuda.current == "default"
    (warning,) = warnings_of(caplog)
    assert "replaying" in warning and "invalid argument" in warning


def test_a_cuda_error_that_breaks_the_context_is_raised_not_stepped_around(monkeypatch, caplog) -> None:
    """After an illegal memory access (cudaErrorIllegalAddress, 700) every later CUDA call fails:
    plain stepping cannot recover, so the error is raised again with a note saying so."""
    fatal = torch.AcceleratorError("CUDA error: an illegal memory access was encountered (simulated)")
    fatal.error_code = 700  # set by torch on the errors its CUDA calls raise
    StandInCuda(monkeypatch, "replay", fatal)
    stepper = FrameStepper(small_net().decoder)
    gates, start, state = step_inputs(stepper, 2, 6, 0)
    with (
        caplog.at_level(logging.WARNING, logger=RUNNERS_LOG),
        pytest.raises(torch.AcceleratorError) as raised,
    ):
        GraphedSteps(stepper).run(gates, start, state)
    assert raised.value is fatal and "cannot recover" in " ".join(fatal.__notes__)
    assert not warnings_of(caplog)


def test_graphed_decoding_falls_back_when_capture_fails(capture_fails, caplog) -> None:
    """The same poses as the blocks run without graphs, and as `frame_loop.decode` up to the rounding of
    computing the encoder's gates in other chunks."""
    net = small_net()
    stepper = FrameStepper(net.decoder)
    decoding, plain = GraphedDecoding(stepper, frames=8), GraphedDecoding(stepper, frames=8, capture=False)
    with caplog.at_level(logging.WARNING, logger=RUNNERS_LOG):
        for batch, length in ((2, 45), (3, 20)):
            encoding, start = net.encode(torch.randn(batch, length, 6)), torch.randn(batch, 10)
            poses = decoding.decode(encoding, start)
            torch.testing.assert_close(poses, plain.decode(encoding, start), atol=0, rtol=0)
            torch.testing.assert_close(poses, decode(stepper, encoding, start), atol=1e-6, rtol=1e-5)
    assert capture_fails.captures == 1 and len(warnings_of(caplog)) == 1


def test_graphed_look_ahead_falls_back_when_capture_fails(capture_fails, caplog) -> None:
    net = small_net()
    encoding = net.encode(torch.randn(2, 40, 6))
    previous = torch.randn(2, 40, 10)
    pattern = curriculum_teacher_mask(40, 3, 2)
    with caplog.at_level(logging.WARNING, logger=RUNNERS_LOG):
        graphed = net._with_self_fed_poses(
            previous, encoding, pattern, GraphedSteps(FrameStepper(net.decoder))
        )
    eager = net._with_self_fed_poses(previous, encoding, pattern, EagerSteps(FrameStepper(net.decoder)))
    torch.testing.assert_close(graphed, eager, atol=0, rtol=0)
    assert len(warnings_of(caplog)) == 1


# ----- the graph cache is bounded ------------------------------------------------------------------------


def test_the_graph_cache_is_bounded_and_other_shapes_step_plainly(caplog) -> None:
    stepper = FrameStepper(small_net().decoder)
    graphed, eager = GraphedSteps(stepper, capture=False, max_graphs=2), EagerSteps(stepper)
    with caplog.at_level(logging.INFO, logger=RUNNERS_LOG):
        for seed, frames in enumerate((3, 4, 5, 6, 3, 7)):
            gates, start, state = step_inputs(stepper, 2, frames, seed)
            torch.testing.assert_close(graphed.run(gates, start, state)[0], eager.run(gates, start, state)[0])
    assert sorted(graphed.blocks) == [(2, 3), (2, 4)]
    full = [r for r in caplog.records if r.name == RUNNERS_LOG and "cache" in r.getMessage()]
    assert len(full) == 1


def test_the_look_ahead_graph_cache_bound_comes_from_the_config() -> None:
    cfg = compose_config("train", [*TINY_MODEL, "model.cuda_graph_cache=3", "paths.output_dir=unused"])
    module = hydra.utils.instantiate(cfg.model)
    steps = module.look_ahead.runner(module.net.decoder, SimpleNamespace(is_cuda=True))
    assert isinstance(steps, GraphedSteps) and steps.max_graphs == 3


def test_a_negative_graph_cache_bound_is_refused_when_the_model_is_built() -> None:
    """Not lazily at the first CUDA look-ahead, epochs into a GPU run (and never on CPU)."""
    cfg = compose_config("train", [*TINY_MODEL, "model.cuda_graph_cache=-1", "paths.output_dir=unused"])
    with pytest.raises(Exception, match=r"model.cuda_graph_cache must be >= 0 or null \(no bound\), got -1"):
        hydra.utils.instantiate(cfg.model)


# ----- devices -------------------------------------------------------------------------------------------


@pytest.fixture
def one_cuda_device(monkeypatch) -> None:
    """This process believes it has exactly one CUDA device."""
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    monkeypatch.setattr(torch.cuda, "device_count", lambda: 1)


def test_a_cuda_index_this_machine_lacks_is_named_not_called_a_corrupt_checkpoint(
    one_cuda_device, tmp_path
) -> None:
    stats = (np.zeros(40, dtype=np.float32), np.ones(40, dtype=np.float32))
    checkpoint = save_checkpoint(tmp_path / "tiny.ckpt", run_config(), stats)
    with pytest.raises(InputError) as error:
        load_generator(checkpoint, device="cuda:7")
    message = str(error.value)
    assert message.startswith("device=cuda:7") and "1 CUDA device" in message and "corrupt" not in message


@pytest.mark.parametrize("devices", [2, [0, 3], "0,3"])
def test_training_on_more_gpus_than_present_is_a_one_line_error(one_cuda_device, devices) -> None:
    for accelerator in ("gpu", "auto"):
        with pytest.raises(InputError, match=r"trainer.devices=.*1 CUDA device"):
            check_accelerator(accelerator, devices)
    check_accelerator("gpu", 1)
    check_accelerator("cpu", 4)


# ----- one float32 precision policy ----------------------------------------------------------------------


def tf32_flags() -> tuple[bool, bool]:
    """(cuBLAS float32 products may use TF32, cuDNN's RNNs (the fused LSTM) may use TF32)."""
    return (
        torch.backends.cuda.matmul.fp32_precision == "tf32",
        torch.backends.cudnn.rnn.fp32_precision == "tf32",
    )


@pytest.fixture
def restore_tf32():
    settings = (
        torch.backends,
        torch.backends.mkldnn.matmul,
        torch.backends.cuda.matmul,
        torch.backends.cudnn.rnn,
        torch.backends.cudnn.conv,
    )
    saved = [backend.fp32_precision for backend in settings]
    yield
    for backend, value in zip(settings, saved, strict=True):
        backend.fp32_precision = value


class Batches(torch.utils.data.Dataset):
    """Two random training batches in the DataModule's format (pre-batched; the loader adds nothing)."""

    def __len__(self) -> int:
        return 2

    def __getitem__(self, index: int) -> dict:
        generator = torch.Generator().manual_seed(index)
        return {
            "audio": torch.randn(2, 30, 6, generator=generator),
            "poses": torch.randn(2, 30, 10, generator=generator),
            "padding_mask": torch.zeros(2, 30, dtype=torch.bool),
            "start_pose": torch.zeros(2, 10),
            "names": ["a", "b"],
        }


@pytest.mark.parametrize("policy", ["ieee", "tf32"])
def test_the_precision_policy_reaches_the_fused_lstm_and_the_stepper_in_a_fit(
    policy, monkeypatch, restore_tf32, tmp_path
) -> None:
    other = "tf32" if policy == "ieee" else "ieee"
    torch.backends.cuda.matmul.fp32_precision = torch.backends.cudnn.rnn.fp32_precision = other
    seen: dict[str, set] = {"lstm": set(), "stepper": set()}
    lstm_forward, step = torch.nn.LSTM.forward, FrameStepper.step

    def recording_lstm(self, *args, **kwargs):
        seen["lstm"].add(tf32_flags())
        return lstm_forward(self, *args, **kwargs)

    def recording_step(self, *args, **kwargs):
        seen["stepper"].add(tf32_flags())
        return step(self, *args, **kwargs)

    monkeypatch.setattr(torch.nn.LSTM, "forward", recording_lstm)
    monkeypatch.setattr(FrameStepper, "step", recording_step)
    cfg = compose_config(
        "train", [*TINY_MODEL, f"model.float32_precision={policy}", "paths.output_dir=unused"]
    )
    module = hydra.utils.instantiate(cfg.model)
    module.curriculum = (3, 2)
    trainer = Trainer(max_epochs=1, accelerator="cpu", logger=False, enable_checkpointing=False,
                      enable_progress_bar=False, enable_model_summary=False, default_root_dir=tmp_path)  # fmt: skip
    trainer.fit(module, train_dataloaders=DataLoader(Batches(), batch_size=None))
    expected = {(policy == "tf32",) * 2}
    assert seen == {"lstm": expected, "stepper": expected}


@pytest.mark.parametrize("policy", ["ieee", "tf32"])
def test_the_precision_policy_overrides_a_generic_fp32_precision(policy, restore_tf32) -> None:
    """torch's generic `torch.backends.fp32_precision` is inherited by every operation whose own
    setting is "none", which is what the legacy `allow_tf32=False` writes for cuDNN's RNNs."""
    torch.backends.fp32_precision = "tf32" if policy == "ieee" else "ieee"
    mkldnn = torch.backends.mkldnn.matmul.fp32_precision
    set_float32_precision(policy)
    assert tf32_flags() == (policy == "tf32",) * 2
    assert torch.backends.mkldnn.matmul.fp32_precision == mkldnn, "CPU backends are left as they were"


@pytest.mark.parametrize("policy", ["ieee", "tf32"])
def test_the_legacy_precision_reads_keep_working_under_either_policy(policy, restore_tf32) -> None:
    """torch refuses `cudnn.allow_tf32` and `cudnn.flags()` (user code, torch's compiler lowering a
    convolution) once the RNN's and the convolutions' settings disagree; and the policy leaves
    oneDNN's (CPU) products as they are."""
    mkldnn = torch.backends.mkldnn.matmul.fp32_precision
    set_float32_precision(policy)
    assert torch.backends.cudnn.allow_tf32 is (policy == "tf32")
    assert torch.backends.cuda.matmul.allow_tf32 is (policy == "tf32")
    with torch.backends.cudnn.flags(enabled=False):
        pass
    assert torch.backends.mkldnn.matmul.fp32_precision == mkldnn


@pytest.mark.parametrize("policy", ["ieee", "tf32"])
def test_the_matmul_precision_stays_readable_under_either_policy(policy, restore_tf32) -> None:
    """Lightning reads `torch.get_float32_matmul_precision()` whenever a trainer starts on a GPU
    (a sweep's second job, generation after training): torch refuses it after a direct write of
    "tf32" to the per-operation setting."""
    set_float32_precision(policy)
    assert torch.get_float32_matmul_precision() == {"ieee": "highest", "tf32": "high"}[policy]


def test_an_unknown_precision_policy_names_the_setting() -> None:
    with pytest.raises(ValueError, match="model.float32_precision"):
        set_float32_precision("fp16")


# ----- bf16 autocast and the cuDNN LSTM -----------------------------------------------------------------


@pytest.mark.parametrize(
    ("enabled", "dtype", "leaves_autocast"),
    [(True, torch.bfloat16, True), (True, torch.float16, False), (False, torch.bfloat16, False)],
)
def test_the_fused_lstm_leaves_cuda_autocast_only_for_bfloat16(
    monkeypatch, enabled, dtype, leaves_autocast
) -> None:
    """cuDNN's autocast wrapper would run the LSTM in float16 under bf16-mixed: there it runs in
    float32; under 16-mixed (which scales the loss) autocast keeps it."""
    monkeypatch.setattr(
        torch, "is_autocast_enabled", lambda device_type=None: enabled and device_type == "cuda"
    )
    monkeypatch.setattr(torch, "get_autocast_dtype", lambda device_type: dtype)
    assert autocast_runs_cudnn_lstm_in_half(SimpleNamespace(is_cuda=True)) is leaves_autocast
    assert not autocast_runs_cudnn_lstm_in_half(torch.zeros(1))


# ----- the curriculum pattern stays on the host ----------------------------------------------------------


def test_the_teacher_mask_is_built_on_the_host_wherever_the_module_runs(monkeypatch) -> None:
    """The look-ahead plans its runs from the mask in Python: a mask on the GPU would cost a host
    sync for every check and every `tolist`."""
    cfg = compose_config("train", [*TINY_MODEL, "paths.output_dir=unused"])
    module = hydra.utils.instantiate(cfg.model)
    monkeypatch.setattr(GestureModule, "device", property(lambda self: torch.device("meta")))
    module.curriculum = (3, 2)
    mask = module.teacher_mask({"padding_mask": torch.zeros(2, 30, dtype=torch.bool)})
    assert mask.device.type == "cpu" and mask.shape == (2, 30)


def test_the_stepper_builds_its_gate_order_on_the_weights_device() -> None:
    """A refresh of the look-ahead's stepper then moves no index from the host."""
    decoder = LSTMDecoder(pose_dim=10, encoding_dim=16, pose_embedding_dim=12, hidden_size=24, num_layers=2)
    stepper = FrameStepper(decoder.to("meta"))
    assert stepper.gate_order.device.type == "meta"


# ----- configs and the GPU check -------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("trainer", "pinned"), [("gpu", True), ("ddp", True), ("cpu", False), ("default", False)]
)
def test_gpu_trainer_configs_pin_host_memory(trainer, pinned) -> None:
    for experiment in ([], ["+experiment=genea22"], ["+experiment=demo"]):
        cfg = compose_config("train", [f"trainer={trainer}", *experiment, "paths.output_dir=unused"])
        assert cfg.data.pin_memory is pinned
        assert cfg.trainer.default_root_dir is not None and cfg.trainer.plugins


@pytest.mark.skipif(
    torch.cuda.is_available(), reason="this machine has a CUDA device: gpu_check runs, not skips"
)
def test_gpu_check_skips_cleanly_without_a_gpu() -> None:
    done = subprocess.run(
        [sys.executable, "-m", "experiments.gpu_check"], cwd=REPO, capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0, done.stderr[-2000:]
    lines = done.stdout.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("SKIP") and "no CUDA device" in lines[0]


def test_gpu_check_syncs_tolerates_the_gpu_side_copy_of_its_record_function_label(monkeypatch) -> None:
    """With ProfilerActivity.CUDA, a record_function range is in prof.events() twice: the CPU range
    and a GPU user annotation of the same name (device type CUDA). Simulated on CPU: the profiler
    returns both, the count must use the CPU one."""
    import torch.profiler
    from torch.autograd import DeviceType

    import experiments.gpu_check as g

    monkeypatch.setattr(g, "gpu", lambda index=0: torch.device("cpu"))
    monkeypatch.setattr(torch.cuda, "synchronize", lambda *args, **kwargs: None)
    monkeypatch.setattr(torch.Tensor, "pin_memory", lambda self, *args, **kwargs: self)
    step, kernel, sync = (SimpleNamespace(start=s, end=e) for s, e in ((0.0, 100.0), (5.0, 6.0), (7.0, 8.0)))

    class FakeProfile(contextlib.AbstractContextManager):
        def __init__(self, *args, **kwargs) -> None:
            pass

        def __exit__(self, *exc) -> None:
            return None

        def events(self):
            return [
                SimpleNamespace(name=g.STEP_LABEL, time_range=step, device_type=DeviceType.CPU),
                SimpleNamespace(name=g.STEP_LABEL, time_range=step, device_type=DeviceType.CUDA),
                SimpleNamespace(name="cudaLaunchKernel", time_range=kernel, device_type=DeviceType.CPU),
                SimpleNamespace(name="cudaStreamSynchronize", time_range=sync, device_type=DeviceType.CPU),
            ]

    monkeypatch.setattr(torch.profiler, "profile", FakeProfile)
    assert "1 host syncs" in g.check_syncs_per_step().detail
