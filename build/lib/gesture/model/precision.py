"""Numeric precision of the net: how float32 arithmetic runs on CUDA (one policy for the fused LSTM
and for every matrix product), and which optimizer settings a weight dtype can hold.

By PyTorch's defaults cuDNN (the fused LSTM) may use TensorFloat-32 and cuBLAS (the stepper's
products, the encoder, the read-outs) may not, so training, the look-ahead and inference would
compute in two precisions; `set_float32_precision` sets both to one policy. No effect on CPU.
"""

from __future__ import annotations

import torch

from gesture.errors import InputError

FLOAT32_PRECISIONS: tuple[str, ...] = ("ieee", "tf32")
""""ieee": full float32 everywhere; "tf32": TensorFloat-32 (10-bit mantissa) products on GPUs that
have it (Ampere and later), for both cuBLAS and cuDNN."""


def check_float32_precision(policy: str) -> str:
    """`policy` if it is one of `FLOAT32_PRECISIONS`; InputError naming the setting otherwise."""
    if policy not in FLOAT32_PRECISIONS:
        raise InputError(
            f"float32 precision must be one of {FLOAT32_PRECISIONS}, got {policy!r} "
            "(set model.float32_precision)"
        )
    return policy


def set_float32_precision(policy: str) -> None:
    """Process-wide and not restored (as `torch.set_float32_matmul_precision`): cuBLAS float32
    products and cuDNN (its RNNs and convolutions share one flag) compute in `policy` (one of
    `FLOAT32_PRECISIONS`); CPU backends are left as they are. Written through torch's legacy
    `allow_tf32` flags, which every reading of the precision accepts (Lightning reads
    `torch.get_float32_matmul_precision()`); "ieee" also overrides a generic "tf32" set through
    `torch.backends.fp32_precision`. ValueError for another policy.
    """
    check_float32_precision(policy)
    tf32 = policy == "tf32"
    torch.backends.cuda.matmul.allow_tf32 = tf32
    torch.backends.cudnn.allow_tf32 = tf32
    if not tf32 and torch.backends.fp32_precision == "tf32":
        torch.backends.cuda.matmul.fp32_precision = "ieee"
        torch.backends.cudnn.rnn.fp32_precision = "ieee"


def check_eps_representable(optimizer: torch.optim.Optimizer, precision: str | None = None) -> None:
    """InputError when an optimizer's non-zero `eps` is under the smallest normal value
    (`torch.finfo(dtype).tiny`) of the dtype of the weights it steps (float16's is 6.1e-5: Adam's
    default 1e-8 is 0 there, and a step that divides by eps alone can make weights NaN); the
    message names `trainer.precision` when `precision` (the Trainer's) is given."""
    for group in optimizer.param_groups:
        eps = group.get("eps")
        if not isinstance(eps, float) or eps == 0:
            continue
        for dtype in {parameter.dtype for parameter in group["params"]}:
            tiny = torch.finfo(dtype).tiny
            if eps < tiny:
                setting = "" if precision is None else f"trainer.precision={precision}: "
                fix = (
                    "use float32 or bfloat16 weights"
                    if precision is None
                    else "use trainer.precision=16-mixed (float32 weights) or bf16-true"
                )
                raise InputError(
                    f"{setting}the optimizer's eps={eps:g} is under the smallest normal {dtype} value "
                    f"({tiny:.2g}; it is {torch.tensor(eps, dtype=dtype).item():.3g} there): where a "
                    "gradient's square underflows to 0 the step divides by eps alone and can make "
                    f"weights NaN; {fix}, or an eps of at least {tiny:.2g} (e.g. +model.optimizer.eps=1e-4)"
                )
