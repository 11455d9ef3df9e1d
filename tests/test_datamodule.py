"""GestureDataModule on the embedded demo dataset: batches, cache, normalisation, bad input."""

from __future__ import annotations

import mmap
import os
import pickle
import re
import shutil
from pathlib import Path
from types import SimpleNamespace

import hydra
import numpy as np
import pytest
import soundfile as sf
import torch

import gesture.data.features as features_module
import gesture.data.statistics as statistics_module
from experiments.configs import demo_data_config
from gesture.config import compose_config
from gesture.data.batching import SentenceDataset
from gesture.data.cache import CachedRecording
from gesture.data.datamodule import GestureDataModule
from gesture.data.digests import FileDigests
from gesture.data.transcripts import Word
from gesture.errors import InputError

SENTENCES = "data.training_samples=sentences"
"""The paper's training samples, for the tests of the sentence path (crops: tests/test_whole_recordings.py)."""


def make_datamodule(root: Path, cache: Path, *overrides: str):
    return hydra.utils.instantiate(demo_data_config(root, cache, *overrides))


@pytest.fixture(scope="module")
def ready(demo_dataset, tmp_path_factory):
    cache = tmp_path_factory.mktemp("cache")
    dm = make_datamodule(demo_dataset, cache, SENTENCES)
    dm.setup("fit")
    return dm, cache


def test_batches_from_demo_data(ready):
    dm, cache = ready
    batch = next(iter(dm.train_dataloader()))
    b, t, a = batch["audio"].shape
    assert a == 40 and batch["poses"].shape == (b, t, 672)
    assert batch["padding_mask"].shape == (b, t) and batch["padding_mask"].dtype == torch.bool
    assert (~batch["padding_mask"]).sum(1).tolist() == batch["lengths"].tolist()
    assert len(dm.datasets["train"]) >= 8 and len(dm.datasets["val"]) >= 2
    assert list(cache.glob("normalisation-*.npz")), "normalisation statistics are saved next to the cache"


def test_training_split_is_standardised(ready):
    dm, _ = ready
    dataset = dm.datasets["train"]
    poses = np.concatenate([dataset[i]["poses"].numpy() for i in range(len(dataset))])
    varying = dm.normalisation.pose_std > dm.hparams.std_floor
    assert np.abs(poses.mean(0)).max() < 1e-3
    assert np.allclose(poses.std(0)[varying], 1.0, atol=1e-3)


def test_second_setup_reads_only_the_cache(ready, monkeypatch):
    dm, cache = ready

    def forbidden(*args, **kwargs):
        raise AssertionError("a warm setup() must not compute features or read BVH/TSV files")

    for name in ("extract_audio_features", "read_bvh", "to_pose_features", "read_transcript"):
        monkeypatch.setattr(features_module, name, forbidden)
    monkeypatch.setattr(statistics_module, "read_bvh", forbidden)
    again = make_datamodule(dm.root, cache, SENTENCES)
    again.setup("fit")
    assert len(again.datasets["train"]) == len(dm.datasets["train"])
    np.testing.assert_array_equal(again.normalisation.pose_mean, dm.normalisation.pose_mean)


@pytest.mark.parametrize("setting", ["data.audio.n_fft=1024", "data.audio.fmax_hz=null"])
def test_changing_a_feature_setting_invalidates_the_cache(ready, monkeypatch, setting):
    dm, cache = ready
    calls = []
    original = features_module.extract_audio_features

    def counting(*args, **kwargs):
        calls.append(args[0])
        return original(*args, **kwargs)

    monkeypatch.setattr(features_module, "extract_audio_features", counting)
    make_datamodule(dm.root, cache, setting, "data.cache_workers=1").setup("fit")
    assert len(calls) == sum(1 for _ in dm.root.glob("*/wav/*.wav"))


def copy_dataset(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst)
    return dst


