"""The hybrid seq2seq net: size at paper config, the exact-and-fast curriculum forward against a
naive frame-by-frame loop (outputs and gradients), and windowed free-running generation."""

from __future__ import annotations

import pytest
import torch

from experiments.configs import paper_net
from gesture.decoding import build_decoding
from gesture.decoding.cuda_graphs import GraphedSteps
from gesture.decoding.float_step import FrameStepper
from gesture.decoding.frame_loop import EagerSteps, decode
from gesture.decoding.look_ahead import LookAheadSteps
from gesture.model.decoder import LSTMDecoder
from gesture.model.encoder import TransformerEncoder
from gesture.model.seq2seq import (
    HybridSeq2Seq,
    crossfade_weights,
    encoder_windows,
    look_ahead_runs,
    prediction_segments,
)
from gesture.training.module import masked_l1


def small_net(
    conditioning: str = "concat", dropout: float = 0.0, window: int = 40, overlap: int = 10
) -> HybridSeq2Seq:
    torch.manual_seed(0)
    encoder = TransformerEncoder(
        audio_dim=6,
        model_dim=8,
        num_blocks=2,
        num_heads=2,
        key_dim=5,
        value_dim=3,
        feedforward_dim=16,
        dropout=dropout,
    )
    decoder = LSTMDecoder(
        pose_dim=7,
        encoding_dim=8,
        pose_embedding_dim=5,
        hidden_size=9,
        num_layers=3,
        conditioning=conditioning,
    )
    return HybridSeq2Seq(encoder, decoder, encoder_window=window, encoder_overlap=overlap)


def pattern_of(length: int, p: int, q: int) -> torch.Tensor:
    """p self-fed then q teacher-forced frames, repeated (written out here, apart from the library)."""
    return torch.tensor([p == 0 or t % (p + q) >= p for t in range(length)])


def reference_forward(
    net: HybridSeq2Seq,
    audio: torch.Tensor,
    poses: torch.Tensor,
    padding_mask: torch.Tensor | None,
    pattern: torch.Tensor,
    start_pose: torch.Tensor,
) -> torch.Tensor:
    """The naive loop: every frame a one-frame call of the same LSTM, feeding the ground truth of
    frame t-1 where pattern[t] is True, else the previous output, detached."""
    encoding = net.encoder(audio, padding_mask)
    return reference_decode(net, encoding, poses, pattern, start_pose)


def reference_decode(
    net: HybridSeq2Seq,
    encoding: torch.Tensor,
    poses: torch.Tensor | None,
    pattern: torch.Tensor,
    start_pose: torch.Tensor,
) -> torch.Tensor:
    decoder = net.decoder
    batch, frames = encoding.shape[:2]
    state = (
        torch.zeros(decoder.lstm.num_layers, batch, decoder.lstm.hidden_size),
        torch.zeros(decoder.lstm.num_layers, batch, decoder.lstm.hidden_size),
    )
    outputs: list[torch.Tensor] = []
    for t in range(frames):
        if t == 0:
            previous = start_pose
        elif pattern[t]:
            previous = poses[:, t - 1]
        else:
            previous = outputs[-1].detach()
        hidden, state = decoder.lstm(decoder.lstm_input(previous, encoding[:, t])[:, None], state)
        outputs.append(decoder.output(hidden[:, 0]))
    return torch.stack(outputs, dim=1)


def outputs_and_gradients(net: HybridSeq2Seq, run) -> tuple[torch.Tensor, list[torch.Tensor]]:
    net.zero_grad()
    output = run()
    weights = torch.linspace(-1.0, 1.0, output.numel()).view_as(output)
    (output * weights).sum().backward()
    return output.detach(), [p.grad.clone() for p in net.parameters()]


def batch(frames: int = 29, seed: int = 3) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    generator = torch.Generator().manual_seed(seed)
    audio = torch.randn(3, frames, 6, generator=generator)
    poses = torch.randn(3, frames, 7, generator=generator)
    padding = torch.zeros(3, frames, dtype=torch.bool)
    padding[1, frames - 6 :] = True
    padding[2, frames - 1 :] = True
    return audio, poses, padding


