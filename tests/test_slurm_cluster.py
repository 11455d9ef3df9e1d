"""Sweeps on a real SLURM cluster (tests/slurm/start_cluster.sh; CI starts it before the tests):
`hydra/launcher=slurm` submits each job with sbatch; a sweep cancelled with scancel resumes job by
job; a job signalled before its time limit (submitit requeues it) and a job preempted by the
`urgent` partition (SLURM requeues it) come back, resume their own last.ckpt and end bit for bit as
an uninterrupted run; a job of two SLURM tasks trains with DDP (gloo).

The SLURM job ids and run folders are printed (`report`). The jobs do the least that shows it: the
tiny net, two or four training batches an epoch, the features already cached."""

from __future__ import annotations

import csv
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

from gesture.hydra_extras import plugin_installed
from tests import test_submitit_local
from tests.demo_training import REPO, TINY_NET, environment
from tests.real_programs import require_program

filled_cache = test_submitit_local.filled_cache
DEFAULT_SLURM_CONF = Path("/tmp/gesture-slurm/etc/slurm.conf")
METRIC = "val/recording_l1"
WAIT_S = 300.0
POLL_S = 0.5


def slurm_conf() -> str | None:
    """SLURM_CONF, else the config tests/slurm/start_cluster.sh writes by default, where it exists."""
    return os.environ.get("SLURM_CONF") or (str(DEFAULT_SLURM_CONF) if DEFAULT_SLURM_CONF.is_file() else None)


def slurm_environment() -> dict[str, str]:
    """The tests' environment with the cluster's config; the jobs import this checkout's code."""
    env = environment()
    conf = slurm_conf()
    if conf:
        env["SLURM_CONF"] = conf
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(REPO), env.get("PYTHONPATH")]))
    return env


def cluster_answers() -> bool:
    """Whether sbatch is on PATH and a SLURM controller answers (`sinfo`)."""
    try:
        done = subprocess.run(["sinfo", "-h"], env=slurm_environment(), capture_output=True, timeout=30)
    except (FileNotFoundError, subprocess.TimeoutExpired):
        return False
    return done.returncode == 0 and bool(done.stdout.strip())


pytestmark = [
    pytest.mark.slow,
    pytest.mark.real,
    require_program(
        "the Hydra submitit launcher",
        "pip install -e '.[slurm]'",
        found=plugin_installed("hydra_plugins.hydra_submitit_launcher"),
    ),
    require_program("a SLURM cluster", "tests/slurm/start_cluster.sh", found=cluster_answers()),
]

SWEEP = ["hydra/launcher=slurm", "hydra.launcher.cpus_per_task=1", "hydra.launcher.mem_gb=1",
         "logger=csv", "data.builder=null", "data.num_workers=0", "data.val_recordings=1",
         "data.val_free_run_sentences=2", *TINY_NET]  # fmt: skip


def train_command(log_dir: Path, demo_dataset: Path, cache: Path, *overrides: str) -> list[str]:
    """`python -m gesture.train` of the demo with `overrides`: a sweep (`-m`) where they pick a launcher."""
    sweep = ["-m"] if any(o.startswith("hydra/launcher=") for o in overrides) else []
    return [sys.executable, "-m", "gesture.train", *sweep, "+experiment=demo", f"paths.log_dir={log_dir}",
            f"data.root={demo_dataset}", f"data.cache_dir={cache}", *overrides]  # fmt: skip


