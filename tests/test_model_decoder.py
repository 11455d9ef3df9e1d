"""The LSTM decoder: fused spans equal frame-by-frame runs; conditioning modes; the float32 stepper."""

from __future__ import annotations

import logging

import pytest
import torch

from gesture.decoding.float_step import FrameStepper
from gesture.decoding.lstm_state import to_lstm_state, to_step_state
from gesture.model.decoder import LSTMDecoder


def small_decoder(conditioning: str) -> LSTMDecoder:
    torch.manual_seed(0)
    return LSTMDecoder(
        pose_dim=7,
        encoding_dim=4,
        pose_embedding_dim=5,
        hidden_size=9,
        num_layers=3,
        conditioning=conditioning,
    )


@pytest.mark.parametrize("conditioning", ["concat", "add"])
def test_fused_run_equals_one_frame_runs_and_carries_the_state(conditioning: str) -> None:
    decoder = small_decoder(conditioning)
    previous, encoding = torch.randn(2, 13, 7), torch.randn(2, 13, 4)
    state = decoder.initial_state(2, previous)
    fused_head, state_head = decoder.run(previous[:, :6], encoding[:, :6], state)
    fused_tail, fused_state = decoder.run(previous[:, 6:], encoding[:, 6:], state_head)
    stepped = []
    for t in range(13):
        pose, state = decoder.run(previous[:, t : t + 1], encoding[:, t : t + 1], state)
        stepped.append(pose)
    torch.testing.assert_close(
        torch.cat([fused_head, fused_tail], 1), torch.cat(stepped, 1), atol=1e-6, rtol=1e-5
    )
    torch.testing.assert_close(fused_state, state, atol=1e-6, rtol=1e-5)


def test_conditioning_sets_the_lstm_input_width() -> None:
    assert small_decoder("concat").lstm.input_size == 5 + 4
    add = small_decoder("add")
    assert add.lstm.input_size == 5
    assert add.encoding_projection is not None and add.encoding_projection.out_features == 5


def test_conditioning_changes_with_the_encoding() -> None:
    for conditioning in ("concat", "add"):
        decoder = small_decoder(conditioning)
        previous = torch.randn(2, 5, 7)
        state = decoder.initial_state(2, previous)
        first, _ = decoder.run(previous, torch.zeros(2, 5, 4), state)
        second, _ = decoder.run(previous, torch.ones(2, 5, 4), state)
        assert not torch.allclose(first, second)


def test_unknown_conditioning_is_refused() -> None:
    with pytest.raises(ValueError, match="conditioning"):
        small_decoder("film")


def float32_fallbacks(caplog: pytest.LogCaptureFixture) -> list[str]:
    return [r.message for r in caplog.records if r.name == "gesture.model.decoder" and "float32" in r.message]


@pytest.mark.parametrize("dtype", [torch.bfloat16, torch.float16])
def test_fused_run_works_under_autocast_on_every_cpu(dtype: torch.dtype, caplog) -> None:
    """Mixed-precision training on a CPU whose oneDNN has no LSTM in `dtype` (bfloat16 without
    AVX-512, float16 with gradients on the CPUs we have): the fused LSTM runs in float32 inside
    autocast, with one warning for the whole run (with and without gradients); elsewhere it runs
    in `dtype`. Either way the
    result is close to float32's and the gradients reach every weight."""
    decoder = small_decoder("concat")
    previous, encoding = torch.randn(2, 13, 7), torch.randn(2, 13, 4)
    expected, _ = decoder.run(previous, encoding, decoder.initial_state(2, previous))
    with caplog.at_level(logging.WARNING, logger="gesture.model.decoder"):
        for _ in range(3):
            with torch.autocast("cpu", dtype=dtype):
                with torch.no_grad():
                    decoder.run(previous, encoding, decoder.initial_state(2, previous))
                mixed, (hidden, cell) = decoder.run(previous, encoding, decoder.initial_state(2, previous))
            mixed.float().abs().mean().backward()
    assert mixed.dtype == dtype
    assert float((mixed.float() - expected).norm() / expected.norm()) < 0.05
    assert all(p.grad is not None and torch.isfinite(p.grad).all() for p in decoder.parameters())
    fallbacks = float32_fallbacks(caplog)
    assert len(fallbacks) <= 1
    assert hidden.dtype == (torch.float32 if fallbacks else dtype)


def test_fused_run_passes_other_errors_on(monkeypatch, caplog) -> None:
    """Only oneDNN's refusal of a lower-precision LSTM is caught; any other error is the caller's."""
    decoder = small_decoder("concat")

    def broken(*_args, **_kwargs):
        raise RuntimeError("input.size(-1) must be equal to input_size")

    monkeypatch.setattr(decoder.lstm, "forward", broken)
    previous, encoding = torch.randn(2, 3, 7), torch.randn(2, 3, 4)
    with torch.autocast("cpu", dtype=torch.bfloat16), pytest.raises(RuntimeError, match="input_size"):
        decoder.run(previous, encoding, decoder.initial_state(2, previous))
    assert not float32_fallbacks(caplog)


@pytest.mark.parametrize("conditioning", ["concat", "add"])
def test_frame_stepper_equals_one_frame_decoder_runs(conditioning: str) -> None:
    decoder = small_decoder(conditioning)
    stepper = FrameStepper(decoder)
    encoding = torch.randn(2, 6, 4)
    gates = stepper.encoder_gates(encoding)
    assert gates.shape == (2, 6, 4 * 9)
    reference_state = decoder.initial_state(2, encoding)
    fast_state = to_step_state(reference_state)
    reference_pose = fast_pose = torch.randn(2, 7)
    for t in range(6):
        before = to_lstm_state(fast_state)
        fast_pose, new_state = stepper.step(fast_pose, gates[:, t], fast_state)
        torch.testing.assert_close(to_lstm_state(fast_state), before)
        fast_state = new_state
        with torch.no_grad():
            reference_pose, reference_state = decoder.run(
                reference_pose[:, None], encoding[:, t : t + 1], reference_state
            )
            reference_pose = reference_pose[:, 0]
        torch.testing.assert_close(fast_pose, reference_pose, atol=1e-6, rtol=1e-5)
        torch.testing.assert_close(to_lstm_state(fast_state), reference_state, atol=1e-6, rtol=1e-5)


def test_frame_stepper_keeps_a_snapshot_of_the_weights() -> None:
    decoder = small_decoder("concat")
    stepper = FrameStepper(decoder)
    encoding, pose = torch.randn(2, 4), torch.randn(2, 7)
    state = stepper.initial_state(2, encoding)
    before, _ = stepper.step(pose, stepper.encoder_gates(encoding), state)
    with torch.no_grad():
        decoder.output.bias.add_(1.0)
    after, _ = stepper.step(pose, stepper.encoder_gates(encoding), state)
    torch.testing.assert_close(before, after)
    assert not torch.allclose(
        FrameStepper(decoder).step(pose, stepper.encoder_gates(encoding), state)[0], before
    )