def test_paper_size_net_has_about_24m_parameters() -> None:
    net = paper_net()
    assert isinstance(net, HybridSeq2Seq)
    count = sum(p.numel() for p in net.parameters())
    print(f"paper-size HybridSeq2Seq: {count:,} parameters")

    def linear(inputs: int, outputs: int) -> int:
        return inputs * outputs + outputs

    inner = 8 * 64
    block = 3 * linear(128, inner) + linear(inner, 128) + linear(128, 1024) + linear(1024, 128) + 2 * 2 * 128
    lstm = sum(4 * 1024 * (inputs + 1024) + 2 * 4 * 1024 for inputs in (200 + 128, 1024, 1024))
    expected = linear(40, 128) + 2 * block + linear(672, 200) + lstm + linear(1024, 672)
    assert count == expected
    assert 23.5e6 < count < 25e6


@pytest.mark.parametrize("conditioning", ["concat", "add"])
@pytest.mark.parametrize(
    ("p", "q"),
    [(0, 10), (1, 1), (3, 2), (4, 7), (10, 3), (2, 30), (5, 0)],
    ids=[
        "p0",
        "p1q1",
        "p3q2-cut-teacher",
        "p4q7-cut-teacher",
        "p10q3-cut-self-fed",
        "one-self-fed-span",
        "all-self-fed",
    ],
)
def test_curriculum_forward_equals_frame_by_frame_stepping(conditioning: str, p: int, q: int) -> None:
    net = small_net(conditioning)
    audio, poses, padding = batch()
    pattern = pattern_of(29, p, q)
    teacher_mask = pattern[None].expand(3, 29)
    start = torch.randn(3, 7, generator=torch.Generator().manual_seed(9))
    fast, fast_grads = outputs_and_gradients(
        net, lambda: net(audio, poses, padding, teacher_mask, start, LookAheadSteps())
    )
    naive, naive_grads = outputs_and_gradients(
        net, lambda: reference_forward(net, audio, poses, padding, pattern, start)
    )
    torch.testing.assert_close(fast, naive, atol=1e-5, rtol=0)
    for fast_grad, naive_grad in zip(fast_grads, naive_grads, strict=True):
        torch.testing.assert_close(fast_grad, naive_grad, atol=1e-5, rtol=0)


def test_self_fed_frames_change_what_follows_them() -> None:
    net = small_net()
    audio, poses, padding = batch()
    teacher = net(audio, poses, padding, None)
    pattern = pattern_of(29, 3, 4)
    curriculum = net(audio, poses, padding, pattern[None].expand(3, 29), look_ahead=LookAheadSteps())
    first_self_fed = 1  # frame 0 is fed the start pose either way
    torch.testing.assert_close(curriculum[:, :first_self_fed], teacher[:, :first_self_fed])
    assert not torch.allclose(curriculum[:, first_self_fed:], teacher[:, first_self_fed:])
    torch.testing.assert_close(net(audio, poses, padding, torch.ones(3, 29, dtype=torch.bool)), teacher)


def test_curriculum_forward_with_dropout_uses_the_encoder_once() -> None:
    net = small_net(dropout=0.3).train()
    audio, poses, padding = batch()
    pattern = pattern_of(29, 2, 3)
    torch.manual_seed(5)
    fast = net(audio, poses, padding, pattern[None].expand(3, 29), look_ahead=LookAheadSteps())
    torch.manual_seed(5)
    naive = reference_forward(net, audio, poses, padding, pattern, torch.zeros(3, 7))
    torch.testing.assert_close(fast, naive, atol=1e-5, rtol=0)