def start(command: list[str]) -> subprocess.Popen:
    return subprocess.Popen(
        command, cwd=REPO, env=slurm_environment(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )


def finish(process: subprocess.Popen) -> tuple[int, str, str]:
    """(exit status, stdout, stderr) of `process`, given WAIT_S to end."""
    stdout, stderr = process.communicate(timeout=WAIT_S)
    return process.returncode, stdout, stderr


def slurm(*command: str) -> str:
    """The stdout of a SLURM client command run against the cluster."""
    return subprocess.run(command, env=slurm_environment(), capture_output=True, text=True, check=True).stdout


def wait_for(condition, process: subprocess.Popen | None = None) -> None:
    """Poll `condition()` until it holds; fail if `process` ends first or WAIT_S passes."""
    deadline = time.monotonic() + WAIT_S
    while not condition():
        if process is not None and process.poll() is not None:
            raise AssertionError(
                f"the sweep ended (status {process.returncode}): {process.stderr.read()[-3000:]}"
            )
        assert time.monotonic() < deadline, f"the condition did not hold within {WAIT_S} s"
        time.sleep(POLL_S)


def the_sweep(log_dir: Path) -> Path:
    (sweep,) = log_dir.glob("train/demo/multiruns/*")
    return sweep


def has_checkpoints(log_dir: Path, jobs: int) -> bool:
    return len(list(log_dir.glob("train/demo/multiruns/*/*/checkpoints/last.ckpt"))) == jobs


def job_ids(sweep: Path) -> dict[str, str]:
    """Sweep job number -> its SLURM job id, from submitit's folders: one per job (`<array>_<job>`
    for a sweep of several jobs, a job array; `<job id>` for a sweep of one)."""
    folders = sorted(folder.name for folder in (sweep / ".submitit").iterdir() if folder.is_dir())
    tasks = [name for name in folders if "_" in name]
    return {name.rsplit("_", 1)[1]: name for name in tasks} if tasks else {"0": folders[0]}


def job_log(sweep: Path, job_id: str) -> str:
    """Both runs (before and after a requeue) of a job's stdout and stderr, as submitit appends them."""
    folder = sweep / ".submitit" / job_id
    return "".join(path.read_text() for path in sorted(folder.glob("*_log.*")))


def states(job_id: str) -> list[str]:
    """Every SLURM state the job went through, its requeued runs included (`sacct -D`)."""
    lines = slurm("sacct", "-D", "-n", "-P", "-X", "-o", "State", "-j", job_id).splitlines()
    return [line.strip() for line in lines]


def last_checkpoint(run: Path) -> dict:
    return torch.load(run / "checkpoints" / "last.ckpt", map_location="cpu", weights_only=True)


def scores(run: Path, version: int) -> dict[int, float]:
    """Epoch -> val/recording_l1 as the run's CSV logger `version` recorded it."""
    with open(run / "csv" / f"version_{version}" / "metrics.csv", newline="") as file:
        return {int(row["epoch"]): float(row[METRIC]) for row in csv.DictReader(file) if row.get(METRIC)}


@pytest.fixture
def report(capsys):
    """`report(line)`: print a line into the test output even without `-s` (job ids, run folders)."""

    def show(line: str) -> None:
        with capsys.disabled():
            print(f"\n[slurm] {line}", end="")

    return show


def test_a_cancelled_two_job_sweep_resumes_each_job_and_reports_its_best_score(
    demo_dataset, filled_cache, tmp_path, report
):
    """A 2-job sweep through hydra/launcher=slurm is cancelled with scancel once both jobs saved an
    epoch (its SIGTERM requeues neither): the sweep ends in one line naming the resume; `ckpt_path=last hydra.sweep.dir=` resumes
    each job from its own last.ckpt, and the sweep prints each job's best score and run folder."""
    common = train_command(tmp_path, demo_dataset, filled_cache, *SWEEP, "+trainer.limit_train_batches=2",
                           "model.optimizer.lr=1e-3,2e-3")  # fmt: skip
    sweep_process = start([*common, "trainer.max_epochs=100"])
    wait_for(lambda: has_checkpoints(tmp_path, 2), sweep_process)
    sweep = the_sweep(tmp_path)
    ids = job_ids(sweep)
    array = ids["0"].split("_")[0]
    slurm("scancel", array)
    status, _, stderr = finish(sweep_process)
    report(f"cancelled sweep {sweep}: SLURM jobs {', '.join(ids.values())}")
    last_line = stderr.strip().splitlines()[-1]
    assert status == 2 and last_line.startswith("error: SLURM job"), stderr[-3000:]
    assert "CANCELLED" in last_line and f"ckpt_path=last hydra.sweep.dir={sweep}" in last_line
    for job_id in ids.values():
        assert [state.split()[0] for state in states(job_id)] == ["CANCELLED"], "scancel requeued no job"
    saved = {job: last_checkpoint(sweep / job)["epoch"] for job in ("0", "1")}
    epochs = max(saved.values()) + 2

    status, stdout, stderr = finish(
        start([*common, f"trainer.max_epochs={epochs}", "ckpt_path=last", f"hydra.sweep.dir={sweep}"])
    )
    assert status == 0, stderr[-3000:]
    resumed = job_ids(sweep)
    for job in ("0", "1"):
        (line,) = [line for line in stdout.splitlines() if line.startswith(f"sweep job {job} ")]
        report(line)
        assert f"(SLURM job {resumed[job]})" in line and line.endswith(f"run folder {sweep / job}")
        score = float(line.split("(best) ")[1].split(",")[0])
        before, after = scores(sweep / job, 0), scores(sweep / job, 1)
        assert score == pytest.approx(min([*before.values(), *after.values()]), rel=1e-5)
        assert last_checkpoint(sweep / job)["epoch"] == epochs - 1
        assert sorted(after) == list(range(saved[job] + 1, epochs)), (
            f"job {job} resumed from its own last.ckpt (epoch {saved[job]})"
        )


def test_a_job_cancelled_during_its_start_up_stays_cancelled(demo_dataset, filled_cache, tmp_path, report):
    """scancel as soon as the job's train.log exists (Hydra has set the job up; data and model are not
    built yet): its SIGTERM requeues nothing, the job ends CANCELLED and the sweep names the resume."""
    sweep_process = start(train_command(tmp_path, demo_dataset, filled_cache, *SWEEP, "trainer.max_epochs=100",
                                        "+trainer.limit_train_batches=2", "seed=1"))  # fmt: skip
    wait_for(lambda: bool(list(tmp_path.glob("train/demo/multiruns/*/0/train.log"))), sweep_process)
    sweep = the_sweep(tmp_path)
    job_id = job_ids(sweep)["0"]
    slurm("scancel", job_id)
    status, _, stderr = finish(sweep_process)
    report(f"cancelled at start-up: SLURM job {job_id}, went through {' -> '.join(states(job_id))}")
    last_line = stderr.strip().splitlines()[-1]
    assert status == 2 and "CANCELLED" in last_line, stderr[-3000:]
    assert f"ckpt_path=last hydra.sweep.dir={sweep}" in last_line
    assert [state.split()[0] for state in states(job_id)] == ["CANCELLED"], "scancel requeued the job"


def test_a_signalled_and_a_preempted_job_resume_and_end_as_an_uninterrupted_run(
    demo_dataset, filled_cache, tmp_path, report
):
    """Two identical jobs (dropout on) save their first epoch; then job 0 gets SIGTERM (what the
    launcher asks SLURM to send before the time limit) and job 1 is preempted by a job of the
    `urgent` partition that needs every CPU (SLURM sends SIGTERM within the partition's GraceTime);
    submitit requeues each at that signal. Both come back, resume their own last.ckpt, lose no epoch before the one they were in, and end with the
    weights, bit for bit, of a run that was never interrupted."""
    settings = ["+trainer.limit_train_batches=4", "trainer.max_epochs=8", "model.encoder.dropout=0.3"]
    uninterrupted = start(train_command(tmp_path / "uninterrupted", demo_dataset, filled_cache,
                                        "logger=csv", "data.builder=null", "data.num_workers=0",
                                        "data.val_recordings=1", "data.val_free_run_sentences=2",
                                        *TINY_NET, *settings))  # fmt: skip
    log_dir = tmp_path / "slurm"
    sweep_process = start(
        train_command(log_dir, demo_dataset, filled_cache, *SWEEP, *settings, "seed=1234,1234")
    )
    wait_for(lambda: has_checkpoints(log_dir, 2), sweep_process)
    sweep = the_sweep(log_dir)
    ids = job_ids(sweep)
    slurm("scancel", "--signal=TERM", ids["0"])
    cpus = slurm("sinfo", "-h", "-o", "%c").split()[0]
    preemptor = slurm("sbatch", "--parsable", "-p", "urgent", "-c", cpus, "--mem=100", "-o", "/dev/null",
                      "--wrap", "sleep 1").strip()  # fmt: skip
    report(f"sweep {sweep}: job 0 SLURM job {ids['0']} signalled (TERM), job 1 SLURM job {ids['1']} "
           f"preempted by SLURM job {preemptor} (partition urgent)")  # fmt: skip
    status, stdout, stderr = finish(sweep_process)
    assert status == 0, stderr[-3000:]
    assert finish(uninterrupted)[0] == 0
    (reference_run,) = (tmp_path / "uninterrupted").glob("train/demo/runs/*")
    reference = last_checkpoint(reference_run)
    for job in ("0", "1"):
        log = job_log(sweep, ids[job])
        report(
            f"job {job} (SLURM job {ids[job]}) went through {' -> '.join(states(ids[job]))}; run folder {sweep / job}"
        )
        assert (
            "Caught signal SIGTERM" in log and "SLURM requeued this job (restart 1): resuming its own" in log
        )
        resumed = sorted(scores(sweep / job, 1))
        report(f"job {job}: epochs {sorted(scores(sweep / job, 0))} before, {resumed} after the requeue")
        assert resumed[0] - max(scores(sweep / job, 0)) == 1, "no epoch lost but the one it was in"
        final = last_checkpoint(sweep / job)
        assert final["global_step"] == reference["global_step"]
        assert all(
            torch.equal(final["state_dict"][k], reference["state_dict"][k]) for k in reference["state_dict"]
        )
        assert states(ids[job])[0] in ("REQUEUED", "PREEMPTED") and states(ids[job])[-1] == "COMPLETED"
    assert states(preemptor) == ["COMPLETED"]


def test_a_job_of_two_slurm_tasks_trains_the_demo_with_ddp(demo_dataset, filled_cache, tmp_path, report):
    """trainer=ddp trainer.devices=2 on CPU: the job runs two SLURM tasks (tasks_per_node follows
    trainer.devices), which Lightning makes the two ranks of one gloo process group."""
    command = train_command(tmp_path, demo_dataset, filled_cache, *SWEEP, "+trainer.limit_train_batches=2",
                            "trainer.max_epochs=1", "trainer=ddp", "trainer.devices=2",
                            "trainer.accelerator=cpu", "data.pin_memory=false")  # fmt: skip
    status, stdout, stderr = finish(start(command))
    assert status == 0, stderr[-3000:]
    sweep = the_sweep(tmp_path)
    job_id = job_ids(sweep)["0"]
    report(f"DDP job: SLURM job {job_id}, run folder {sweep / '0'}")
    tasks = slurm("sacct", "-n", "-P", "-o", "JobID,NTasks", "-j", job_id).split()
    assert f"{job_id}.0|2" in tasks, tasks
    log = job_log(sweep, job_id)
    assert "GLOBAL_RANK: 0, MEMBER: 1/2" in log and "GLOBAL_RANK: 1, MEMBER: 2/2" in log
    assert "distributed_backend=gloo" in log
    assert last_checkpoint(sweep / "0")["epoch"] == 0


def test_a_partition_the_cluster_lacks_and_a_job_that_fails_at_start_are_one_line_and_exit_status_2(
    demo_dataset, filled_cache, tmp_path, report
):
    """sbatch refuses a partition that does not exist: the sweep says so in one line, naming it; a
    job whose training stops at start (no such data folder) fails, and the sweep names its SLURM job,
    its error and its log in one line. Neither waits for anything."""
    one_epoch = [*SWEEP, "trainer.max_epochs=1", "+trainer.limit_train_batches=1"]
    status, _, stderr = finish(start(train_command(tmp_path, demo_dataset, filled_cache, *one_epoch,
                                                   "hydra.launcher.partition=nowhere")))  # fmt: skip
    (last_line,) = stderr.strip().splitlines()
    report(f"partition=nowhere: {last_line}")
    assert status == 2 and last_line.startswith("error: SLURM refused the sweep's jobs: sbatch: error:")
    assert "partition=nowhere" in last_line and "Invalid partition" in last_line

    cpus = int(slurm("sinfo", "-h", "-o", "%c").split()[0])
    status, _, stderr = finish(start(train_command(tmp_path, demo_dataset, filled_cache, *one_epoch,
                                                   f"hydra.launcher.cpus_per_task={cpus * 32}")))  # fmt: skip
    (last_line,) = stderr.strip().splitlines()
    report(f"cpus_per_task={cpus * 32}: {last_line}")
    assert status == 2 and f"cpus_per_task={cpus * 32}" in last_line, "refused (EnforcePartLimits), no hang"

    missing = tmp_path / "no_such_dataset"
    status, _, stderr = finish(start(train_command(tmp_path, missing, filled_cache, *one_epoch)))
    last_line = stderr.strip().splitlines()[-1]
    report(f"data.root={missing}: {last_line}")
    assert status == 2 and last_line.startswith("error: SLURM job "), stderr[-3000:]
    assert "ended FAILED without a result" in last_line and str(missing) in last_line
    assert "_log.err)" in last_line


def test_the_stop_of_another_owner_leaves_the_cluster_running(report):
    """stop_cluster.sh of an owner that started none of the daemons (a second checkout, CI beside a
    developer's cluster) ends none of them and cancels no job."""
    env = {**slurm_environment(), "GESTURE_SLURM_OWNER": "not-the-owner"}
    done = subprocess.run([str(REPO / "tests" / "slurm" / "stop_cluster.sh")], env=env, capture_output=True,
                          text=True, timeout=WAIT_S)  # fmt: skip
    report(f"stop by another owner: {' / '.join(done.stdout.splitlines())}")
    assert done.returncode == 0, done.stderr
    assert "stopped" not in done.stdout and "slurmctld left running" in done.stdout
    assert cluster_answers()
