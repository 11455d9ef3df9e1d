"""Benchmark: a SLURM job signalled mid-run, from the signal to training again after its requeue.

Run as `python -m experiments.bench_slurm_requeue` on a machine with a SLURM cluster (here the
one-node cluster of tests/slurm/start_cluster.sh; SLURM_CONF names its config). A one-job sweep
through `hydra/launcher=slurm` trains the demo with the tiny net; once its first epoch's last.ckpt
is written the job gets SIGTERM (what the launcher has SLURM send `signal_delay_s` before the time
limit, and what a preemption sends). Measured: signal to requeued (submitit's handler), requeued to
running again (SLURM: the credential lifetime a requeued job waits, `AuthInfo=cred_expire`, then a
scheduling pass), running to resuming last.ckpt (process start, imports, data set-up), and the
epochs lost beyond the one the job was in. The baseline, measured in the same run first: a fresh,
uninterrupted job of the same sweep, from its submission to training (its `net: ...` line); the
requeued job's signal to training (the same line of its second run) is given as a ratio of it. The
work folder (/tmp/bench_slurm_requeue_*) is removed at the end. Without a cluster it reports that
and measures nothing.
"""

from __future__ import annotations

import csv
import datetime
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from experiments.configs import build_demo_dataset
from experiments.targets import BenchReport, Target
from tests.demo_training import DEMO_MINUTES, TINY_NET

EPOCHS, BATCHES = 6, 4
WAIT_S, POLL_S = 600.0, 0.2
BACK_TRAINING_GOAL_S = 60.0
"""Signal to training again on the one-node cluster (cred_expire 10 s, scheduling passes every 2 s)."""
QUICK = {"epochs": 4, "batches": 2}
"""`main`'s sizes in `make bench-quick`."""
RESUMED = re.compile(r"^\[([\d-]+ [\d:,]+)\]\[gesture\.slurm\]\[INFO\] - SLURM requeued this job", re.M)
TRAINING = re.compile(r"^\[([\d-]+ [\d:,]+)\]\[[\w.]+\]\[INFO\] - net: ", re.M)
REQUEUED = re.compile(r"^submitit INFO \(([\d-]+ [\d:,]+)\) - Requeued job", re.M)
LOG_TIME = "%Y-%m-%d %H:%M:%S,%f"


def cluster_answers() -> bool:
    """Whether a SLURM controller answers `sinfo`."""
    try:
        return subprocess.run(["sinfo", "-h"], capture_output=True, timeout=30).returncode == 0
    except (FileNotFoundError, subprocess.TimeoutExpired):
        return False


def slurm_starts(job_id: str) -> list[float]:
    """The start (a Unix time, whole seconds) of every run of the job, requeued ones included."""
    lines = subprocess.run(["sacct", "-D", "-X", "-n", "-P", "-o", "Start", "-j", job_id],
                           capture_output=True, text=True, check=True).stdout.split()  # fmt: skip
    return [datetime.datetime.fromisoformat(line).timestamp() for line in lines]


def logged_time(pattern: re.Pattern, text: str, which: int = 0) -> float:
    """The Unix time of the log line of `text` that `pattern` (its group 1: the time) matches, the
    first (`which`: that one, -1 the last)."""
    return datetime.datetime.strptime(pattern.findall(text)[which], LOG_TIME).timestamp()


def validated_epochs(metrics: Path) -> list[int]:
    """The epochs a CSV logger's metrics.csv holds a validation score of."""
    with metrics.open(newline="") as file:
        return sorted({int(row["epoch"]) for row in csv.DictReader(file) if row.get("val/recording_l1")})


def main(epochs: int = EPOCHS, batches: int = BATCHES) -> BenchReport:
    """Signal one job of `epochs` epochs of `batches` batches after its first epoch; a Markdown
    table of the phases from the signal to resuming, and the epochs lost."""
    if not cluster_answers():
        return BenchReport(
            "No SLURM cluster answers `sinfo` (tests/slurm/start_cluster.sh starts one): not measured."
        )
    work = Path(tempfile.mkdtemp(prefix="bench_slurm_requeue_"))
    try:
        return measure(work, epochs, batches)
    finally:
        shutil.rmtree(work, ignore_errors=True)


