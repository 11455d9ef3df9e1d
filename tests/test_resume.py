"""Resumes and sweeps do what a user means: `ckpt_path=last` takes this run's own checkpoint (a
killed sweep's jobs that never trained start from scratch), the kept best checkpoint survives a
resume (also from a checkpoint Lightning's own ModelCheckpoint wrote), test-only runs test and
print the checkpoint they are given, a sweep gets each job's best score, `test=true` on a test split
without motion stops before training, a resume with DataLoader workers is exact, and `logger=none`
trains.

Most runs here are in-process `train(cfg)` calls of the tiny net on a few batches; the sweep that
resumes a sweep is the real command. Kill-and-resume equality is in tests/test_kill_resume.py.
"""

from __future__ import annotations

import csv
import logging
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from gesture.config import compose_config
from gesture.errors import InputError
from gesture.train import train
from gesture.training.checkpointing import rng_states, set_rng_states
from gesture.training.module import GestureModule
from tests.demo_training import REPO, TINY_NET, environment

pytestmark = pytest.mark.slow

SCRIPTED = "val/scripted"
# Epoch scores of `ScriptedScoreModule`: epoch 1 is the best; epochs 2 and 3 are worse.
SCORES = [0.5, 0.3, 0.9, 0.8]
SWEPT_LRS = (0.001, 0.005)
SCRIPTED_OVERRIDES = (
    "model._target_=tests.test_resume.ScriptedScoreModule",
    f"+model.scores=[{','.join(map(str, SCORES))}]",
    f"optimized_metric={SCRIPTED}",
)


class ScriptedScoreModule(GestureModule):
    """A GestureModule that also logs `val/scripted` = `scores[epoch]` after each validation, so a
    test chooses which epoch is best."""

    def __init__(self, scores: list[float], **kwargs):
        super().__init__(**kwargs)
        self.scores = list(scores)

    def on_validation_epoch_end(self) -> None:
        super().on_validation_epoch_end()
        if not self.trainer.sanity_checking:
            self.log(SCRIPTED, self.scores[self.current_epoch])


def demo_overrides(demo_dataset: Path, cache: Path, log_dir: Path, *overrides: str) -> list[str]:
    """The tiny net on three training batches of the demo data, CSV logs under `log_dir`."""
    return [
        "+experiment=demo", f"data.root={demo_dataset}", "data.builder=null", f"data.cache_dir={cache}",
        f"paths.log_dir={log_dir}", "logger=csv", "data.val_free_run_sentences=2", "data.val_recordings=1",
        "+trainer.limit_train_batches=3", *TINY_NET, *overrides,
    ]  # fmt: skip


