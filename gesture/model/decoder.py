"""The autoregressive pose decoder: pose embedding, stacked LSTM, linear read-out.

At frame t the decoder reads the previous pose (frame t-1) and the encoder's z_t and predicts the
pose of frame t. Three ways to run it, numerically interchangeable: `run` over a span of frames
whose previous poses are all known (one fused `nn.LSTM` call), `step` for one frame at a time, and
`FrameStepper` for one frame at a time without gradients, fast (inference, curriculum look-ahead).
"""

from __future__ import annotations

from typing import Literal

import torch
from torch import nn

LSTMState = tuple[torch.Tensor, torch.Tensor]
"""`(h, c)`, each `(num_layers, B, hidden_size)`, as `nn.LSTM` takes and returns it."""

Conditioning = Literal["concat", "add"]
CONDITIONINGS: tuple[str, ...] = ("concat", "add")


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
            raise ValueError(
                f"decoder.py: conditioning must be one of {CONDITIONINGS}, got {conditioning!r} "
                "(set model.net.decoder.conditioning)"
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
        the state after the span.
        """
        hidden, state = self.lstm(self.lstm_input(previous_poses, encoding), state)
        return self.output(hidden), state

    def step(
        self, previous_pose: torch.Tensor, encoding: torch.Tensor, state: LSTMState
    ) -> tuple[torch.Tensor, LSTMState]:
        """One frame: `previous_pose (B, pose_dim)`, `encoding (B, encoding_dim)`, `state` ->
        pose `(B, pose_dim)` and the next state.

        oneDNN is switched off for the call: on CPU it makes one-frame LSTM calls several times
        slower than PyTorch's own kernels (DESIGN.md section 6). `allow_tf32=None` leaves that
        flag alone (setting it warns on CPU-only builds).
        """
        with torch.backends.mkldnn.flags(enabled=False, allow_tf32=None):
            hidden, state = self.lstm(self.lstm_input(previous_pose, encoding)[:, None], state)
        return self.output(hidden[:, 0]), state


class FrameStepper:
    """One-frame decoder steps without gradients, on a snapshot of an `LSTMDecoder`'s weights.

    Same arithmetic as `LSTMDecoder.step` (PyTorch's LSTM cell) up to float rounding, but faster
    on CPU: every weight is copied once, transposed to a contiguous `(in, out)` layout, in which a
    batch-8 matrix product with a 1024 x 4096 weight took 0.7 ms against 1.7 ms for `F.linear` on
    the `(out, in)` weight (one core, weight in cache; a whole step ran ~1.6x faster); and the
    encoder's share of the first layer's gates is computed for all frames in one product
    (`encoder_gates`). Build a new stepper after the weights change (e.g. every training step).
    """

    @torch.no_grad()
    def __init__(self, decoder: LSTMDecoder) -> None:
        lstm = decoder.lstm
        self.hidden_size = lstm.hidden_size
        self.num_layers = lstm.num_layers

        def transposed(weight: torch.Tensor) -> torch.Tensor:
            return weight.detach().t().contiguous()

        def copied(tensor: torch.Tensor) -> torch.Tensor:
            return tensor.detach().clone()

        self.embedding_weight = transposed(decoder.pose_embedding.weight)
        self.embedding_bias = copied(decoder.pose_embedding.bias)
        first_input = lstm.weight_ih_l0
        embedding_dim = decoder.pose_embedding.out_features
        projection = decoder.encoding_projection
        self.projection = None if projection is None else (copied(projection.weight), copied(projection.bias))
        if projection is None:
            # [embedding, z_t]: the first layer's input weight splits into a pose and an encoder part.
            self.pose_input_weight = transposed(first_input[:, :embedding_dim])
            self.encoder_input_weight = copied(first_input[:, embedding_dim:])
        else:
            # embedding + projected z_t: both meet the whole input weight.
            self.pose_input_weight = transposed(first_input)
            self.encoder_input_weight = copied(first_input)
        self.first_bias = (lstm.bias_ih_l0 + lstm.bias_hh_l0).detach()
        self.recurrent_weights = [
            transposed(getattr(lstm, f"weight_hh_l{k}")) for k in range(self.num_layers)
        ]
        self.input_weights = [transposed(getattr(lstm, f"weight_ih_l{k}")) for k in range(1, self.num_layers)]
        self.biases = [
            (getattr(lstm, f"bias_ih_l{k}") + getattr(lstm, f"bias_hh_l{k}")).detach()
            for k in range(1, self.num_layers)
        ]
        self.output_weight = transposed(decoder.output.weight)
        self.output_bias = copied(decoder.output.bias)

    def weight_bytes_per_frame(self) -> int:
        """Bytes of weights every step reads (what bounds the speed of batch-1 stepping)."""
        weights = [self.embedding_weight, self.pose_input_weight, self.output_weight]
        weights += self.recurrent_weights + self.input_weights
        return sum(w.numel() * w.element_size() for w in weights)

    @torch.no_grad()
    def encoder_gates(self, encoding: torch.Tensor) -> torch.Tensor:
        """The encoder's share of the first layer's gates, both biases included:
        `encoding (.., encoding_dim)` -> `(.., 4 * hidden_size)`."""
        if self.projection is not None:
            encoding = nn.functional.linear(encoding, *self.projection)
        return nn.functional.linear(encoding, self.encoder_input_weight, self.first_bias)

    @torch.no_grad()
    def step(
        self, previous_pose: torch.Tensor, encoder_gates: torch.Tensor, state: LSTMState
    ) -> tuple[torch.Tensor, LSTMState]:
        """`previous_pose (B, pose_dim)`, this frame's `encoder_gates (B, 4 * hidden_size)`, `state`
        -> pose `(B, pose_dim)` and the next state (new tensors; `state` is left as it was)."""
        hidden, cell = torch.empty_like(state[0]), torch.empty_like(state[1])
        embedded = torch.addmm(self.embedding_bias, previous_pose, self.embedding_weight)
        gates = torch.addmm(encoder_gates, embedded, self.pose_input_weight)
        for k in range(self.num_layers):
            if k > 0:
                gates = torch.addmm(self.biases[k - 1], hidden[k - 1], self.input_weights[k - 1])
            gates.addmm_(state[0][k], self.recurrent_weights[k])
            self._cell(gates, state[1][k], hidden[k], cell[k])
        return torch.addmm(self.output_bias, hidden[-1], self.output_weight), (hidden, cell)

    def _cell(
        self, gates: torch.Tensor, cell: torch.Tensor, hidden_out: torch.Tensor, cell_out: torch.Tensor
    ) -> None:
        """PyTorch's LSTM cell: pre-activation `gates (B, 4H)` in the order input, forget, cell,
        output, and the previous `cell (B, H)`; writes the new hidden and cell states. Overwrites `gates`."""
        size = self.hidden_size
        gates[:, : 2 * size].sigmoid_()
        gates[:, 3 * size :].sigmoid_()
        candidate = gates[:, 2 * size : 3 * size].tanh_()
        torch.addcmul(gates[:, size : 2 * size] * cell, gates[:, :size], candidate, out=cell_out)
        torch.tanh(cell_out, out=hidden_out).mul_(gates[:, 3 * size :])
