"""How float32 arithmetic runs on CUDA: one policy for the fused LSTM and for every matrix product.

PyTorch's defaults differ between the two: cuDNN (the fused LSTM of training and of the exact
look-ahead's teacher-forced spans) may use TensorFloat-32, cuBLAS (the frame stepper's products,
the encoder, the read-outs) may not, so training, the look-ahead's stepped frames and inference
would compute in two precisions (about 1e-3 apart). `set_float32_precision` sets both to one policy.
On CPU none of these settings has an effect.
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
    """Process-wide and not restored afterwards (as `torch.set_float32_matmul_precision`): cuBLAS
    float32 products and cuDNN (its RNNs, the fused LSTM, and its convolutions: torch keeps one
    legacy flag for both) compute in `policy` (one of `FLOAT32_PRECISIONS`), whatever was set
    before. CPU backends are left as they are.

    Written through torch's legacy flags `torch.backends.cuda.matmul.allow_tf32` and
    `torch.backends.cudnn.allow_tf32`, which keep every reading of the precision working:
    `torch.get_float32_matmul_precision()` (Lightning reads it whenever a trainer starts on a GPU),
    `torch.backends.cudnn.allow_tf32` and `torch.backends.cudnn.flags()`; torch refuses those once
    the per-operation `fp32_precision` settings disagree with each other. The legacy "off" leaves
    cuDNN's settings at "none", which inherits the generic `torch.backends.fp32_precision`: where
    that is "tf32" (set through torch's newer API), "ieee" is written to the per-operation settings
    of cuBLAS and the RNNs as well.
    """
    check_float32_precision(policy)
    tf32 = policy == "tf32"
    torch.backends.cuda.matmul.allow_tf32 = tf32
    torch.backends.cudnn.allow_tf32 = tf32
    if not tf32 and torch.backends.fp32_precision == "tf32":
        torch.backends.cuda.matmul.fp32_precision = "ieee"
        torch.backends.cudnn.rnn.fp32_precision = "ieee"
