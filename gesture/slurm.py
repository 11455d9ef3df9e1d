"""SLURM jobs of a sweep (`hydra/launcher=slurm`, hydra_plugins/gesture_slurm): where a requeued job
resumes, and the one line a sweep prints when SLURM refused its jobs or one ended without a result.

A job that SLURM requeues (preempted, or requeued by submitit at the SIGTERM it gets
`hydra.launcher.signal_delay_s` before its time limit) runs again with the same settings in the same
run folder; `requeued_job_checkpoint` has it resume that folder's last.ckpt, its last whole epoch.
The requeue itself sends the job SIGTERM again, and so does `scancel`: `handle_sigterm_once` keeps
submitit's handler from requeueing a job twice (the second fails, and the job would end with that
error as its result) or requeueing a cancelled one.
"""

from __future__ import annotations

import contextlib
import io
import logging
import os
import re
import signal
import subprocess
import sys
import threading
from collections.abc import Sequence
from pathlib import Path
from types import FrameType
from typing import Any

from hydra.core.utils import JobReturn
from omegaconf import DictConfig, OmegaConf

from gesture.cli import run_reporting_input_errors
from gesture.config import CONF_DIR
from gesture.errors import InputError

log = logging.getLogger(__name__)

REQUEUE_COUNT = "SLURM_RESTART_COUNT"
"""The environment variable in which SLURM tells a job how often it was requeued (unset: never)."""
NOT_REQUEUED = ("", "0")
JOB_ID = "SLURM_JOB_ID"
SETTINGS_FILE = CONF_DIR / "common" / "slurm.yaml"
ASKED = ("partition", "account", "nodes", "tasks_per_node", "cpus_per_task", "mem_gb", "gpus_per_node",
         "timeout_min")  # fmt: skip
UNREACHABLE = ("Unable to contact slurm controller", "Socket timed out", "Zero Bytes were transmitted")


def settings() -> DictConfig:
    """The SLURM path's settings: conf/common/slurm.yaml."""
    return OmegaConf.load(SETTINGS_FILE)


def requeued_job_checkpoint(output_dir: Path) -> str | None:
    """`output_dir/checkpoints/last.ckpt` (as a string) when this process runs in a SLURM job that
    was requeued and its run before wrote that checkpoint, logged; else None."""
    restarts = os.environ.get(REQUEUE_COUNT, "")
    last = output_dir / "checkpoints" / "last.ckpt"
    if restarts in NOT_REQUEUED or not last.is_file():
        return None
    log.info("SLURM requeued this job (restart %s): resuming its own %s", restarts, last)
    return str(last)


def handle_sigterm_once() -> None:
    """Make this process's SIGTERM handler, where it has one of its own (a submitit job's, which
    requeues the job), run at the first SIGTERM only, and not when the SLURM job was cancelled
    (`scancel` sends SIGTERM too, and a cancelled job can be requeued); later SIGTERMs are ignored.
    Only from the main thread."""
    handler = signal.getsignal(signal.SIGTERM)
    if not callable(handler):
        return
    handled = False

    def once(signum: int, frame: FrameType | None) -> None:
        nonlocal handled
        if not handled:
            handled = True
            if not job_cancelled():
                handler(signum, frame)

    signal.signal(signal.SIGTERM, once)


def job_cancelled() -> bool:
    """Whether SLURM (`scontrol show job $SLURM_JOB_ID`) has this process's job as cancelled: its
    state CANCELLED, or COMPLETING while its processes are signalled (a job that is preempted or
    warned of its time limit stays RUNNING). False where scontrol is missing or takes longer than
    `scontrol_timeout_s` (conf/common/slurm.yaml): the job is requeued, as submitit alone would."""
    job = os.environ.get(JOB_ID)
    if job is None:
        return False
    try:
        shown = subprocess.run(["scontrol", "-o", "show", "job", job], capture_output=True, text=True,
                               timeout=float(settings().scontrol_timeout_s))  # fmt: skip
    except (OSError, subprocess.TimeoutExpired):
        return False
    return re.search(r"\bJobState=(CANCELLED|COMPLETING)\b", shown.stdout) is not None


