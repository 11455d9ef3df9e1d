"""The decoder's LSTM state in two layouts: `nn.LSTM`'s (`gesture.model.decoder.LSTMState`), and the frame
steppers' per-layer columns."""

from __future__ import annotations

import torch

from gesture.model.decoder import LSTMState

StepState = tuple[tuple[torch.Tensor, ...], tuple[torch.Tensor, ...]]
"""A stepper's LSTM state: the hidden states of layers 0.. and their cell states, each a column
block `(H, B)` (the layout a step computes in)."""


def to_step_state(state: LSTMState) -> StepState:
    """`nn.LSTM`'s `(h, c)`, each `(num_layers, B, H)` -> per-layer `(H, B)` views."""
    return tuple(h.t() for h in state[0].unbind(0)), tuple(c.t() for c in state[1].unbind(0))


def to_lstm_state(state: StepState) -> LSTMState:
    """Per-layer `(H, B)` states -> `nn.LSTM`'s `(h, c)`, each `(num_layers, B, H)` (new tensors)."""
    return torch.stack([h.t() for h in state[0]]), torch.stack([c.t() for c in state[1]])
