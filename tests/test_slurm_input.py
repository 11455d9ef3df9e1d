"""The SLURM path without a cluster: `hydra/launcher=slurm` where no sbatch is on PATH is one line and
exit status 2; the one line a sweep prints for sbatch's refusal and for a job that ended without a
result (from submitit's messages as it words them); which checkpoint a requeued job resumes.
The real cluster's journeys: tests/test_slurm_cluster.py."""

from __future__ import annotations

import os
import signal
import sys
from pathlib import Path

import pytest
from omegaconf import OmegaConf

from gesture.errors import InputError
from gesture.hydra_extras import plugin_installed
from gesture.slurm import (
    JOB_ID,
    REQUEUE_COUNT,
    PendingWatch,
    check_time_limit,
    failed_job,
    handle_sigterm_once,
    job_cancelled,
    lightning_plugins,
    reason,
    refused_submission,
    requeued_job_checkpoint,
    settings,
)


@pytest.mark.parametrize("launcher", ["slurm", "slurm_gpu"])
def test_a_slurm_launcher_without_sbatch_on_path_is_one_line_and_exit_status_2(
    launcher, monkeypatch, tmp_path, capsys
):
    monkeypatch.setenv("PATH", str(tmp_path))
    monkeypatch.setattr(
        sys, "argv", ["gesture.train", "-m", "+experiment=demo", f"hydra/launcher={launcher}"]
    )
    from gesture.train import main

    with pytest.raises(SystemExit) as stopped:
        main()
    assert stopped.value.code == 2
    (line,) = capsys.readouterr().err.splitlines()
    assert line.startswith(f"error: hydra/launcher={launcher} submits each job with SLURM's sbatch")
    assert "not on PATH" in line and "hydra/launcher=local" in line


def test_sbatchs_refusal_is_named_with_the_settings_asked_for():
    stderr = (
        "sbatch: error: invalid partition specified: nope\n"
        "sbatch: error: Batch job submission failed: Invalid partition name specified"
    )
    launcher = OmegaConf.create({"partition": "nope", "account": None, "cpus_per_task": 2, "mem_gb": 8,
                                 "gpus_per_node": None, "timeout_min": 60})  # fmt: skip
    message = refused_submission(stderr, launcher)
    assert message.startswith("SLURM refused the sweep's jobs: sbatch: error: Batch job submission failed")
    assert "partition=nope" in message and "mem_gb=8" in message and "\n" not in message


def test_a_job_that_ended_without_a_result_is_named_with_its_error_and_log():
    folder = "/runs/multiruns/t/.submitit/8_1"
    message = (
        f"Job 8_1 (task: 0) with path {folder}/8_1_0_result.pkl\n"
        "has not produced any output (state: FAILED)\nError stream produced:\n----\n"
        "error: dataset folder /nowhere does not exist.  (debug=true shows the traceback)\n"
        "srun: error: vm: task 0: Exited with exit code 2\n"
    )
    text = failed_job(message, "/runs/multiruns/t")
    assert text == (
        f"SLURM job 8_1 of the sweep ended FAILED without a result: dataset folder /nowhere does not "
        f"exist. (its log: {folder}/8_1_0_log.err)"
    )
    cancelled = failed_job(message.replace("FAILED", "CANCELLED by 0"), "/runs/multiruns/t")
    assert cancelled.endswith("; resume the sweep with ckpt_path=last hydra.sweep.dir=/runs/multiruns/t")


def test_the_reason_of_a_failure_prefers_a_commands_error_then_a_programs_then_an_exception():
    assert (
        reason("x\nsbatch: error: refused\nerror: bad root  (debug=true shows the traceback)\n") == "bad root"
    )
    assert reason("x\nsrun: error: task 0 exited\n") == "srun: error: task 0 exited"
    assert reason("Traceback\n  File y\nRuntimeError: boom\n----\n") == "RuntimeError: boom"
    assert reason("") == "(no message)"


