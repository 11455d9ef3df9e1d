"""The autoregressive pose decoder: pose embedding, stacked LSTM, linear read-out.

At frame t the decoder reads the previous pose (frame t-1) and the encoder's z_t and predicts the
pose of frame t. `run` runs a span of frames whose previous poses are all known in one fused
`nn.LSTM` call; one frame at a time without gradients (inference, the curriculum's look-ahead), the
fast-decoding engine's steppers (`gesture.decoding`) compute the same up to float rounding.
"""

from __future__ import annotations

import logging
from typing import Literal

import torch
from torch import nn

from gesture.errors import InputError

log = logging.getLogger(__name__)

LSTMState = tuple[torch.Tensor, torch.Tensor]
"""`(h, c)`, each `(num_layers, B, hidden_size)`, as `nn.LSTM` takes and returns it."""

Conditioning = Literal["concat", "add"]
CONDITIONINGS: tuple[str, ...] = ("concat", "add")

ONEDNN_REFUSAL = "could not create a primitive descriptor for the LSTM"
"""How oneDNN's error starts when it has no fused LSTM for a dtype on this CPU (e.g. bfloat16
without AVX-512, float16 with gradients)."""


def autocast_runs_cudnn_lstm_in_half(lstm_input: torch.Tensor) -> bool:
    """Whether CUDA autocast is on for `lstm_input` with a dtype other than float16.

    PyTorch's autocast wrapper of cuDNN RNNs (aten/src/ATen/cudnn/AutocastRNN.cpp) casts input,
    weights and state to float16 whatever the autocast dtype, so under `bf16-mixed` the LSTM would
    run in float16, with bfloat16's loss scaling (none) and float16's range: overflow becomes inf.
    """
    return (
        lstm_input.is_cuda
        and torch.is_autocast_enabled("cuda")
        and torch.get_autocast_dtype("cuda") != torch.float16
    )


class LSTMDecoder(nn.Module):
    """Previous pose `(.., pose_dim)` and encoding `(.., encoding_dim)` -> pose `(.., pose_dim)`.

    The previous pose is embedded by a Linear(pose_dim -> pose_embedding_dim). `conditioning`
    says how z_t joins it: "concat" (the paper) feeds [embedding, z_t] to the LSTM; "add" projects
    z_t by a Linear(encoding_dim -> pose_embedding_dim) and adds it to the embedding. Then
    `num_layers` LSTM layers of `hidden_size` units and a Linear(hidden_size -> pose_dim).
    """

    def __init__(
        self,
        pose_dim: int,
        encoding_dim: int,
        pose_embedding_dim: int,
        hidden_size: int,
        num_layers: int,
        conditioning: Conditioning = "concat",
    ) -> None:
        super().__init__()
        if conditioning not in CONDITIONINGS:
            raise InputError(
                f"model.decoder.conditioning must be one of {CONDITIONINGS}, got {conditioning!r}"
            )
        self.pose_dim = pose_dim
        self.encoding_dim = encoding_dim
        self.conditioning = conditioning
        self.pose_embedding = nn.Linear(pose_dim, pose_embedding_dim)
        self.encoding_projection = (
            nn.Linear(encoding_dim, pose_embedding_dim) if conditioning == "add" else None
        )
        input_dim = pose_embedding_dim + encoding_dim if conditioning == "concat" else pose_embedding_dim
        self.lstm = nn.LSTM(input_dim, hidden_size, num_layers, batch_first=True)
        self.output = nn.Linear(hidden_size, pose_dim)
        # (autocast dtype, gradients on) pairs whose fused CPU LSTM oneDNN refused: run in float32.
        self._float32_under_autocast: set[tuple[torch.dtype, bool]] = set()

    def initial_state(self, batch_size: int, like: torch.Tensor) -> LSTMState:
        """Zero `(h, c)` for `batch_size` sequences, on `like`'s device and dtype."""
        shape = (self.lstm.num_layers, batch_size, self.lstm.hidden_size)
        zeros = torch.zeros(shape, device=like.device, dtype=like.dtype)
        return zeros, zeros.clone()

    def lstm_input(self, previous_poses: torch.Tensor, encoding: torch.Tensor) -> torch.Tensor:
        """`(.., pose_dim)` and `(.., encoding_dim)` -> the LSTM's input `(.., lstm.input_size)`."""
        embedded = self.pose_embedding(previous_poses)
        if self.encoding_projection is None:
            return torch.cat([embedded, encoding], dim=-1)
        return embedded + self.encoding_projection(encoding)

    def run(
        self, previous_poses: torch.Tensor, encoding: torch.Tensor, state: LSTMState
    ) -> tuple[torch.Tensor, LSTMState]:
        """A span of frames in one fused LSTM call.

        `previous_poses (B, S, pose_dim)` (frame t holds the pose fed at t, i.e. of frame t-1),
        `encoding (B, S, encoding_dim)`, `state` before the span -> poses `(B, S, pose_dim)` and
        the state after the span. Under CUDA autocast to bfloat16 (`bf16-mixed`) the LSTM runs in
        float32 (see `autocast_runs_cudnn_lstm_in_half`); the read-out stays under autocast.
        """
        hidden, state = self._fused_lstm(self.lstm_input(previous_poses, encoding), state)
        return self.output(hidden), state

    def _fused_lstm(self, inputs: torch.Tensor, state: LSTMState) -> tuple[torch.Tensor, LSTMState]:
        """`self.lstm(inputs (B, S, input_size), state)`; under CPU autocast in a dtype for which
        this CPU's oneDNN has no LSTM, the call runs in float32 instead (autocast off for it, the
        rest of the net stays mixed), with one warning per dtype for this decoder (with and without
        gradients are separate cases: oneDNN may refuse only one). Under CUDA autocast to bfloat16 it
        always runs in float32 (`autocast_runs_cudnn_lstm_in_half`). The hidden states and `state`
        come back in float32 then."""
        device = inputs.device.type
        if autocast_runs_cudnn_lstm_in_half(inputs):
            return self._float32_lstm(inputs, state)
        mode = (torch.get_autocast_dtype(device), torch.is_grad_enabled())
        if device != "cpu" or not torch.is_autocast_enabled(device):
            return self.lstm(inputs, state)
        if mode not in self._float32_under_autocast:
            try:
                return self.lstm(inputs, state)
            except RuntimeError as error:
                if ONEDNN_REFUSAL not in str(error):
                    raise
            if all(dtype != mode[0] for dtype, _ in self._float32_under_autocast):
                log.warning(
                    "this CPU's oneDNN has no %s LSTM, so the fused LSTM runs in float32 "
                    "inside autocast where it is refused (the rest of the net stays mixed precision)",
                    mode[0],
                )
            self._float32_under_autocast.add(mode)
        return self._float32_lstm(inputs, state)

    def _float32_lstm(self, inputs: torch.Tensor, state: LSTMState) -> tuple[torch.Tensor, LSTMState]:
        """`self.lstm` in float32 with autocast off for it on the inputs' device."""
        with torch.autocast(inputs.device.type, enabled=False):
            return self.lstm(inputs.float(), (state[0].float(), state[1].float()))
