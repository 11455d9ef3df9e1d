"""How generation runs the autoregressive loop: which stepper, and on CUDA whether in captured graphs.

`build_decoding(net, weights, cuda_graph_frames)` returns a function `(encoding, start_pose) ->
poses` that the generator calls for every batch:
- `weights="float32"`: `FrameStepper`, the net's own arithmetic (up to float rounding);
  `"int8"`: `Int8FrameStepper`, LSTM matrices in int8 (CPU only; faster, approximate).
- on a CUDA device with `cuda_graph_frames > 0`: `GraphedDecoding`, which records that many
  frame steps as one CUDA graph and replays it, so that a frame costs no Python or kernel-launch
  overhead; elsewhere `frame_loop.decode`, one step per frame.
The stepper is built once, so repeated calls do not copy the weights again.
"""

from __future__ import annotations

from functools import partial
from typing import Protocol

from gesture.decoding.cuda_graphs import GraphedDecoding
from gesture.decoding.float_step import FrameStepper, StepDecoder
from gesture.decoding.frame_loop import decode
from gesture.decoding.int8_step import Int8FrameStepper
from gesture.model.seq2seq import Decoding

DECODER_WEIGHTS: tuple[str, ...] = ("float32", "int8")


class DecodingNet(Protocol):
    """What decoding reads of a net (`gesture.model.seq2seq.HybridSeq2Seq` has it): its decoder."""

    decoder: StepDecoder


def build_stepper(decoder: StepDecoder, weights: str) -> FrameStepper:
    """A stepper on a snapshot of `decoder`'s weights, in `weights` ("float32" or "int8")."""
    if weights not in DECODER_WEIGHTS:
        raise ValueError(f"decoder_weights must be one of {DECODER_WEIGHTS}, got {weights!r}")
    return Int8FrameStepper(decoder) if weights == "int8" else FrameStepper(decoder)


def build_decoding(net: DecodingNet, weights: str = "float32", cuda_graph_frames: int = 0) -> Decoding:
    """The decoding function for `net` (see the module docstring); `cuda_graph_frames` is ignored
    unless the net is on a CUDA device."""
    return decoding_with(net, build_stepper(net.decoder, weights), cuda_graph_frames)


def decoding_with(net: DecodingNet, stepper: FrameStepper, cuda_graph_frames: int = 0) -> Decoding:
    """The decoding function for `net` that runs `stepper` (built on `net.decoder`)."""
    if cuda_graph_frames > 0 and net.decoder.output.weight.is_cuda:
        return GraphedDecoding(stepper, cuda_graph_frames).decode
    return partial(decode, stepper)
