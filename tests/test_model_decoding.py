"""Inference decoding: the int8 stepper, the CUDA-graph block runner and `build_decoding`."""

from __future__ import annotations

import pytest
import torch

from experiments.bench_generate import layer_bytes, weight_bytes_per_frame
from gesture.decoding import build_decoding
from gesture.decoding.build import build_stepper
from gesture.decoding.cuda_graphs import GraphedDecoding
from gesture.decoding.float_step import FrameStepper
from gesture.decoding.frame_loop import decode
from gesture.decoding.int8_step import Int8FrameStepper, full_range_is_exact, int8_engine_available
from gesture.decoding.lstm_state import StepState, to_lstm_state, to_step_state
from gesture.model.decoder import LSTMDecoder
from gesture.model.encoder import TransformerEncoder
from gesture.model.seq2seq import HybridSeq2Seq

needs_int8 = pytest.mark.skipif(
    not int8_engine_available(), reason="this torch build has no x86/fbgemm quantized engine"
)


def small_net(hidden: int = 48, layers: int = 3, conditioning: str = "concat") -> HybridSeq2Seq:
    torch.manual_seed(0)
    encoder = TransformerEncoder(audio_dim=6, model_dim=16, num_blocks=1, num_heads=2, key_dim=8,
                                 value_dim=8, feedforward_dim=32, dropout=0.0)  # fmt: skip
    decoder = LSTMDecoder(pose_dim=10, encoding_dim=16, pose_embedding_dim=12, hidden_size=hidden,
                          num_layers=layers, conditioning=conditioning)  # fmt: skip
    return HybridSeq2Seq(encoder, decoder, encoder_window=64, encoder_overlap=16).eval()


def random_state(decoder: LSTMDecoder, batch: int, seed: int) -> StepState:
    """A state as the LSTM makes them: hidden in (-1, 1), any cell."""
    generator = torch.Generator().manual_seed(seed)
    shape = (decoder.lstm.num_layers, batch, decoder.lstm.hidden_size)
    return to_step_state(
        (torch.randn(shape, generator=generator).tanh() * 0.9, torch.randn(shape, generator=generator))
    )


def relative_error(approximate: torch.Tensor, exact: torch.Tensor) -> float:
    return float((approximate - exact).norm() / exact.norm())


def worst_step_error(stepper: FrameStepper, decoder: LSTMDecoder, seed: int = 1) -> float:
    """The largest relative error, against float32 steps of `decoder`, of one step's pose and of
    each layer's new hidden and cell state (batch 16, hidden states as the LSTM makes them)."""
    torch.manual_seed(seed)
    encoding, pose = torch.randn(16, 16), torch.randn(16, 10)
    state = random_state(decoder, 16, seed=seed)
    exact = FrameStepper(decoder)
    exact_pose, exact_state = exact.step(pose, exact.encoder_gates(encoding), state)
    new_pose, new_state = stepper.step(pose, stepper.encoder_gates(encoding), state)
    pairs = [(new_pose, exact_pose), *zip(sum(new_state, ()), sum(exact_state, ()), strict=True)]
    return max(relative_error(approximate, reference) for approximate, reference in pairs)


# Bounds on `worst_step_error` of a correct int8 stepper of `small_net`, per activation path (which
# path runs depends on the CPU: 8 bits needs VNNI, see gesture/decoding/int8_step.py). Measured on
# both conditionings: 8-bit 0.0025 (AVX-512 VNNI Xeon), 7-bit 0.0045 (the same on the Xeon and on
# the AVX2-only kernel, which cannot overflow with 7 bits). One LSTM matrix scaled by 1.05 gives
# at least 0.0071 (8-bit) / 0.0078 (7-bit), one with its gate blocks transposed at least 0.19:
# test_int8_step_bound_catches_a_wrong_weight checks that each such bug fails its path's bound.
ONE_STEP_BOUND = {8: 0.004, 7: 0.006}