def sweep_command(log_dir: Path, dataset: Path, cache: Path, epochs: int, batches: int) -> list[str]:
    """The one-job demo sweep through hydra/launcher=slurm, writing under `log_dir`."""
    return [sys.executable, "-m", "gesture.train", "-m", "+experiment=demo", "hydra/launcher=slurm",
            "hydra.launcher.cpus_per_task=1", "hydra.launcher.mem_gb=1", f"paths.log_dir={log_dir}",
            f"data.root={dataset}", "data.builder=null", f"data.cache_dir={cache}", "logger=csv",
            "data.val_recordings=1", "data.val_free_run_sentences=2", f"trainer.max_epochs={epochs}",
            f"+trainer.limit_train_batches={batches}", *TINY_NET]  # fmt: skip


def measure(work: Path, epochs: int, batches: int) -> BenchReport:
    """`main`'s measurement in the folder `work`: the baseline job, then the signalled one."""
    dataset = build_demo_dataset(work / "demo", DEMO_MINUTES)
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONUNBUFFERED": "1"}
    submitted = time.time()
    baseline = subprocess.run(sweep_command(work / "baseline", dataset, work / "cache", 1, batches), env=env,
                              capture_output=True, text=True, timeout=WAIT_S)  # fmt: skip
    if baseline.returncode != 0:
        return BenchReport(f"The baseline sweep failed: {baseline.stderr[-2000:]}")
    (baseline_log,) = work.glob("baseline/train/demo/multiruns/*/0/train.log")
    baseline_s = logged_time(TRAINING, baseline_log.read_text()) - submitted
    (baseline_job,) = [f.name for f in (baseline_log.parent.parent / ".submitit").iterdir() if f.is_dir()]
    command = sweep_command(work, dataset, work / "cache", epochs, batches)
    sweep = subprocess.Popen(command, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + WAIT_S
    while not list(work.glob("train/demo/multiruns/*/0/checkpoints/last.ckpt")):
        if sweep.poll() is not None or time.monotonic() > deadline:
            return BenchReport(
                f"The sweep ended or stalled before its first epoch: {sweep.stderr.read()[-2000:]}"
            )
        time.sleep(POLL_S)
    (run,) = work.glob("train/demo/multiruns/*/0")
    (job_id,) = [folder.name for folder in (run.parent / ".submitit").iterdir() if folder.is_dir()]
    signalled = time.time()
    subprocess.run(["scancel", "--signal=TERM", job_id], check=True)
    _, stderr = sweep.communicate(timeout=WAIT_S)
    if sweep.returncode != 0:
        return BenchReport(f"The signalled sweep failed: {stderr[-2000:]}")
    restarted = slurm_starts(job_id)[1]
    requeued = logged_time(
        REQUEUED, "".join(p.read_text() for p in (run.parent / ".submitit").glob("*/*_log.*"))
    )
    resumed = logged_time(RESUMED, (run / "train.log").read_text())
    training = logged_time(TRAINING, (run / "train.log").read_text(), -1)
    before = validated_epochs(run / "csv" / "version_0" / "metrics.csv")
    after = validated_epochs(run / "csv" / "version_1" / "metrics.csv")
    lost = after[0] - (before[-1] + 1)
    rows = [
        ("signal to requeued (submitit's handler)", requeued - signalled),
        (
            "requeued to running again (cred_expire, a scheduling pass; sacct, whole seconds)",
            restarted - requeued,
        ),
        ("running again to resuming last.ckpt (process start, imports, data)", resumed - restarted),
        ("signal to resuming last.ckpt", resumed - signalled),
        ("signal to training again (its `net:` line)", training - signalled),
        ("baseline: a fresh job, submission to training (its `net:` line)", baseline_s),
    ]
    table = "\n".join(["| phase | seconds |", "|---|---|", *(f"| {name} | {s:.1f} |" for name, s in rows)])
    markdown = (
        f"SLURM job {job_id}, run folder {run}: epochs {before} before the signal, "
        f"{after} after the requeue; epochs lost beyond the one it was in: {lost}. Signal to training "
        f"again is {(training - signalled) / baseline_s:.2f} x a fresh job's submission to training "
        f"(the baseline, this run: SLURM job {baseline_job}).\n\n{table}"
    )
    return BenchReport(markdown, [
        Target("SLURM requeue: signal to resuming last.ckpt (s)", resumed - signalled, BACK_TRAINING_GOAL_S,
               fmt="{:.1f}", limit="cred_expire and the scheduling interval of the cluster, then Python's start"),
        Target("SLURM requeue: epochs lost beyond the current one", lost, 0, fmt="{:.0f}"),
    ])  # fmt: skip


if __name__ == "__main__":
    print(main(**QUICK) if "--quick" in sys.argv else main())
