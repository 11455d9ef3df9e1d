"""The batches of real `fit` runs: a new order every epoch, reproducible for a seed, the same order
after a resume, disjoint across DDP processes, and every val/test sentence evaluated exactly once."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from tests.demo_training import TINY_NET, run
from tests.recorded_fit import EPOCHS, SMALL_BATCHES, fit, read_records, recorder_overrides
from tests.test_datamodule import make_datamodule

pytestmark = [pytest.mark.slow, pytest.mark.real]


def sentence_names(demo_dataset: Path, cache: Path, split: str) -> list[str]:
    dm = make_datamodule(demo_dataset, cache)
    dm.setup("fit")
    dataset = dm.datasets[split]
    return [dataset[i]["name"] for i in range(len(dataset))]


@pytest.fixture(scope="module")
def cache(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("cache")


@pytest.fixture(scope="module")
def three_epochs(demo_dataset, cache, tmp_path_factory) -> dict[int, list[list[str]]]:
    return fit(demo_dataset, tmp_path_factory.mktemp("fit"), cache)


def test_every_epoch_of_a_fit_has_its_own_order_of_crops_covering_every_recording(
    three_epochs, demo_dataset, cache
):
    assert sorted(three_epochs) == list(range(EPOCHS))
    dm = make_datamodule(demo_dataset, cache)
    dm.setup("fit")
    lengths = {r.recording: r.length for r in dm.recordings["train"]}
    for batches in three_epochs.values():
        covered = {name: set() for name in lengths}
        for name in (name for batch in batches for name in batch):
            recording, _, span = name.rpartition(":")
            start, end = map(int, span.split("-"))
            covered[recording] |= set(range(start, end))
        assert all(covered[name] == set(range(length)) for name, length in lengths.items())
    orders = [three_epochs[epoch] for epoch in range(EPOCHS)]
    assert orders[0] != orders[1] and orders[1] != orders[2] and orders[0] != orders[2]
    assert three_epochs[0][0] != three_epochs[1][0] or three_epochs[1][0] != three_epochs[2][0]


def test_the_order_is_reproducible_for_a_seed(three_epochs, demo_dataset, cache, tmp_path):
    assert fit(demo_dataset, tmp_path / "same", cache) == three_epochs
    assert fit(demo_dataset, tmp_path / "other", cache, "seed=99") != three_epochs


@pytest.mark.parametrize("workers", [0, 2])
def test_a_resumed_fit_continues_with_its_epochs_order(three_epochs, demo_dataset, cache, tmp_path, workers):
    """Stopped after epoch 1 (its last.ckpt), then resumed: epoch 2 runs in the uninterrupted run's
    order, also with DataLoader workers (which fetch batches ahead as soon as the loader is iterated)."""
    loader = [f"data.num_workers={workers}"]
    first = fit(demo_dataset, tmp_path / "first", cache, *loader, "trainer.max_epochs=2")
    assert first == {epoch: three_epochs[epoch] for epoch in (0, 1)}
    resumed = fit(
        demo_dataset, tmp_path / "resumed", cache, *loader,
        f"ckpt_path={tmp_path / 'first' / 'checkpoints' / 'last.ckpt'}",
    )  # fmt: skip
    assert resumed == {2: three_epochs[2]}


def test_two_ddp_processes_train_on_disjoint_batches_and_evaluate_every_sentence_once(
    demo_dataset, cache, tmp_path
):
    command = [
        sys.executable, "-m", "gesture.train", "+experiment=demo", f"data.root={demo_dataset}", "data.builder=null",
        f"data.cache_dir={cache}", f"paths.log_dir={tmp_path}", "logger=csv", "trainer=ddp",
        "trainer.accelerator=cpu", "trainer.devices=2", "trainer.max_epochs=2", "test=true", *TINY_NET,
        *SMALL_BATCHES, *recorder_overrides(tmp_path / "batches"),
    ]  # fmt: skip
    done = run(command)
    assert done.returncode == 0, done.stderr[-3000:]
    train_batches = read_records(tmp_path / "batches", "train")
    assert sorted(train_batches) == [0, 1]
    for epoch in range(2):
        ranks = [[n for batch in train_batches[rank][epoch] for n in batch] for rank in (0, 1)]
        assert len(train_batches[0][epoch]) == len(train_batches[1][epoch])
        assert not set(ranks[0]) & set(ranks[1]), f"epoch {epoch}: a sentence is trained on by both processes"
        assert len(set(ranks[0] + ranks[1])) == len(ranks[0]) + len(ranks[1])
    assert train_batches[0][0] != train_batches[0][1]
    for stage, split in (("val", "val"), ("test", "test")):
        expected = sorted(sentence_names(demo_dataset, cache, split))
        evaluated = read_records(tmp_path / "batches", stage)
        epochs = {epoch for rank in evaluated.values() for epoch in rank}
        assert epochs, stage
        for epoch in epochs:
            seen = sorted(n for rank in evaluated.values() for batch in rank.get(epoch, []) for n in batch)
            assert seen == expected, f"{stage} epoch {epoch}: every sentence exactly once"
