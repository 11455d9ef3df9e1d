"""The floating-point frame stepper: fast one-frame decoder steps without gradients (inference,
the curriculum's look-ahead).

`FrameStepper` snapshots an LSTM decoder's weights in their own dtype (float32; bfloat16 or float64
in a `bf16-true` or `64-true` training run) and reproduces its steps up to float rounding;
`gesture.decoding.int8_step.Int8FrameStepper` keeps the LSTM matrices in int8 instead.
Both have the same interface: `encoder_gates` once for a span of frames, then `step` per frame, on
a per-layer state (`gesture.decoding.lstm_state.StepState`).
"""

from __future__ import annotations

from typing import Protocol

import torch
from torch import nn

from gesture.decoding.lstm_state import StepState


class StepDecoder(Protocol):
    """What a stepper reads of a decoder (`gesture.model.decoder.LSTMDecoder` has it): the previous
    pose's embedding, the optional projection of z_t ("add" conditioning), the LSTM and the read-out."""

    pose_dim: int
    pose_embedding: nn.Linear
    encoding_projection: nn.Linear | None
    lstm: nn.LSTM
    output: nn.Linear


def _copy_into(target: object, source: object) -> None:
    """Copy tensor `source` into tensor `target`, or each of a list/tuple into the other's; other
    attributes (sizes) must be equal."""
    if isinstance(target, torch.Tensor):
        target.copy_(source)
    elif isinstance(target, list | tuple):
        for mine, theirs in zip(target, source, strict=True):
            _copy_into(mine, theirs)
    elif target != source:
        raise ValueError(f"cannot refresh a snapshot of another decoder size ({target!r} vs {source!r})")