def test_teacher_mask_must_be_the_same_across_the_batch() -> None:
    net = small_net()
    audio, poses, padding = batch()
    mask = pattern_of(29, 2, 2)[None].repeat(3, 1)
    mask[1, 5] = ~mask[1, 5]
    with pytest.raises(ValueError, match="same for every sequence"):
        net(audio, poses, padding, mask)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda a, p, m: (a[..., :5], p, m), "audio must be"),
        (lambda a, p, m: (a, p[:, :-1], m), "poses must be"),
        (lambda a, p, m: (a[:, :0], p[:, :0], m[:, :0]), "T >= 1"),
        (lambda a, p, m: (a, p, m.float()), "padding_mask must be bool"),
    ],
)
def test_bad_inputs_are_refused(change, message: str) -> None:
    net = small_net()
    audio, poses, padding = change(*batch())
    with pytest.raises(ValueError, match=message):
        net(audio, poses, padding)


def test_self_fed_frames_need_a_look_ahead() -> None:
    audio, poses, padding = batch()
    with pytest.raises(ValueError, match="needs a look_ahead"):
        small_net()(audio, poses, padding, pattern_of(29, 2, 2)[None].expand(3, 29))


def test_generate_equals_the_naive_free_running_loop() -> None:
    net = small_net().eval()
    audio, poses, padding = batch()
    start = torch.randn(3, 7, generator=torch.Generator().manual_seed(4))
    generated = net.generate(audio, start, build_decoding(net), padding)
    with torch.no_grad():
        naive = reference_forward(net, audio, poses, padding, torch.zeros(29, dtype=torch.bool), start)
        self_fed_forward = net(
            audio, poses, padding, torch.zeros(3, 29, dtype=torch.bool), start, LookAheadSteps()
        )
    torch.testing.assert_close(generated, naive, atol=1e-5, rtol=0)
    torch.testing.assert_close(generated, self_fed_forward, atol=1e-5, rtol=0)


def test_long_inputs_are_windowed_for_the_encoder_and_continuous_for_the_decoder() -> None:
    net = small_net(window=20, overlap=6).eval()
    frames = 95
    audio = torch.randn(2, frames, 6, generator=torch.Generator().manual_seed(2))
    start = torch.zeros(2, 7)
    with torch.no_grad():
        encoding = net.encode(audio)
        windows = encoder_windows(frames, 20, 6)
        alone = [net.encoder(audio[:, first:last]) for first, last in windows]
        for (first, last), (next_first, _), z, z_next in zip(
            windows, windows[1:], alone, alone[1:], strict=False
        ):
            # Outside the overlaps a frame's encoding is its window's own; inside, a blend of both.
            torch.testing.assert_close(encoding[:, first + 6 : next_first], z[:, 6 : next_first - first])
            mixed = encoding[:, next_first:last]
            lower = torch.minimum(z[:, next_first - first :], z_next[:, : last - next_first]) - 1e-6
            upper = torch.maximum(z[:, next_first - first :], z_next[:, : last - next_first]) + 1e-6
            assert bool(((mixed >= lower) & (mixed <= upper)).all())
        naive = reference_decode(net, encoding, None, torch.zeros(frames, dtype=torch.bool), start)
    generated = net.generate(audio, start, build_decoding(net))
    assert generated.shape == (2, frames, 7)
    torch.testing.assert_close(generated, naive, atol=1e-5, rtol=0)
    with torch.no_grad():
        torch.testing.assert_close(net.encode(audio[:, :20]), net.encoder(audio[:, :20]))


@pytest.mark.parametrize("length", [9, 15, 20, 27, 33, 40])
def test_a_sequence_padded_into_a_batch_longer_than_the_window_is_encoded_as_alone(length: int) -> None:
    """Window plan and cross-fade follow each sequence's own length: padded beside a 70-frame
    sequence (4 windows of 20), a shorter one gets the encoding, predictions and loss it gets alone."""
    net = small_net(window=20, overlap=6).eval()
    generator = torch.Generator().manual_seed(length)
    audio, poses = torch.randn(2, 70, 6, generator=generator), torch.randn(2, 70, 7, generator=generator)
    padding = torch.zeros(2, 70, dtype=torch.bool)
    padding[1, length:] = True
    alone = (audio[1:, :length], poses[1:, :length], padding[1:, :length])
    with torch.no_grad():
        torch.testing.assert_close(
            net.encode(audio, padding)[1, :length], net.encode(alone[0])[0], atol=1e-6, rtol=0
        )
        batched = net(audio, poses, padding)
        torch.testing.assert_close(batched[1, :length], net(*alone)[0], atol=1e-6, rtol=0)
        torch.testing.assert_close(
            masked_l1(batched[1:], poses[1:], padding[1:]), masked_l1(net(*alone), alone[1], alone[2])
        )
        torch.testing.assert_close(net.encode(audio, padding)[0], net.encode(audio[:1])[0])
    generated = net.generate(audio, torch.zeros(2, 7), build_decoding(net), padding)
    torch.testing.assert_close(
        generated[1, :length],
        net.generate(alone[0], torch.zeros(1, 7), build_decoding(net))[0],
        atol=1e-6,
        rtol=0,
    )
    assert torch.isfinite(generated).all()


