"""Fast one-frame decoder steps without gradients (inference, the curriculum's look-ahead).

`FrameStepper` snapshots an `LSTMDecoder`'s weights in float32 and reproduces its steps up to float
rounding; `gesture.model.int8_stepper.Int8FrameStepper` keeps the LSTM matrices in int8 instead.
Both have the same interface: `encoder_gates` once for a span of frames, then `step` per frame, on
a per-layer state (`StepState`; `to_step_state` and `to_lstm_state` convert from and to `nn.LSTM`'s).
"""

from __future__ import annotations

import torch
from torch import nn

from gesture.model.decoder import LSTMDecoder, LSTMState

StepState = tuple[tuple[torch.Tensor, ...], tuple[torch.Tensor, ...]]
"""A stepper's LSTM state: the hidden states of layers 0.. and their cell states, each `(B, H)`."""


def to_step_state(state: LSTMState) -> StepState:
    """`nn.LSTM`'s `(h, c)`, each `(num_layers, B, H)` -> per-layer views."""
    return tuple(state[0].unbind(0)), tuple(state[1].unbind(0))


def to_lstm_state(state: StepState) -> LSTMState:
    """Per-layer states -> `nn.LSTM`'s `(h, c)`, each `(num_layers, B, H)` (new tensors)."""
    return torch.stack(state[0]), torch.stack(state[1])


def transposed(weight: torch.Tensor) -> torch.Tensor:
    """A detached, contiguous `(in, out)` copy of an `(out, in)` weight."""
    return weight.detach().t().contiguous()


def tensor_bytes(*tensors: torch.Tensor) -> int:
    """Bytes held by `tensors`."""
    return sum(t.numel() * t.element_size() for t in tensors)


def _copy_into(target: object, source: object) -> None:
    """Copy tensor `source` into tensor `target`, or each of a list/tuple into the other's; other
    attributes (sizes) must be equal."""
    if isinstance(target, torch.Tensor):
        target.copy_(source)
    elif isinstance(target, list | tuple):
        for mine, theirs in zip(target, source, strict=True):
            _copy_into(mine, theirs)
    elif target != source:
        raise ValueError(
            f"stepper.py: cannot refresh a snapshot of another decoder size ({target!r} vs {source!r})"
        )


