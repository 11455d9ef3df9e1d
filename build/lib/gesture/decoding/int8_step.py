"""Decoder steps with the LSTM matrices in int8, CPU only: `Int8FrameStepper`, a `FrameStepper`.

The LSTM's recurrent and upper input matrices are int8 with one scale per output row, multiplied by
PyTorch's dynamically quantized linear kernel (fbgemm), which quantizes the activations per call to
8 bits with VNNI instructions and to 7 without (`Int8FrameStepper.activation_bits`); the embedding,
the first layer's input products, the encoder's gates and the read-out stay float32. Results are
close to float32's, not equal. Two pinned input columns (+1 and -1, meeting zero weights) fix every
call's activation range to [-1, 1], so one step of a file is the same alone or in a batch, up to
float rounding (docs/internals.md, 'int8 decoding').
"""

from __future__ import annotations

import warnings
from functools import cache

import torch
from torch import nn

from gesture.decoding.float_step import FrameStepper, StepDecoder


def int8_engine_available() -> bool:
    """Whether this PyTorch build has a CPU kernel for dynamically quantized int8 linear layers."""
    return any(engine in torch.backends.quantized.supported_engines for engine in ("x86", "fbgemm"))


def pack_int8(weight: torch.Tensor, bias: torch.Tensor | None) -> torch.Tensor:
    """`weight (out, in)` float -> packed int8 weight (scale per output row, zero point 0) with
    `bias (out,)` or None, for `torch.ops.quantized.linear_dynamic`."""
    scales = (weight.abs().amax(dim=1) / 127.0).clamp_min(torch.finfo(torch.float32).tiny).double()
    zero_points = torch.zeros(weight.shape[0], dtype=torch.long)
    with warnings.catch_warnings():
        # PyTorch marks quantized tensor creation as deprecated; the packed weight is its only use here.
        warnings.filterwarnings("ignore", message=r"torch\.quantize_per_tensor, torch\.quantize_per_channel")
        quantized = torch.quantize_per_channel(weight.detach().float(), scales, zero_points, 0, torch.qint8)
    return torch.ops.quantized.linear_prepack(quantized, None if bias is None else bias.detach().float())


@cache
def full_range_is_exact(columns: int = 1024) -> bool:
    """Whether 8-bit activations are safe with this CPU's int8 kernel: on CPUs without VNNI
    instructions, sums of two u8 x s8 products can overflow 16 bits, which shows as a large error
    on a product of all-ones (the largest activations) with all-ones weights (`columns` wide)."""
    weight = torch.cat([torch.ones(4, columns), torch.zeros(4, 2)], dim=1)
    inputs = torch.cat([torch.ones(1, columns), torch.tensor([[1.0, -1.0]])], dim=1)
    product = torch.ops.quantized.linear_dynamic(inputs, pack_int8(weight, None), False)
    return bool(((product - columns).abs() < 0.05 * columns).all())


class Int8FrameStepper(FrameStepper):
    """A `FrameStepper` whose LSTM matrices are int8: layer 0's recurrent matrix, and for each layer
    above one matrix over `[hidden below, own hidden]` (input and recurrent weights side by side).

    `reduce_range`: True quantizes activations to 7 bits (safe on every x86 CPU); False to 8 bits
    (about half the error; needs AVX-512 VNNI or AVX-VNNI); None: False when `full_range_is_exact()`.
    CPU tensors only. RuntimeError when this PyTorch build has no quantized CPU engine; ValueError
    for a decoder off the CPU, or for `reduce_range=False` on a CPU whose kernel overflows.
    """

    def __init__(self, decoder: StepDecoder, reduce_range: bool | None = None) -> None:
        if not int8_engine_available():
            raise RuntimeError(
                "decoder_weights=int8 needs a quantized CPU engine (x86/fbgemm), which this PyTorch "
                f"build lacks (supported: {torch.backends.quantized.supported_engines}); "
                "use decoder_weights=float32"
            )
        if decoder.output.weight.device.type != "cpu":
            raise ValueError(
                f"decoder_weights=int8 runs on CPU only, the decoder is on {decoder.output.weight.device}; "
                "use decoder_weights=float32 there"
            )
        if reduce_range is False and not full_range_is_exact():
            raise ValueError(
                "8-bit activations overflow this CPU's int8 kernel (no VNNI "
                "instructions: its 16-bit sums of u8 x s8 products saturate); use reduce_range=None or True"
            )
        self.reduce_range = not full_range_is_exact() if reduce_range is None else reduce_range
        super().__init__(decoder)

    @property
    def activation_bits(self) -> int:
        """The bits every int8 product quantizes its activations to: 7 (`reduce_range`) or 8."""
        return 7 if self.reduce_range else 8

    def _build_layers(self, lstm: nn.LSTM) -> None:
        """Pack layer 0's recurrent matrix and, per upper layer, `[W_ih, W_hh]` with the summed biases,
        each with two zero input columns for the range pins."""
        pins = torch.zeros(4 * self.hidden_size, 2)
        weights = [torch.cat([self.gate_rows(lstm.weight_hh_l0), pins], dim=1)]
        biases: list[torch.Tensor | None] = [None]
        for k in range(1, self.num_layers):
            side_by_side = [
                self.gate_rows(getattr(lstm, f"weight_ih_l{k}")),
                self.gate_rows(getattr(lstm, f"weight_hh_l{k}")),
                pins,
            ]
            weights.append(torch.cat(side_by_side, dim=1))
            biases.append(self.gate_rows(getattr(lstm, f"bias_ih_l{k}") + getattr(lstm, f"bias_hh_l{k}")))
        self.packed = [pack_int8(weight, bias) for weight, bias in zip(weights, biases, strict=True)]
        self.range_pins: dict[int, torch.Tensor] = {}

    def refresh(self, decoder: StepDecoder) -> None:
        """Not supported: int8 steppers are for inference; build a new one for new weights."""
        raise NotImplementedError("an int8 stepper cannot be refreshed; build a new one")

    def _pins(self, batch: int) -> torch.Tensor:
        """`(batch, 2)` columns of +1 and -1 (made once per batch size)."""
        if batch not in self.range_pins:
            self.range_pins[batch] = torch.tensor([[1.0, -1.0]]).expand(batch, 2)
        return self.range_pins[batch]

    def _layer_gates(self, layer: int, below: torch.Tensor, recurrent: torch.Tensor) -> torch.Tensor:
        """As `FrameStepper._layer_gates` (column blocks in and out), with the int8 products, which
        take and give rows `(B, ..)`."""
        pins = self._pins(recurrent.shape[1])
        if layer == 0:
            inputs = torch.cat([recurrent.t(), pins], dim=1)
            return below.add_(
                torch.ops.quantized.linear_dynamic(inputs, self.packed[0], self.reduce_range).t()
            )
        inputs = torch.cat([below.t(), recurrent.t(), pins], dim=1)
        return torch.ops.quantized.linear_dynamic(inputs, self.packed[layer], self.reduce_range).t()