def test_empty_split_is_a_clear_error(demo_dataset, tmp_path):
    root = copy_dataset(demo_dataset, tmp_path / "data")
    for part in (root / "val").iterdir():
        shutil.rmtree(part)
    with pytest.raises(ValueError, match="val"):
        make_datamodule(root, tmp_path / "cache").setup("fit")


def test_missing_root_names_the_folder_and_the_fix(tmp_path):
    cfg = compose_config(
        "train", ["+experiment=genea22", f"data.root={tmp_path / 'nowhere'}", "paths.output_dir=unused"]
    )
    dm = hydra.utils.instantiate(cfg.data)
    with pytest.raises(InputError, match="nowhere.*data.root="):
        dm.check_root()


def _first(root: Path, split: str, part: str, suffix: str) -> Path:
    return sorted((root / split / part).glob(f"*{suffix}"))[0]


def test_nan_in_bvh_names_the_file(demo_dataset, tmp_path):
    root = copy_dataset(demo_dataset, tmp_path / "data")
    bvh = _first(root, "trn", "bvh", ".bvh")
    lines = bvh.read_text().splitlines()
    lines[-1] = " ".join(["nan"] + lines[-1].split()[1:])
    bvh.write_text("\n".join(lines) + "\n")
    with pytest.raises(ValueError, match=bvh.name):
        make_datamodule(root, tmp_path / "cache").setup("fit")


def test_audio_much_shorter_than_motion_is_an_error(demo_dataset, tmp_path):
    root = copy_dataset(demo_dataset, tmp_path / "data")
    wav = _first(root, "trn", "wav", ".wav")
    samples, rate = sf.read(wav)
    keep_s = len(samples) / rate - 2.0
    sf.write(wav, samples[: int(keep_s * rate)], rate)
    tsv = _first(root, "trn", "tsv", ".tsv")
    rows = [row for row in tsv.read_text().splitlines() if float(row.split("\t")[1]) < keep_s - 0.5]
    tsv.write_text("\n".join(rows) + "\n")
    with pytest.raises(ValueError, match=f"{wav.name}.*shorter than the motion"):
        make_datamodule(root, tmp_path / "cache").setup("fit")


def test_bvh_at_another_frame_rate_is_refused(demo_dataset, tmp_path):
    root = copy_dataset(demo_dataset, tmp_path / "data")
    bvh = _first(root, "trn", "bvh", ".bvh")
    bvh.write_text(re.sub(r"Frame Time:.*", "Frame Time: 0.00833333", bvh.read_text()))
    with pytest.raises(ValueError, match="fps"):
        make_datamodule(root, tmp_path / "cache").setup("fit")


def test_more_processes_than_sentences_to_evaluate_is_a_clear_error(ready):
    dm, _ = ready
    processes = len(dm.datasets["val"]) + 1
    dm.trainer = SimpleNamespace(world_size=processes, global_rank=0)
    try:
        with pytest.raises(InputError, match=f"val: .* fewer than the {processes} processes"):
            dm.val_dataloader()
    finally:
        dm.trainer = None


def test_a_sentence_at_the_recordings_start_begins_from_the_mean_pose(ready):
    """Frame 0 has no previous frame: the decoder starts there from the training mean pose (zero in
    standardised units), as `GestureModule.generate` does, never from the target frame itself."""
    dm, _ = ready
    frames = 60
    rng = np.random.default_rng(0)
    entry = CachedRecording(
        name="rec",
        key="k",
        audio=rng.normal(size=(frames, dm.audio_dim)).astype(np.float32),
        poses=rng.normal(size=(frames, dm.pose_dim)).astype(np.float32),
        words=(Word(0.0, 0.8, "first"), Word(1.5, 1.9, "later")),
    )
    samples = dm.sentences([entry])
    assert [(s.start, s.end) for s in samples] == [(0, 24), (45, 57)]
    items = SentenceDataset(samples, dm.normalisation)
    assert torch.equal(items[0]["start_pose"], torch.zeros(dm.pose_dim))
    later = (entry.poses[44] - dm.normalisation.pose_mean) / dm.normalisation.pose_std
    assert torch.allclose(items[1]["start_pose"], torch.from_numpy(later))


