"""The CPU-sensitive code on an AVX2-only CPU (e.g. AMD EPYC: no AVX-512, no VNNI, no bf16), from
any x86-64 machine.

Environment switches make this process's libraries take the AVX2 paths: oneDNN (the fused LSTM
under autocast), ATen's kernels, and fbgemm (the int8 products, which then overflow on 8-bit
activations as on a CPU without VNNI). The tests that differ between CPU classes run again in a
subprocess with them set, so a change made on an AVX-512 machine cannot break AVX2 users unseen.
"""

from __future__ import annotations

import csv
import math
import subprocess
import sys

import pytest

from tests.demo_training import REPO, TINY_NET, environment, train_command

AVX2_ONLY = {
    "ONEDNN_MAX_CPU_ISA": "AVX2",
    "ATEN_CPU_CAPABILITY": "avx2",
    "FBGEMM_ENABLE_INSTRUCTIONS": "AVX2",
}

# The tests whose paths depend on the CPU class: int8 decoding, the fused LSTM under autocast or in bf16.
CPU_SENSITIVE_TESTS = [
    "tests/test_model_decoding.py",
    "tests/test_model_decoder.py::test_fused_run_works_under_autocast_on_every_cpu",
    "tests/test_model_seq2seq.py::test_curriculum_forward_and_decoding_run_under_mixed_precision",
    "tests/test_training_module.py::test_loss_and_gradient_under_autocast_equal_float32_within_rounding",
    "tests/test_training_module.py::test_a_true_precision_fit_validates_free_running_and_its_checkpoint_generates[bf16-true]",
    "tests/test_streaming_scheduler.py::test_int8_streams_together_stay_close_to_each_stream_alone",
]

PROBE = """
import torch
from gesture.model.decoder import ONEDNN_REFUSAL
from gesture.decoding.int8_step import full_range_is_exact
lstm = torch.nn.LSTM(4, 8, batch_first=True)
try:
    with torch.autocast("cpu", dtype=torch.bfloat16):
        lstm(torch.randn(1, 3, 4))
    refused = False
except RuntimeError as error:
    refused = ONEDNN_REFUSAL in str(error)
print(torch.backends.cpu.get_cpu_capability(), full_range_is_exact(), refused)
"""


def run_avx2_only(command: list[str]) -> subprocess.CompletedProcess:
    return subprocess.run(
        command, cwd=REPO, capture_output=True, text=True, env={**environment(), **AVX2_ONLY}, timeout=600
    )


def test_the_switches_make_this_cpu_an_avx2_only_one() -> None:
    """With the switches, every library behaves as on the AVX2-only CPU: ATen's capability is
    AVX2, fbgemm's int8 kernel overflows on 8-bit activations, oneDNN refuses a bfloat16 LSTM."""
    done = run_avx2_only([sys.executable, "-c", PROBE])
    assert done.returncode == 0, done.stderr[-3000:]
    assert done.stdout.split() == ["AVX2", "False", "True"]


def test_cpu_sensitive_tests_pass_on_an_avx2_only_cpu(request: pytest.FixtureRequest) -> None:
    """The subprocess selects with this run's `-m`: `make test-fast` ("not slow") leaves out the
    bf16-true fit there, `make test` runs it."""
    markexpr = request.config.getoption("markexpr")
    done = run_avx2_only(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
         *(["-m", markexpr] if markexpr else []), *CPU_SENSITIVE_TESTS]
    )  # fmt: skip
    assert done.returncode == 0, done.stdout[-5000:]


@pytest.mark.slow
def test_bf16_mixed_training_on_an_avx2_only_cpu(demo_dataset, tmp_path) -> None:
    """`trainer.precision=bf16-mixed` trains through the curriculum's look-ahead and free-running
    validation, with one warning that the fused LSTM runs in float32."""
    command = train_command(tmp_path, demo_dataset, tmp_path / "cache", *TINY_NET,
                            "trainer.precision=bf16-mixed", "trainer.max_epochs=2", "+trainer.limit_train_batches=2",
                            "+trainer.limit_val_batches=1", "logger=csv")  # fmt: skip
    done = run_avx2_only(command)
    assert done.returncode == 0, done.stderr[-3000:]
    output = done.stdout + done.stderr
    assert output.count("the fused LSTM runs in float32 inside autocast") == 1
    (metrics,) = tmp_path.glob("train/demo/runs/*/csv/version_0/metrics.csv")
    with open(metrics, newline="") as file:
        rows = list(csv.DictReader(file))
    losses = [float(row["train/loss_epoch"]) for row in rows if row.get("train/loss_epoch")]
    assert len(losses) == 2 and all(math.isfinite(loss) and loss > 0 for loss in losses)
    # the curriculum's look-ahead ran in the second epoch
    assert (
        max(float(row["curriculum/self_fed_frames"]) for row in rows if row.get("curriculum/self_fed_frames"))
        > 0
    )