def activation_paths() -> list[bool]:
    """The `reduce_range` values this CPU can run: True (7 bits) always, False (8 bits) with VNNI."""
    return [True, False] if int8_engine_available() and full_range_is_exact() else [True]


@needs_int8
@pytest.mark.parametrize("conditioning", ["concat", "add"])
@pytest.mark.parametrize("reduce_range", activation_paths())
def test_int8_step_is_close_to_float32(conditioning: str, reduce_range: bool) -> None:
    net = small_net(conditioning=conditioning)
    int8 = Int8FrameStepper(net.decoder, reduce_range=reduce_range)
    error = worst_step_error(int8, net.decoder)
    assert error < ONE_STEP_BOUND[int8.activation_bits]
    # ... and not zero: the products really are quantized
    assert error > 1e-4


def transpose_gate_blocks(weight: torch.Tensor) -> torch.Tensor:
    """A `(4H, H)` LSTM matrix with each gate's `(H, H)` block transposed."""
    return torch.cat([block.t() for block in weight.split(weight.shape[1])])


@needs_int8
@pytest.mark.parametrize("reduce_range", activation_paths())
@pytest.mark.parametrize("bug", ["transposed", "scaled by 1.05"])
@pytest.mark.parametrize(
    "matrix", ["weight_hh_l0", "weight_ih_l1", "weight_hh_l1", "weight_ih_l2", "weight_hh_l2"]
)
def test_int8_step_bound_catches_a_wrong_weight(matrix: str, bug: str, reduce_range: bool) -> None:
    """An int8 stepper built on a wrong LSTM matrix fails the bound of its activation path."""
    right, wrong = small_net().decoder, small_net().decoder
    weight = getattr(wrong.lstm, matrix)
    with torch.no_grad():
        weight.copy_(transpose_gate_blocks(weight) if bug == "transposed" else weight * 1.05)
    int8 = Int8FrameStepper(wrong, reduce_range=reduce_range)
    assert worst_step_error(int8, right) > ONE_STEP_BOUND[int8.activation_bits]


@needs_int8
@pytest.mark.skipif(
    int8_engine_available() and full_range_is_exact(), reason="this CPU has VNNI: 8 bits are safe"
)
def test_int8_refuses_8_bit_activations_without_vnni() -> None:
    with pytest.raises(ValueError, match="no VNNI"):
        Int8FrameStepper(small_net().decoder, reduce_range=False)


@needs_int8
def test_int8_batch_mates_do_not_change_a_sequence() -> None:
    """The range pins fix every product's activation scale, so a sequence's result is the same
    whatever shares its batch (here: a batch mate with hidden states near +-1)."""
    net = small_net()
    stepper = Int8FrameStepper(net.decoder)
    pose, encoding = torch.randn(1, 10), torch.randn(1, 16)
    state = random_state(net.decoder, 1, seed=2)
    alone, _ = stepper.step(pose, stepper.encoder_gates(encoding), state)
    hidden, cell = to_lstm_state(state)
    mate_state = to_step_state(
        (torch.cat([hidden, hidden.sign() * 0.999], dim=1), torch.cat([cell, cell], dim=1))
    )
    together, _ = stepper.step(
        torch.cat([pose, 50 * pose]), stepper.encoder_gates(torch.cat([encoding, -encoding])), mate_state
    )
    torch.testing.assert_close(together[:1], alone, atol=1e-5, rtol=1e-5)


@needs_int8
def test_int8_reads_about_a_third_of_the_bytes_and_chooses_its_range() -> None:
    net = small_net(hidden=256, layers=3)
    int8, exact = Int8FrameStepper(net.decoder), FrameStepper(net.decoder)
    assert weight_bytes_per_frame(exact) - layer_bytes(exact) == weight_bytes_per_frame(int8) - layer_bytes(
        int8
    )
    assert layer_bytes(int8) < 0.27 * layer_bytes(exact)
    assert int8.reduce_range == (not full_range_is_exact())
    assert int8.activation_bits == (8 if full_range_is_exact() else 7)