def test_shuffled_audio_statistics_are_cached_per_seed(demo_dataset, tmp_path):
    def statistics(cache: Path, seed: int) -> np.ndarray:
        config = demo_data_config(demo_dataset, cache, SENTENCES, "data.shuffle_train_audio=true")
        dm = hydra.utils.instantiate(config, seed=seed)
        dm.setup("fit")
        return dm.normalisation.pose_std

    shared = tmp_path / "shared"
    first = statistics(shared, seed=0)
    second = statistics(shared, seed=1)
    assert not np.array_equal(first, second), "another seed pairs other audio with the poses"
    np.testing.assert_array_equal(second, statistics(tmp_path / "fresh", seed=1))


def count_feature_calls(monkeypatch) -> list[Path]:
    calls: list[Path] = []
    original = features_module.extract_audio_features

    def counting(path, **kwargs):
        calls.append(Path(path))
        return original(path, **kwargs)

    monkeypatch.setattr(features_module, "extract_audio_features", counting)
    return calls


def test_changed_contents_with_the_same_size_and_mtime_are_noticed(demo_dataset, tmp_path, monkeypatch):
    """`cp -p`, `rsync -t` and `tar x` keep the mtime; same-size WAVs are common (all demo WAVs are)."""
    monkeypatch.setattr("gesture.data.digests.RACY_S", 0.0)
    root, cache = copy_dataset(demo_dataset, tmp_path / "data"), tmp_path / "cache"
    make_datamodule(root, cache).setup("fit")
    wav, other = _first(root, "trn", "wav", ".wav"), _first(root, "val", "wav", ".wav")
    before = wav.stat()
    assert other.stat().st_size == before.st_size
    wav.write_bytes(other.read_bytes())
    os.utime(wav, ns=(before.st_atime_ns, before.st_mtime_ns))
    assert (wav.stat().st_size, wav.stat().st_mtime_ns) == (before.st_size, before.st_mtime_ns)
    calls = count_feature_calls(monkeypatch)
    again = make_datamodule(root, cache)
    again.setup("fit")
    assert calls == [wav]


def test_a_freshly_written_file_is_hashed_again_at_the_next_start(tmp_path):
    """A file changed within RACY_S of being hashed may change again without a new timestamp on a
    file system with coarse timestamps: its digest is not remembered."""
    fresh = tmp_path / "fresh.wav"
    fresh.write_bytes(b"fresh")
    digests = FileDigests(tmp_path)
    digests.digest(fresh)
    digests.save()
    assert str(fresh.resolve()) not in FileDigests(tmp_path)._known


def test_a_stricter_max_audio_shortfall_checks_cached_recordings_again(demo_dataset, tmp_path):
    root, cache = copy_dataset(demo_dataset, tmp_path / "data"), tmp_path / "cache"
    wav = _first(root, "trn", "wav", ".wav")
    samples, rate = sf.read(wav)
    sf.write(wav, samples[: len(samples) - 2 * rate], rate)
    make_datamodule(root, cache, "data.max_audio_shortfall_s=3.0").setup("fit")
    with pytest.raises(InputError, match=f"{wav.name}.*shorter than the motion"):
        make_datamodule(root, cache).setup("fit")


@pytest.mark.parametrize("experiment", ["genea22", "demo"])
def test_the_longest_sentence_fits_the_encoder_window(experiment):
    """Samples span at most max_duration_s * fps frames (`sentence_frame_spans`): one window."""
    cfg = compose_config("train", [f"+experiment={experiment}", "paths.output_dir=unused"])
    assert cfg.data.segmentation.max_duration_s * cfg.data.fps <= cfg.model.encoder_window