def test_windowed_encoding_refuses_padding_before_real_frames() -> None:
    padding = torch.zeros(2, 50, dtype=torch.bool)
    padding[1, 10] = True
    with pytest.raises(ValueError, match="padding must come after"):
        small_net(window=20, overlap=6).encode(torch.randn(2, 50, 6), padding)


@pytest.mark.parametrize(("window", "overlap"), [(20, 6), (20, 7), (900, 150), (10, 1), (10, 5)])
def test_encoder_windows_overlap_by_exactly_overlap_and_weights_sum_to_one(window: int, overlap: int) -> None:
    for length in range(window + 1, 4 * window):
        windows = encoder_windows(length, window, overlap)
        assert windows[0][0] == 0 and windows[-1][1] == length
        total = torch.zeros(length)
        for (start, stop), (next_start, _) in zip(windows, windows[1:], strict=False):
            assert stop - start == window and stop - next_start == overlap
        for start, stop in windows:
            assert 0 < stop - start <= window
            total[start:stop] += crossfade_weights(start, stop, length, overlap)
        torch.testing.assert_close(total, torch.ones(length))


def test_windowed_encoding_has_no_seam() -> None:
    net = small_net(window=20, overlap=6).eval()
    audio = torch.randn(1, 200, 6, generator=torch.Generator().manual_seed(4)).cumsum(1) * 0.05
    with torch.no_grad():
        steps = net.encode(audio).diff(dim=1).norm(dim=-1)[0]
    seams = [start for start, _ in encoder_windows(200, 20, 6)[1:]]
    assert steps[seams].max() < 3 * steps.median()


def test_prediction_segments_run_each_known_input_range_in_one_call() -> None:
    pattern = torch.tensor([False, False, False, True, True, False, True, False, False, True])
    assert prediction_segments(pattern) == [(0, 1), (1, 2), (2, 5), (5, 7), (7, 8)]
    pattern = pattern_of(50, 10, 10)
    segments = prediction_segments(pattern)
    assert [stop - start for start, stop in segments] == [1] * 9 + [11] + [1] * 9 + [11] + [1] * 9
    for start, stop in segments:
        assert not pattern[stop]
        assert start == 0 or not pattern[start]
        assert pattern[start + 1 : stop].all()


def test_look_ahead_runs_join_consecutive_single_frames() -> None:
    pattern = torch.tensor([False, False, False, True, True, False, True, False, False, True])
    assert look_ahead_runs(pattern) == [(0, 2, True), (2, 5, False), (5, 7, False), (7, 8, True)]
    runs = look_ahead_runs(pattern_of(50, 10, 10))
    assert runs == [(0, 9, True), (9, 20, False), (20, 29, True), (29, 40, False), (40, 49, True)]