class FrameStepper:
    """One-frame decoder steps without gradients, on a snapshot of a decoder's weights in their
    dtype (`dtype`: float32, or bfloat16 / float64 in a `bf16-true` / `64-true` run); the decoder's
    own LSTM arithmetic up to float rounding.

    `encoder_gates` computes the encoder's share of the first layer's gates for a span of frames in
    one product, then `step` runs one frame. Activations and the state (`StepState`) are column
    blocks `(features, B)` (docs/internals.md, 'The float stepper'); poses go in and out as
    `(B, pose_dim)` views. Gates are kept in the order input, forget, output, cell (`gate_rows`).
    Build a new stepper after the weights change, or `refresh` it. Subclasses store and multiply
    the LSTM matrices otherwise by overriding `_build_layers` and `_layer_gates`; the rest stays in
    `dtype`.
    """

    @torch.no_grad()
    def __init__(self, decoder: StepDecoder) -> None:
        lstm = decoder.lstm
        self.hidden_size = lstm.hidden_size
        self.num_layers = lstm.num_layers
        self.pose_dim = decoder.pose_dim
        size = self.hidden_size
        # PyTorch orders the gates input, forget, cell, output; the snapshot orders them input,
        # forget, output, cell, so that one sigmoid covers the first three quarters. The index is
        # made on the weights' device: building a snapshot (every refresh) copies nothing from the host.
        device = lstm.weight_ih_l0.device
        self.gate_order = torch.cat(
            [
                torch.arange(2 * size, device=device),
                torch.arange(3 * size, 4 * size, device=device),
                torch.arange(2 * size, 3 * size, device=device),
            ]
        )
        self.embedding_weight = decoder.pose_embedding.weight.detach().clone()
        self.embedding_bias = decoder.pose_embedding.bias.detach()[:, None].clone()
        first_input = self.gate_rows(lstm.weight_ih_l0)
        embedding_dim = decoder.pose_embedding.out_features
        projection = decoder.encoding_projection
        self.projection = (
            None
            if projection is None
            else (projection.weight.detach().clone(), projection.bias.detach().clone())
        )
        if projection is None:
            # [embedding, z_t]: the first layer's input weight splits into a pose and an encoder part.
            self.pose_input_weight = first_input[:, :embedding_dim].contiguous()
            self.encoder_input_weight = first_input[:, embedding_dim:].contiguous()
        else:
            # embedding + projected z_t: both meet the whole input weight.
            self.pose_input_weight = first_input
            self.encoder_input_weight = first_input
        self.first_bias = self.gate_rows(lstm.bias_ih_l0 + lstm.bias_hh_l0)
        self.output_weight = decoder.output.weight.detach().clone()
        self.output_bias = decoder.output.bias.detach()[:, None].clone()
        self._build_layers(lstm)

    @torch.no_grad()
    def refresh(self, decoder: StepDecoder) -> None:
        """Copy `decoder`'s current weights into this snapshot in place: the same tensors, so a CUDA
        graph recorded on them stays valid. `decoder` must have the snapshot's sizes."""
        fresh = type(self)(decoder)
        for name, value in vars(self).items():
            _copy_into(value, vars(fresh)[name])

    def gate_rows(self, tensor: torch.Tensor) -> torch.Tensor:
        """A detached copy of a `(4H, ..)` gate weight or bias with its rows in the snapshot's gate order."""
        return tensor.detach().index_select(0, self.gate_order.to(tensor.device))

    def _build_layers(self, lstm: nn.LSTM) -> None:
        """Snapshot the LSTM's recurrent weights `(4H, H)` and the input weights and biases
        (as columns `(4H, 1)`) of layers 1.."""
        self.recurrent_weights = [
            self.gate_rows(getattr(lstm, f"weight_hh_l{k}")) for k in range(self.num_layers)
        ]
        self.input_weights = [
            self.gate_rows(getattr(lstm, f"weight_ih_l{k}")) for k in range(1, self.num_layers)
        ]
        self.biases = [
            self.gate_rows(getattr(lstm, f"bias_ih_l{k}") + getattr(lstm, f"bias_hh_l{k}"))[:, None]
            for k in range(1, self.num_layers)
        ]

    def initial_state(self, batch_size: int, like: torch.Tensor) -> StepState:
        """Zero hidden and cell states of every layer, each `(hidden_size, batch_size)`, on `like`'s
        device and dtype."""
        zeros = like.new_zeros(self.hidden_size, batch_size)
        return (zeros,) * self.num_layers, (zeros,) * self.num_layers

    @property
    def dtype(self) -> torch.dtype:
        """The snapshot's dtype: steps compute in it, also under autocast."""
        return self.output_weight.dtype

    @torch.no_grad()
    def encoder_gates(self, encoding: torch.Tensor) -> torch.Tensor:
        """The encoder's share of the first layer's gates, both biases included:
        `encoding (.., encoding_dim)` (any float dtype) -> `(.., 4 * hidden_size)` of `dtype`."""
        with torch.autocast(encoding.device.type, enabled=False):
            encoding = encoding.to(self.dtype)
            if self.projection is not None:
                encoding = nn.functional.linear(encoding, *self.projection)
            return nn.functional.linear(encoding, self.encoder_input_weight, self.first_bias)

    @torch.no_grad()
    def step(
        self, previous_pose: torch.Tensor, encoder_gates: torch.Tensor, state: StepState
    ) -> tuple[torch.Tensor, StepState]:
        """`previous_pose (B, pose_dim)`, this frame's `encoder_gates (B, 4 * hidden_size)`, `state`
        -> pose `(B, pose_dim)` (a view of a column block) and the next state (new tensors; `state`
        is left as it was).

        Inputs of another float dtype are cast to `dtype`, and autocast is off inside a step: the
        no-grad passes that step (inference, the curriculum's look-ahead, free-running validation)
        compute in the snapshot's precision under mixed-precision training too.
        """
        with torch.autocast(previous_pose.device.type, enabled=False):
            return self._step(previous_pose.to(self.dtype), encoder_gates.to(self.dtype), state)

    def _step(
        self, previous_pose: torch.Tensor, encoder_gates: torch.Tensor, state: StepState
    ) -> tuple[torch.Tensor, StepState]:
        """`step` on inputs of `dtype`, with autocast off."""
        state = tuple(tuple(t.to(self.dtype) for t in layers) for layers in state)
        embedded = torch.addmm(self.embedding_bias, self.embedding_weight, previous_pose.t())
        below = torch.addmm(encoder_gates.t(), self.pose_input_weight, embedded)
        hidden: list[torch.Tensor] = []
        cell: list[torch.Tensor] = []
        for k in range(self.num_layers):
            gates = self._layer_gates(k, below if k == 0 else hidden[-1], state[0][k])
            new_hidden, new_cell = self._cell(gates, state[1][k])
            hidden.append(new_hidden)
            cell.append(new_cell)
        pose = torch.addmm(self.output_bias, self.output_weight, hidden[-1])
        return pose.t(), (tuple(hidden), tuple(cell))

    def _layer_gates(self, layer: int, below: torch.Tensor, recurrent: torch.Tensor) -> torch.Tensor:
        """Pre-activation gates `(4H, B)` of `layer`. `below`: for layer 0 its input's share of the
        gates `(4H, B)`, biases included (may be overwritten); for a layer above, the new hidden
        state of the layer below `(H, B)`. `recurrent`: the layer's previous hidden state `(H, B)`."""
        if layer == 0:
            return below.addmm_(self.recurrent_weights[0], recurrent)
        gates = torch.addmm(self.biases[layer - 1], self.input_weights[layer - 1], below)
        return gates.addmm_(self.recurrent_weights[layer], recurrent)

    def _cell(self, gates: torch.Tensor, cell: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """PyTorch's LSTM cell: pre-activation `gates (4H, B)` in the snapshot's order input,
        forget, output, cell, and the previous `cell (H, B)` -> the new hidden and cell states,
        each `(H, B)`. Overwrites `gates`."""
        split = 3 * self.hidden_size
        input_gate, forget_gate, output_gate = gates[:split].sigmoid_().chunk(3, dim=0)
        new_cell = torch.addcmul(forget_gate * cell, input_gate, gates[split:].tanh_())
        return output_gate * new_cell.tanh(), new_cell