def test_statistics_are_those_of_the_concatenated_training_frames(ready):
    """The streaming pass gives numpy's mean and std of every training sentence frame, in float64."""
    dm, _ = ready
    samples = dm.datasets["train"].samples
    for name, column in (("audio", "audio"), ("pose", "poses")):
        joined = np.concatenate([getattr(s, column) for s in samples]).astype(np.float64)
        std = np.maximum(joined.std(0), dm.hparams.std_floor)
        np.testing.assert_allclose(
            getattr(dm.normalisation, f"{name}_mean"), joined.mean(0), rtol=1e-6, atol=1e-6
        )
        np.testing.assert_allclose(getattr(dm.normalisation, f"{name}_std"), std, rtol=1e-6)


def mapped_view(array: np.ndarray) -> bool:
    """Whether `array` views a memory-mapped file."""
    base = array
    while isinstance(base, np.ndarray):
        base = base.base
    if isinstance(base, memoryview):
        base = base.obj
    return isinstance(base, mmap.mmap)


def test_memory_mapped_entries_give_the_same_batches_as_arrays_in_memory(ready):
    """A warm setup maps the cache: sentences are views into the mapped files, and the batches are
    those of the same entries read into memory."""
    dm, cache = ready
    mapped = make_datamodule(dm.root, cache, SENTENCES)
    mapped.setup("fit")
    samples = mapped.datasets["train"].samples
    assert all(mapped_view(s.audio) and mapped_view(s.poses) for s in samples)
    read = [
        CachedRecording(e.name, e.key, np.array(e.audio), np.array(e.poses), e.words)
        for e in mapped.cached_splits({"train": mapped.split_recordings("train", build=False)}, build=False)[
            "train"
        ]
    ]
    expected = list(mapped.train_dataloader())
    mapped.datasets["train"] = SentenceDataset(mapped.sentences(read), mapped.normalisation)
    for got, want in zip(mapped.train_dataloader(), expected, strict=True):
        assert got["names"] == want["names"]
        for name in ("audio", "poses", "start_pose", "padding_mask"):
            assert torch.equal(got[name], want[name]), name


def test_a_train_dataset_pickles_by_reference_to_the_mapped_cache(ready):
    """What a 'spawn' or 'forkserver' DataLoader worker receives: a few bytes per sentence, not the
    frames, and the same items once unpickled (the worker maps the entries again)."""
    dm, _ = ready
    dataset = dm.datasets["train"]
    pickled = pickle.dumps(dataset)
    frames = sum(s.audio.nbytes + s.poses.nbytes for s in dataset.samples)
    assert len(pickled) < frames / 20, (len(pickled), frames)
    again = pickle.loads(pickled)
    assert all(mapped_view(s.audio) and mapped_view(s.poses) for s in again.samples)
    for index in range(len(dataset)):
        got, want = again[index], dataset[index]
        assert got["name"] == want["name"]
        for name in ("audio", "poses", "start_pose"):
            assert torch.equal(got[name], want[name]), name


def test_settings_given_as_paths_and_omegaconf_containers_save_as_plain_containers(demo_dataset, tmp_path):
    """Lightning writes the DataModule's hparams into every checkpoint, which loads weights-only:
    a `Path` root or a DictConfig section (a data config without `_convert_: all`) must not end
    there as such."""
    cfg = demo_data_config(demo_dataset, tmp_path / "cache")
    settings = {k: v for k, v in cfg.items() if k not in ("_target_", "_convert_", "builder")}
    dm = GestureDataModule(**{**settings, "root": Path(demo_dataset), "cache_dir": tmp_path / "cache"})
    assert isinstance(dm.hparams.root, str) and type(dm.hparams.audio) is dict
    torch.save({"datamodule_hyper_parameters": dict(dm.hparams)}, tmp_path / "hparams.pt")
    loaded = torch.load(tmp_path / "hparams.pt", weights_only=True)["datamodule_hyper_parameters"]
    assert loaded["splits"] == dict(cfg.splits) and loaded["root"] == str(demo_dataset)