class FrameStepper:
    """One-frame decoder steps without gradients, on a float32 snapshot of an `LSTMDecoder`'s weights.

    Same arithmetic as `LSTMDecoder.step` (PyTorch's LSTM cell) up to float rounding, but faster
    on CPU: every weight is copied once, transposed to a contiguous `(in, out)` layout, in which a
    batch-8 matrix product with a 1024 x 4096 weight took 0.7 ms against 1.7 ms for `F.linear` on
    the `(out, in)` weight (one core, weight in cache; a whole step ran ~1.6x faster); and the
    encoder's share of the first layer's gates is computed for all frames in one product
    (`encoder_gates`). Build a new stepper after the weights change (e.g. every training step).

    The snapshot keeps the gates in the order input, forget, output, cell (`gate_rows`), so that
    one sigmoid call covers three of them. Subclasses change how the LSTM layers' matrices are stored and multiplied by overriding
    `_build_layers`, `_layer_gates` and `_layer_bytes`; the embedding, the encoder's and the previous
    pose's share of the first layer's gates and the read-out stay float32.
    """

    @torch.no_grad()
    def __init__(self, decoder: LSTMDecoder) -> None:
        lstm = decoder.lstm
        self.hidden_size = lstm.hidden_size
        self.num_layers = lstm.num_layers
        self.pose_dim = decoder.pose_dim
        size = self.hidden_size
        # PyTorch orders the gates input, forget, cell, output; the snapshot orders them input,
        # forget, output, cell, so that one sigmoid covers the first three quarters.
        self.gate_order = torch.cat(
            [torch.arange(2 * size), torch.arange(3 * size, 4 * size), torch.arange(2 * size, 3 * size)]
        )
        self.embedding_weight = transposed(decoder.pose_embedding.weight)
        self.embedding_bias = decoder.pose_embedding.bias.detach().clone()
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
            self.pose_input_weight = transposed(first_input[:, :embedding_dim])
            self.encoder_input_weight = first_input[:, embedding_dim:].contiguous()
        else:
            # embedding + projected z_t: both meet the whole input weight.
            self.pose_input_weight = transposed(first_input)
            self.encoder_input_weight = first_input
        self.first_bias = self.gate_rows(lstm.bias_ih_l0 + lstm.bias_hh_l0)
        self.output_weight = transposed(decoder.output.weight)
        self.output_bias = decoder.output.bias.detach().clone()
        self._build_layers(lstm)

    @torch.no_grad()
    def refresh(self, decoder: LSTMDecoder) -> None:
        """Copy `decoder`'s current weights into this snapshot in place: the same tensors, so a CUDA
        graph recorded on them stays valid. `decoder` must have the snapshot's sizes."""
        fresh = type(self)(decoder)
        for name, value in vars(self).items():
            _copy_into(value, vars(fresh)[name])

    def gate_rows(self, tensor: torch.Tensor) -> torch.Tensor:
        """A detached copy of a `(4H, ..)` gate weight or bias with its rows in the snapshot's gate order."""
        return tensor.detach().index_select(0, self.gate_order.to(tensor.device))

    def _build_layers(self, lstm: nn.LSTM) -> None:
        """Snapshot the LSTM's recurrent weights and the input weights and biases of layers 1.."""
        self.recurrent_weights = [
            transposed(self.gate_rows(getattr(lstm, f"weight_hh_l{k}"))) for k in range(self.num_layers)
        ]
        self.input_weights = [
            transposed(self.gate_rows(getattr(lstm, f"weight_ih_l{k}"))) for k in range(1, self.num_layers)
        ]
        self.biases = [
            self.gate_rows(getattr(lstm, f"bias_ih_l{k}") + getattr(lstm, f"bias_hh_l{k}"))
            for k in range(1, self.num_layers)
        ]

    def _layer_bytes(self) -> int:
        """Bytes of the LSTM layers' matrices that every step reads."""
        return tensor_bytes(*self.recurrent_weights, *self.input_weights)

    def weight_bytes_per_frame(self) -> int:
        """Bytes of weights every step reads (what bounds the speed of batch-1 stepping)."""
        return (
            tensor_bytes(self.embedding_weight, self.pose_input_weight, self.output_weight)
            + self._layer_bytes()
        )

    def initial_state(self, batch_size: int, like: torch.Tensor) -> StepState:
        """Zero hidden and cell states of every layer, each `(batch_size, hidden_size)`, on `like`'s
        device and dtype."""
        zeros = like.new_zeros(batch_size, self.hidden_size)
        return (zeros,) * self.num_layers, (zeros,) * self.num_layers

    @torch.no_grad()
    def encoder_gates(self, encoding: torch.Tensor) -> torch.Tensor:
        """The encoder's share of the first layer's gates, both biases included:
        `encoding (.., encoding_dim)` -> `(.., 4 * hidden_size)`."""
        if self.projection is not None:
            encoding = nn.functional.linear(encoding, *self.projection)
        return nn.functional.linear(encoding, self.encoder_input_weight, self.first_bias)

    @torch.no_grad()
    def step(
        self, previous_pose: torch.Tensor, encoder_gates: torch.Tensor, state: StepState
    ) -> tuple[torch.Tensor, StepState]:
        """`previous_pose (B, pose_dim)`, this frame's `encoder_gates (B, 4 * hidden_size)`, `state`
        -> pose `(B, pose_dim)` and the next state (new tensors; `state` is left as it was)."""
        embedded = torch.addmm(self.embedding_bias, previous_pose, self.embedding_weight)
        below = torch.addmm(encoder_gates, embedded, self.pose_input_weight)
        hidden: list[torch.Tensor] = []
        cell: list[torch.Tensor] = []
        for k in range(self.num_layers):
            gates = self._layer_gates(k, below if k == 0 else hidden[-1], state[0][k])
            new_hidden, new_cell = self._cell(gates, state[1][k])
            hidden.append(new_hidden)
            cell.append(new_cell)
        return torch.addmm(self.output_bias, hidden[-1], self.output_weight), (tuple(hidden), tuple(cell))

    def _layer_gates(self, layer: int, below: torch.Tensor, recurrent: torch.Tensor) -> torch.Tensor:
        """Pre-activation gates `(B, 4H)` of `layer`. `below`: for layer 0 its input's share of the
        gates `(B, 4H)`, biases included (may be overwritten); for a layer above, the new hidden
        state of the layer below `(B, H)`. `recurrent`: the layer's previous hidden state `(B, H)`."""
        if layer == 0:
            return below.addmm_(recurrent, self.recurrent_weights[0])
        gates = torch.addmm(self.biases[layer - 1], below, self.input_weights[layer - 1])
        return gates.addmm_(recurrent, self.recurrent_weights[layer])

    def _cell(self, gates: torch.Tensor, cell: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """PyTorch's LSTM cell: pre-activation `gates (B, 4H)` in the snapshot's order input,
        forget, output, cell, and the previous `cell (B, H)` -> the new hidden and cell states,
        each `(B, H)`. Overwrites `gates`."""
        split = 3 * self.hidden_size
        input_gate, forget_gate, output_gate = gates[:, :split].sigmoid_().chunk(3, dim=1)
        new_cell = torch.addcmul(forget_gate * cell, input_gate, gates[:, split:].tanh_())
        return output_gate * new_cell.tanh(), new_cell