def launch_reporting_failures(
    launcher: Any, config: DictConfig, job_overrides: Sequence[Sequence[str]], initial_job_idx: int
) -> Sequence[JobReturn]:
    """`launcher.launch(job_overrides, initial_job_idx)` (a hydra-submitit-launcher launcher, whose
    jobs it submits and waits for); a time limit too short for the launcher's signal
    (`check_time_limit`), a submission that sbatch refused, a job that pends for a reason that never
    clears (`PendingWatch`: its jobs are cancelled), or a job that ended without a result (failed,
    cancelled, out of time), is an InputError that `run_reporting_input_errors` prints in one line
    (exit status 2; `debug=true`: the traceback). Prints a line per finished job: `job_report`."""
    from submitit.core.utils import UncompletedJobError

    def launch() -> Sequence[JobReturn]:
        check_time_limit(config.hydra.launcher)
        watch = PendingWatch(Path(str(config.hydra.sweep.dir)).expanduser().absolute() / ".submitit")
        watch.start()
        # submitit prints a refusing sbatch's stderr itself: held back, it is shown on success only.
        printed = io.StringIO()
        try:
            with contextlib.redirect_stderr(printed):
                returns = launcher.launch(job_overrides, initial_job_idx)
        except UncompletedJobError as error:
            cause = error.__cause__
            refused = isinstance(cause, subprocess.CalledProcessError) and "sbatch" in str(cause.cmd)
            if watch.reason is not None:
                message = never_started(watch.reason, config.hydra.launcher)
            elif refused:
                message = refused_submission(str(error), config.hydra.launcher)
            else:
                message = failed_job(str(error), str(config.hydra.sweep.dir))
            raise InputError(message) from error
        finally:
            watch.done.set()
        sys.stderr.write(printed.getvalue())
        for job in returns:
            print(job_report(job))
        return returns

    return run_reporting_input_errors(launch, debug=bool(config.get("debug")))


def check_time_limit(launcher: DictConfig) -> None:
    """InputError when the time limit `launcher.timeout_min` is no longer than the signal delay plus
    the up to `early_signal_s` (conf/common/slurm.yaml) SLURM may send the signal earlier: the job
    would be signalled, requeued or killed, at its start."""
    limit_s = int(launcher.timeout_min) * 60
    early_s = int(settings().early_signal_s)
    if limit_s <= int(launcher.signal_delay_s) + early_s:
        raise InputError(
            f"hydra.launcher.timeout_min ({limit_s} s) must exceed signal delay + {early_s} s "
            f"(hydra.launcher.signal_delay_s={launcher.signal_delay_s}): SLURM would signal the job at its start"
        )


class PendingWatch(threading.Thread):
    """Looks at the pending SLURM jobs submitted from `folder` (a sweep's .submitit folder: squeue's
    command) every `pending_poll_s`; the first whose reason is one of `never_starting_reasons`
    (conf/common/slurm.yaml) is kept in `reason`, and the jobs are cancelled (submitit then stops
    waiting). Ends when `done` is set."""

    def __init__(self, folder: Path) -> None:
        super().__init__(daemon=True)
        self.folder = folder
        self.settings = settings()
        self.reason: str | None = None
        self.done = threading.Event()

    def run(self) -> None:
        while not self.done.wait(float(self.settings.pending_poll_s)):
            pending = pending_jobs(self.folder, float(self.settings.squeue_timeout_s))
            stuck = [
                (job, why)
                for job, why in pending
                if why.startswith(tuple(self.settings.never_starting_reasons))
            ]
            if stuck:
                self.reason = stuck[0][1]
                jobs = sorted({job.split("_")[0] for job, _ in pending})
                subprocess.run(
                    ["scancel", *jobs], capture_output=True, timeout=float(self.settings.squeue_timeout_s)
                )
                return


def pending_jobs(folder: Path, timeout_s: float) -> list[tuple[str, str]]:
    """(job id, reason) of each pending job whose command is in `folder` (`squeue`); none where
    squeue fails or takes longer than `timeout_s`."""
    try:
        shown = subprocess.run(["squeue", "-h", "-t", "PENDING", "-o", "%i|%r|%o"], capture_output=True,
                               text=True, timeout=timeout_s)  # fmt: skip
    except (OSError, subprocess.TimeoutExpired):
        return []
    lines = [line.split("|", 2) for line in shown.stdout.splitlines() if line.count("|") >= 2]
    return [(job, why) for job, why, command in lines if command.startswith(f"{folder}/")]