@needs_int8
def test_int8_decoding_follows_float32_over_a_sequence() -> None:
    net = small_net()
    audio = torch.randn(2, 90, 6)
    start = torch.zeros(2, 10)
    exact = build_decoding(net, "float32")(net.encode(audio), start)
    int8 = build_decoding(net, "int8")(net.encode(audio), start)
    assert int8.shape == exact.shape
    assert relative_error(int8, exact) < 0.05


def test_build_stepper_refuses_unknown_weights() -> None:
    with pytest.raises(ValueError, match="float16"):
        build_stepper(small_net().decoder, "float16")


@pytest.mark.parametrize("frames", [1, 7, 32])
def test_graphed_blocks_run_eagerly_equal_plain_decoding(frames: int) -> None:
    """The block runner's static tensors carry pose and state exactly as the plain loop does, over
    lengths that end inside a block; the same runner is reused for a second input and batch size."""
    net = small_net()
    runner = GraphedDecoding(FrameStepper(net.decoder), frames, capture=False)
    for batch, length in ((2, 45), (2, 13), (3, 45)):
        encoding = net.encode(torch.randn(batch, length, 6))
        start = torch.randn(batch, 10)
        torch.testing.assert_close(
            runner.decode(encoding, start),
            decode(FrameStepper(net.decoder), encoding, start),
            atol=1e-6,
            rtol=1e-5,
        )
    assert sorted(runner.steps.blocks) == [(2, frames), (3, frames)]


def test_graphed_decoding_refuses_empty_blocks() -> None:
    with pytest.raises(ValueError, match="at least 1"):
        GraphedDecoding(FrameStepper(small_net().decoder), 0)


def test_cuda_graph_frames_are_ignored_off_cuda() -> None:
    net = small_net()
    decoding = build_decoding(net, "float32", cuda_graph_frames=16)
    assert not isinstance(getattr(decoding, "__self__", None), GraphedDecoding)
    encoding, start = net.encode(torch.randn(1, 20, 6)), torch.zeros(1, 10)
    torch.testing.assert_close(decoding(encoding, start), decode(FrameStepper(net.decoder), encoding, start))


@pytest.mark.skipif(not torch.cuda.is_available(), reason="CUDA graphs need a CUDA device")
def test_cuda_graph_decoding_equals_plain_decoding_on_cuda() -> None:
    net = small_net().cuda()
    decoding = build_decoding(net, "float32", cuda_graph_frames=8)
    assert isinstance(decoding.__self__, GraphedDecoding)
    encoding = net.encode(torch.randn(2, 45, 6, device="cuda"))
    start = torch.randn(2, 10, device="cuda")
    plain = decode(FrameStepper(net.decoder), encoding, start)
    torch.testing.assert_close(decoding(encoding, start), plain, atol=1e-4, rtol=1e-4)


@pytest.mark.parametrize("weights", ["float32", pytest.param("int8", marks=needs_int8)])
def test_steps_ignore_autocast(weights: str) -> None:
    """Mixed-precision training runs the look-ahead and free-running validation under autocast:
    a step still computes in the snapshot's precision (the in-place products would fail on
    bfloat16 gates) and gives what it gives outside autocast, also from bfloat16 inputs."""
    net = small_net()
    stepper = build_stepper(net.decoder, weights)
    pose, encoding = torch.randn(2, 10), torch.randn(2, 16)
    state = random_state(net.decoder, 2, seed=7)
    expected, _ = stepper.step(pose, stepper.encoder_gates(encoding), state)
    with torch.autocast("cpu", dtype=torch.bfloat16):
        same, _ = stepper.step(pose, stepper.encoder_gates(encoding), state)
        gates = stepper.encoder_gates(encoding.bfloat16())
        from_bfloat16, _ = stepper.step(pose.bfloat16(), gates, state)
    torch.testing.assert_close(same, expected, atol=0, rtol=0)
    assert gates.dtype == from_bfloat16.dtype == torch.float32
    torch.testing.assert_close(from_bfloat16, expected, atol=0.05, rtol=0.05)