@pytest.fixture(scope="module")
def cache(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("resume_cache")


def fit(demo_dataset: Path, cache: Path, run_dir: Path, *overrides: str, multirun: bool = False) -> dict:
    """`train()` in this process, writing into `run_dir` (a folder under LOG/train/demo/)."""
    log_dir = next(folder.parent for folder in run_dir.parents if folder.name == "train")
    cfg = compose_config(
        "train", [*demo_overrides(demo_dataset, cache, log_dir, *overrides), f"paths.output_dir={run_dir}"]
    )
    return train(cfg, multirun) if multirun else train(cfg)


def load(checkpoint: Path) -> dict:
    return torch.load(checkpoint, map_location="cpu", weights_only=True)


def learning_rate(checkpoint: Path) -> float:
    return load(checkpoint)["optimizer_states"][0]["param_groups"][0]["lr"]


def logged_values(run_dir: Path, name: str) -> list[float]:
    """Every value of `name` in all CSV logs of a run folder (a resumed job adds a version)."""
    values = []
    for metrics in sorted(run_dir.glob("csv/version_*/metrics.csv")):
        with metrics.open() as f:
            values += [float(row[name]) for row in csv.DictReader(f) if row.get(name)]
    return values


# ----- ckpt_path=last -----------------------------------------------------------------------------------


@pytest.mark.real
def test_ckpt_path_last_resumes_this_runs_own_checkpoint(demo_dataset, cache, tmp_path, caplog):
    """A sweep resumed with ckpt_path=last: each job resumes its own job of the named sweep, keeps
    its swept rate, trains its epoch and returns its own best; a single run after that resumes the
    single run, not a sweep job (with a warning naming the setting it changed); a sweep without a
    named folder to resume is refused."""
    logs = tmp_path / "logs"
    runs, earlier_sweep = logs / "train" / "demo" / "runs", logs / "train" / "demo" / "multiruns" / "earlier"
    fit(demo_dataset, cache, runs / "single", "model.optimizer.lr=0.003", "trainer.max_epochs=1")
    for job, lr in enumerate(SWEPT_LRS):
        fit(demo_dataset, cache, earlier_sweep / str(job), f"model.optimizer.lr={lr}", "trainer.max_epochs=1")

    command = [
        sys.executable, "-m", "gesture.train", "-m",
        *demo_overrides(demo_dataset, cache, logs, "trainer.max_epochs=2", "ckpt_path=last",
                        f"hydra.sweep.dir={earlier_sweep}", "model.optimizer.lr=" + ",".join(map(str, SWEPT_LRS))),
    ]  # fmt: skip
    done = subprocess.run(command, cwd=REPO, env=environment(), capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-3000:]
    for job, lr in enumerate(SWEPT_LRS):
        last = earlier_sweep / str(job) / "checkpoints" / "last.ckpt"
        assert learning_rate(last) == pytest.approx(lr), f"job {job} resumed another job's checkpoint"
        assert load(last)["epoch"] == 1, f"job {job} trained its second epoch"
    returned = [float(v) for v in re.findall(r"val/recording_l1 \(best\): (\S+)", done.stdout)]
    assert len(returned) == len(SWEPT_LRS)
    for job in range(len(SWEPT_LRS)):
        logged = logged_values(earlier_sweep / str(job), "val/recording_l1")
        assert len(logged) == 2 and returned[job] == pytest.approx(min(logged), rel=1e-5)

    changed = ("model.optimizer.lr=0.004", "trainer.max_epochs=2", "ckpt_path=last")
    with caplog.at_level(logging.WARNING, logger="gesture.checkpoint"):
        fit(demo_dataset, cache, runs / "resumed", *changed)
    resumed = runs / "resumed" / "checkpoints" / "last.ckpt"
    assert load(resumed)["epoch"] == 1 and learning_rate(resumed) == pytest.approx(0.003), "the single run's"
    assert "model.optimizer.lr=0.004 (checkpoint: 0.003)" in caplog.text, "a changed setting is named"

    fresh_job = logs / "train" / "demo" / "multiruns" / "new" / "0"
    with pytest.raises(
        InputError, match=r"ckpt_path=last in a sweep .* no job of .*new has a .* hydra\.sweep\.dir="
    ):
        fit(demo_dataset, cache, fresh_job, "ckpt_path=last", multirun=True)


@pytest.mark.real
def test_a_killed_sequential_sweep_can_be_resumed_to_the_end(demo_dataset, cache, tmp_path, caplog):
    """The basic launcher runs jobs one after another: a sweep killed in job 0 never started job 1.
    Resumed (`-m ... hydra.sweep.dir=THAT ckpt_path=last`), job 0 resumes and job 1, which has no
    last.ckpt, starts from scratch with a logged line."""
    sweep = tmp_path / "logs" / "train" / "demo" / "multiruns" / "killed"
    fit(demo_dataset, cache, sweep / "0", "trainer.max_epochs=1")
    fit(demo_dataset, cache, sweep / "0", "trainer.max_epochs=2", "ckpt_path=last", multirun=True)
    with caplog.at_level(logging.INFO, logger="gesture.checkpoint"):
        fit(demo_dataset, cache, sweep / "1", "trainer.max_epochs=2", "ckpt_path=last", multirun=True)
    assert load(sweep / "0" / "checkpoints" / "last.ckpt")["epoch"] == 1
    assert load(sweep / "1" / "checkpoints" / "last.ckpt")["epoch"] == 1
    assert f"{sweep / '1'} has no checkpoints/last.ckpt" in caplog.text and "from scratch" in caplog.text


# ----- the kept best checkpoint, the sweep's score, test-only ---------------------------------------------


@pytest.fixture(scope="module")
def scripted_runs(demo_dataset, cache, tmp_path_factory) -> dict:
    """Three epochs (best: epoch 1), then a resume that adds a worse fourth epoch and tests."""
    runs = tmp_path_factory.mktemp("scripted") / "logs" / "train" / "demo" / "runs"
    first = fit(demo_dataset, cache, runs / "first", *SCRIPTED_OVERRIDES, "trainer.max_epochs=3")
    resumed = fit(
        demo_dataset,
        cache,
        runs / "resumed",
        *SCRIPTED_OVERRIDES,
        "trainer.max_epochs=4",
        "ckpt_path=last",
        "test=true",
    )
    return {"first": runs / "first", "resumed": runs / "resumed", "returned": (first, resumed), "runs": runs}


def test_a_sweep_gets_the_kept_checkpoints_score_not_the_last_epochs(scripted_runs):
    first, resumed = scripted_runs["returned"]
    assert first[SCRIPTED] == pytest.approx(min(SCORES[:3])), "the last epoch scored 0.9"
    assert resumed[SCRIPTED] == pytest.approx(min(SCORES))


def test_the_best_checkpoint_survives_a_resume_with_a_worse_epoch(scripted_runs):
    best = scripted_runs["first"] / "checkpoints" / "epoch_001.ckpt"
    resumed = scripted_runs["resumed"]
    final = load(resumed / "checkpoints" / "last.ckpt")
    assert final["epoch"] == 3
    (kept,) = [state for key, state in final["callbacks"].items() if SCRIPTED in key]
    assert float(kept["best_model_score"]) == pytest.approx(0.3)
    assert kept["best_model_path"] == str(best) and best.is_file()
    assert not list(resumed.glob("checkpoints/epoch_*.ckpt")), "the worse epoch is not kept"


def test_a_resumed_runs_checkpoints_carry_its_own_config(scripted_runs):
    resumed = scripted_runs["resumed"]
    config = load(resumed / "checkpoints" / "last.ckpt")["gesture"]["config"]
    assert config["paths"]["output_dir"] == str(resumed)
    assert config["ckpt_path"] == "last" and config["trainer"]["max_epochs"] == 4


def test_a_checkpoint_written_by_lightnings_model_checkpoint_keeps_its_best_on_resume(
    scripted_runs, demo_dataset, cache, caplog
):
    """A checkpoint whose callback states are under Lightning's `ModelCheckpoint{...}` keys (as
    checkpoints written before `ResumableModelCheckpoint` hold them), without RNG states: the
    resumed run keeps its best score (epoch 1's 0.3; the resumed epoch 3 scores 0.8) and warns that
    it is not an exact resume."""
    runs = scripted_runs["runs"]
    checkpoint = load(scripted_runs["first"] / "checkpoints" / "last.ckpt")
    checkpoint["callbacks"] = {
        key.replace("ResumableModelCheckpoint{", "ModelCheckpoint{"): state
        for key, state in checkpoint["callbacks"].items()
        if key != "RngStateCallback"
    }
    assert any(key.startswith("ModelCheckpoint{") for key in checkpoint["callbacks"])
    old_format = runs / "old_format.ckpt"
    torch.save(checkpoint, old_format)
    with caplog.at_level(logging.WARNING, logger="gesture.training.checkpointing"):
        returned = fit(
            demo_dataset, cache, runs / "from_old_format", *SCRIPTED_OVERRIDES, "trainer.max_epochs=4",
            f"ckpt_path={old_format}",
        )  # fmt: skip
    assert returned[SCRIPTED] == pytest.approx(0.3), "the best score of the resumed checkpoint was dropped"
    assert "holds no random generator states" in caplog.text


def test_test_only_tests_the_checkpoint_it_is_given(scripted_runs, demo_dataset, cache, capsys):
    """train=false test=true ckpt_path=X scores X and prints it as the tested checkpoint (no best or
    last checkpoint: it wrote none): two checkpoints give two scores, and the resumed run's
    test=true scored its kept best checkpoint (from the earlier run)."""
    first = scripted_runs["first"] / "checkpoints"
    runs = scripted_runs["runs"]
    scores = []
    for path in (first / "epoch_001.ckpt", first / "last.ckpt"):
        capsys.readouterr()
        returned = fit(
            demo_dataset, cache, runs / f"test_{path.stem}", "train=false", "test=true", f"ckpt_path={path}"
        )
        scores.append(returned["test/free_run_l1"])
        printed = capsys.readouterr().out
        assert f"tested checkpoint: {path}\n" in printed
        assert not re.findall(r"(?:best|last) checkpoint:", printed), "a test-only run wrote no checkpoint"
    assert scores[0] != scores[1]
    assert scripted_runs["returned"][1]["test/free_run_l1"] == pytest.approx(scores[0], abs=1e-7)
    with pytest.raises(InputError, match=r"train=false test=true .* ckpt_path="):
        fit(demo_dataset, cache, runs / "no_checkpoint", "train=false", "test=true")
    with pytest.raises(InputError, match=r"train=false test=false: nothing to do"):
        fit(demo_dataset, cache, runs / "nothing", "train=false", "test=false")


# ----- last.ckpt, test=true on a test split without motion, RNG states -----------------------------------


def test_last_checkpoint_after_every_training_epoch_whatever_the_validation_interval(
    demo_dataset, cache, tmp_path
):
    run_dir = tmp_path / "logs" / "train" / "demo" / "runs" / "run"
    fit(demo_dataset, cache, run_dir, "trainer.max_epochs=3", "trainer.check_val_every_n_epoch=2")
    assert load(run_dir / "checkpoints" / "last.ckpt")["epoch"] == 2


def test_test_on_a_split_without_motion_stops_before_training(demo_dataset, cache, tmp_path):
    """GENEA's tst/ has WAV and TSV but no BVH: test=true says so before any training."""
    root = tmp_path / "genea_like"
    shutil.copytree(demo_dataset, root)
    shutil.rmtree(root / "tst" / "bvh")
    run_dir = tmp_path / "logs" / "train" / "demo" / "runs" / "run"
    with pytest.raises(InputError, match=r"tst: test=true .* no bvh/NAME\.bvh .* gesture\.generate"):
        fit(root, cache, run_dir, "test=true", "trainer.max_epochs=1")
    assert not (run_dir / "checkpoints").exists(), "nothing was trained"


@pytest.mark.real
def test_a_resume_with_dataloader_workers_equals_an_uninterrupted_run(demo_dataset, cache, tmp_path):
    """With persistent DataLoader workers (genea22 has two), the resumed run's loaders start their
    workers at its first epoch, the uninterrupted run's at epoch 0: the weights still end equal, bit
    for bit, with dropout on (without workers: tests/test_kill_resume.py)."""
    runs = tmp_path / "logs" / "train" / "demo" / "runs"
    common = ("model.encoder.dropout=0.3", "data.num_workers=2")
    fit(demo_dataset, cache, runs / "uninterrupted", *common, "trainer.max_epochs=3")
    fit(demo_dataset, cache, runs / "first", *common, "trainer.max_epochs=1")
    first_last = runs / "first" / "checkpoints" / "last.ckpt"
    fit(demo_dataset, cache, runs / "resumed", *common, "trainer.max_epochs=3", f"ckpt_path={first_last}")
    reference = load(runs / "uninterrupted" / "checkpoints" / "last.ckpt")
    final = load(runs / "resumed" / "checkpoints" / "last.ckpt")
    assert final["global_step"] == reference["global_step"]
    differing = [
        k
        for k in reference["state_dict"]
        if not torch.equal(final["state_dict"][k], reference["state_dict"][k])
    ]
    assert not differing, f"the resumed weights differ from the uninterrupted run's: {differing[:3]}"


def test_without_a_logger_training_runs_and_the_logger_only_callbacks_are_left_out(
    demo_dataset, cache, tmp_path, caplog
):
    """`logger=none` (quick checks): Lightning's LearningRateMonitor needs a logger, so it is left
    out with an info line instead of stopping the fit; so is the validation figure."""
    run_dir = tmp_path / "logs" / "train" / "demo" / "runs" / "no_logger"
    with caplog.at_level(logging.INFO, logger="gesture.train"):
        fit(demo_dataset, cache, run_dir, "logger=none", "trainer.max_epochs=1")
    assert load(run_dir / "checkpoints" / "last.ckpt")["epoch"] == 0
    assert "no logger: LearningRateMonitor left out" in caplog.text
    assert "no logger: FreeRunFigure left out" in caplog.text
    assert not (run_dir / "csv").exists()


def test_rng_states_survive_a_weights_only_checkpoint(tmp_path):
    import random

    saved = tmp_path / "states.pt"
    torch.save({"rng": rng_states()}, saved)
    expected = (random.random(), np.random.rand(), torch.rand(3))
    random.seed(0), np.random.seed(0), torch.manual_seed(0)
    set_rng_states(torch.load(saved, weights_only=True)["rng"])
    again = (random.random(), np.random.rand(), torch.rand(3))
    assert expected[:2] == again[:2] and torch.equal(expected[2], again[2])