def never_started(why: str, launcher: DictConfig) -> str:
    """The message for the sweep's jobs that pended for a reason (`why`) that never clears."""
    return (
        f"SLURM can never start the sweep's jobs (pending, Reason={why}): the request exceeds what the "
        f"partition's nodes have (asked for hydra.launcher.{{{asked(launcher)}}}); the jobs were cancelled"
    )


def job_report(job: JobReturn) -> str:
    """`sweep job N (SLURM job ID): METRIC (best) VALUE, run folder DIR` for a finished job (METRIC
    the job config's `optimized_metric`, VALUE what the job returned)."""
    hydra = job.hydra_cfg.hydra
    metric = job.cfg.get("optimized_metric", "result") if job.cfg is not None else "result"
    value = job.return_value
    score = f"{value:.6g}" if isinstance(value, float) else str(value)
    return (
        f"sweep job {hydra.job.num} (SLURM job {hydra.job.id}): {metric} (best) {score}, "
        f"run folder {hydra.runtime.output_dir}"
    )


def refused_submission(stderr: str, launcher: DictConfig) -> str:
    """The message for sbatch's refusal (its `stderr`) of the jobs that `launcher` (the
    hydra.launcher config) asked for."""
    if any(text in stderr for text in UNREACHABLE):
        return f"the SLURM controller is unreachable (is slurmctld running? `sinfo` tells): {reason(stderr)}"
    return (
        f"SLURM refused the sweep's jobs: {reason(stderr)} (asked for hydra.launcher.{{{asked(launcher)}}})"
    )


def asked(launcher: DictConfig) -> str:
    """`partition=..., account=..., ...`: the settings of `launcher` (hydra.launcher) a cluster refuses."""
    return ", ".join(f"{key}={launcher.get(key)}" for key in ASKED)


def failed_job(message: str, sweep_dir: str) -> str:
    """The message for a job of the sweep in `sweep_dir` that ended without a result, from submitit's
    `message` (the job's id, SLURM state and log, where it names them, and the job's error)."""
    found = re.search(r"(\S+?)_(\d+)_(?:log\.err|result\.pkl)", message)
    job = f"SLURM job {Path(found.group(1)).name}" if found else "a SLURM job"
    state = re.search(r"\(state: ([^)]*)\)", message)
    ended = f"ended {state.group(1)}" if state else "failed"
    text = f"{job} of the sweep {ended} without a result: {reason(message)}"
    if found:
        text += f" (its log: {found.group(1)}_{found.group(2)}_log.err)"
    if state and state.group(1).startswith("CANCELLED"):
        text += f"; resume the sweep with ckpt_path=last hydra.sweep.dir={sweep_dir}"
    return text


def reason(message: str) -> str:
    """The cause a failure `message` names: its last line that is a command's one-line error
    (`error: ...`), else the last of a program's (`sbatch: error: ...`), else the last naming an
    exception, else its first line."""
    lines = [line.strip() for line in message.splitlines() if line.strip()]
    patterns = (r"error:", r"[\w-]+: error:", r"[\w.]+(Error|Exception)\b")
    for pattern in patterns:
        found = [line for line in lines if re.match(pattern, line)]
        if found:
            return found[-1].removeprefix("error: ").removesuffix("(debug=true shows the traceback)").strip()
    return lines[0] if lines else "(no message)"


def lightning_plugins(trainer: DictConfig) -> dict[str, Any]:
    """The Trainer's `plugins` in a SLURM job (SLURM_JOB_ID set) whose `trainer` config names none:
    `SLURMEnvironment(auto_requeue=False)`, so that submitit's requeue at SIGTERM is the job's only
    one (Lightning's own, at USR1, would save a mid-epoch hpc_ckpt and requeue too); else {}."""
    if JOB_ID not in os.environ or trainer.get("plugins"):
        return {}
    from lightning.pytorch.plugins.environments import SLURMEnvironment

    return {"plugins": [SLURMEnvironment(auto_requeue=False)]}