def test_only_a_requeued_job_resumes_its_own_last_checkpoint(monkeypatch, tmp_path: Path):
    (tmp_path / "checkpoints").mkdir()
    monkeypatch.delenv(REQUEUE_COUNT, raising=False)
    (tmp_path / "checkpoints" / "last.ckpt").write_bytes(b"")
    assert requeued_job_checkpoint(tmp_path) is None, "a job SLURM never requeued starts as configured"
    monkeypatch.setenv(REQUEUE_COUNT, "2")
    assert requeued_job_checkpoint(tmp_path) == str(tmp_path / "checkpoints" / "last.ckpt")
    assert requeued_job_checkpoint(tmp_path / "elsewhere") is None, "requeued before its first epoch ended"


def test_a_jobs_sigterm_handler_runs_once(monkeypatch):
    """The requeue's own SIGTERM (the second) does not requeue the job again."""
    monkeypatch.delenv(JOB_ID, raising=False)
    calls = []
    previous = signal.signal(signal.SIGTERM, lambda signum, frame: calls.append(signum))
    try:
        handle_sigterm_once()
        os.kill(os.getpid(), signal.SIGTERM)
        os.kill(os.getpid(), signal.SIGTERM)
    finally:
        signal.signal(signal.SIGTERM, previous)
    assert calls == [signal.SIGTERM]


def test_a_controller_that_does_not_answer_is_named_unreachable():
    stderr = (
        "sbatch: error: Batch job submission failed: Unable to contact slurm controller (connect failure)"
    )
    message = refused_submission(stderr, OmegaConf.create({"partition": None}))
    assert message.startswith("the SLURM controller is unreachable") and "refused" not in message


def test_a_time_limit_within_the_signal_delay_is_refused_in_one_line():
    early = settings().early_signal_s
    with pytest.raises(InputError) as refused:
        check_time_limit(OmegaConf.create({"timeout_min": 2, "signal_delay_s": 90}))
    assert str(refused.value).startswith(
        f"hydra.launcher.timeout_min (120 s) must exceed signal delay + {early} s"
    )
    check_time_limit(OmegaConf.create({"timeout_min": 3, "signal_delay_s": 90}))


def fake_program(folder: Path, name: str, script: str) -> None:
    (folder / name).write_text(f"#!/bin/sh\n{script}\n")
    (folder / name).chmod(0o755)


def test_a_job_pending_for_a_reason_that_never_clears_is_cancelled_and_named(monkeypatch, tmp_path: Path):
    sweep = tmp_path / "sweep" / ".submitit"
    fake_program(tmp_path, "squeue", f"echo '41_[0-1]|PartitionConfig|{sweep}/.submission_file_x.sh'\n"
                                     f"echo '40|Priority|{tmp_path}/other/.submission_file_y.sh'")  # fmt: skip
    fake_program(tmp_path, "scancel", f'echo "$@" > {tmp_path}/cancelled')
    monkeypatch.setenv("PATH", f"{tmp_path}{os.pathsep}{os.environ['PATH']}")
    watch = PendingWatch(sweep)
    watch.settings.pending_poll_s = 0.01
    watch.start()
    watch.join(timeout=30)
    assert watch.reason == "PartitionConfig"
    assert (tmp_path / "cancelled").read_text().split() == ["41"], "only this sweep's jobs"


def test_a_missing_scontrol_leaves_the_job_not_cancelled(monkeypatch, tmp_path: Path):
    monkeypatch.setenv(JOB_ID, "7")
    monkeypatch.setenv("PATH", str(tmp_path))
    assert job_cancelled() is False


def test_lightnings_own_slurm_requeue_is_off_in_a_slurm_job(monkeypatch):
    monkeypatch.delenv(JOB_ID, raising=False)
    assert lightning_plugins(OmegaConf.create({})) == {}
    monkeypatch.setenv(JOB_ID, "7")
    (plugin,) = lightning_plugins(OmegaConf.create({}))["plugins"]
    assert plugin.auto_requeue is False


@pytest.mark.skipif(
    not plugin_installed("hydra_plugins.hydra_submitit_launcher"), reason="pip install -e '.[slurm]'"
)
def test_the_launcher_exports_the_requeue_signal_whatever_setup_holds():
    from hydra_plugins.gesture_slurm import GestureSlurmLauncher

    launcher = GestureSlurmLauncher(setup=["module load python"], submitit_folder="x")
    assert launcher.submitit.params["setup"] == [
        "module load python",
        f"export SUBMITIT_PREEMPT_SIGNAL={settings().preempt_signal}",
    ]