@pytest.mark.parametrize(("p", "q"), [(1, 1), (3, 2), (10, 3), (5, 0)])
def test_graphed_look_ahead_blocks_equal_eager_steps(p: int, q: int) -> None:
    """The CUDA-graph runner's static blocks, run eagerly here, find the same self-fed poses as
    one step call per frame (a block is reused for every run of the same length)."""
    net = small_net().eval()
    audio, poses, _ = batch()
    encoding = net.encoder(audio)
    previous = torch.cat([torch.zeros(3, 1, 7), poses[:, :-1]], dim=1)
    pattern = pattern_of(29, p, q)
    with torch.no_grad():
        eager = net._with_self_fed_poses(previous, encoding, pattern, EagerSteps(FrameStepper(net.decoder)))
        graphed_steps = GraphedSteps(FrameStepper(net.decoder), capture=False)
        graphed = net._with_self_fed_poses(previous, encoding, pattern, graphed_steps)
    torch.testing.assert_close(graphed, eager, atol=1e-6, rtol=1e-5)
    lengths = {stop - start for start, stop, stepped in look_ahead_runs(pattern) if stepped}
    assert sorted(frames for _, frames in graphed_steps.blocks) == sorted(lengths)


def test_refreshed_stepper_keeps_its_tensors_and_takes_the_new_weights() -> None:
    net = small_net()
    stepper = FrameStepper(net.decoder)
    addresses = [w.data_ptr() for w in stepper.recurrent_weights]
    with torch.no_grad():
        for parameter in net.decoder.parameters():
            parameter.add_(0.1 * torch.randn_like(parameter))
    stepper.refresh(net.decoder)
    assert [w.data_ptr() for w in stepper.recurrent_weights] == addresses
    fresh = FrameStepper(net.decoder)
    pose, encoding = torch.randn(2, 7), torch.randn(2, 8)
    state = fresh.initial_state(2, pose)
    torch.testing.assert_close(
        stepper.step(pose, stepper.encoder_gates(encoding), state)[0],
        fresh.step(pose, fresh.encoder_gates(encoding), state)[0],
    )
    with pytest.raises(ValueError, match="another decoder size"):
        stepper.refresh(LSTMDecoder(7, 8, 5, 11, 3))


def test_curriculum_forward_and_decoding_run_under_mixed_precision() -> None:
    """Mixed-precision training runs the look-ahead and free-running validation under autocast:
    the curriculum forward lands near its float32 result and keeps its gradients; decoding steps
    ignore autocast."""
    net = small_net().eval()
    audio, poses, padding = batch()
    mask = pattern_of(29, 4, 3)[None].expand(3, 29)
    reference = net(audio, poses, padding, mask, look_ahead=LookAheadSteps()).detach()
    encoding, start = net.encode(audio).detach(), torch.zeros(3, 7)
    with torch.autocast("cpu", dtype=torch.bfloat16):
        mixed = net(audio, poses, padding, mask, look_ahead=LookAheadSteps())
        decoded = decode(FrameStepper(net.decoder), encoding, start)
    assert mixed.dtype == torch.bfloat16
    assert float((mixed.detach().float() - reference).norm() / reference.norm()) < 0.05
    mixed.float().abs().mean().backward()
    assert all(p.grad is not None and torch.isfinite(p.grad).all() for p in net.decoder.parameters())
    torch.testing.assert_close(decoded, decode(FrameStepper(net.decoder), encoding, start), atol=0, rtol=0)


@pytest.mark.skipif(not torch.cuda.is_available(), reason="CUDA graphs need a CUDA device")
def test_cuda_graph_look_ahead_equals_eager_look_ahead_on_cuda() -> None:
    net = small_net().cuda().eval()
    audio, poses, padding = (t.cuda() for t in batch())
    mask = pattern_of(29, 4, 3).cuda()[None].expand(3, 29)
    graphed = net(audio, poses, padding, mask, look_ahead=LookAheadSteps())
    eager = net(audio, poses, padding, mask, look_ahead=LookAheadSteps(cuda_graphs=False))
    torch.testing.assert_close(graphed, eager, atol=1e-4, rtol=1e-4)


def test_net_settings_are_checked() -> None:
    encoder = TransformerEncoder(6, 8, 1, 2, 4, 4, 16, 0.0)
    with pytest.raises(ValueError, match="encoding_dim"):
        HybridSeq2Seq(encoder, LSTMDecoder(7, 9, 5, 9, 1), 40, 10)
    with pytest.raises(ValueError, match="encoder_overlap"):
        HybridSeq2Seq(encoder, LSTMDecoder(7, 8, 5, 9, 1), 40, 40)
