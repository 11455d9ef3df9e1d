"""Validation scores what `gesture.generate` writes: the whole-recording metric, the pre-roll,
training on crops, silent recordings and the curriculum's relative schedule."""

from __future__ import annotations

import csv
import logging
import shutil
from pathlib import Path

import hydra
import numpy as np
import pytest
import torch
from hydra.errors import InstantiationException
from omegaconf import OmegaConf

from gesture.audio import read_audio
from gesture.audio.features import feature_frame_count
from gesture.checkpoint import read_checkpoint
from gesture.config import compose_config
from gesture.data.crops import CropBatchSampler, crop_count, crop_starts
from gesture.decoding import build_decoding
from gesture.decoding.float_step import FrameStepper
from gesture.decoding.frame_loop import decode
from gesture.errors import InputError
from gesture.generate import generate
from gesture.model.seq2seq import HybridSeq2Seq
from gesture.motion import joint_positions, read_bvh, to_pose_features
from gesture.train import train
from gesture.training.curriculum import CurriculumCallback, relative_self_fed_frames
from tests.demo_training import TINY_NET


def fit(demo_dataset: Path, demo_cache: Path, folder: Path, *overrides: str) -> Path:
    """A 2-epoch in-process demo fit of a tiny net (CSV logs); its run folder."""
    cfg = compose_config(
        "train",
        ["+experiment=demo", f"data.root={demo_dataset}", "data.builder=null", f"data.cache_dir={demo_cache}",
         f"paths.output_dir={folder}", f"paths.log_dir={folder}", "data.num_workers=0", "data.batch_size=4",
         "data.val_free_run_sentences=2", "data.val_recordings=1", "logger=csv", "trainer.max_epochs=2", "trainer.accelerator=cpu",
         "callbacks.progress_bar.refresh_rate=0", *TINY_NET, *overrides],
    )  # fmt: skip
    torch.set_num_threads(1)
    train(cfg)
    return folder


def last_logged(folder: Path, name: str) -> float:
    """The last value of `name` in the run's CSV log."""
    (metrics,) = folder.glob("csv/*/metrics.csv")
    with metrics.open() as file:
        values = [float(row[name]) for row in csv.DictReader(file) if row.get(name)]
    return values[-1]


def training_spread(train: Path, joints: list[str], floor: float) -> np.ndarray:
    """The per-column std (floored) of the pose features of every training BVH over the frames its
    WAV has features for."""
    features = []
    for bvh in sorted((train / "bvh").glob("*.bvh")):
        samples, rate = read_audio(train / "wav" / f"{bvh.stem}.wav")
        features.append(
            to_pose_features(read_bvh(bvh), joints)[: feature_frame_count(len(samples), rate, 30)]
        )
    return np.maximum(np.concatenate(features).std(0), floor)


def independent_scores(dataset: Path, generated_dir: Path, checkpoint: Path) -> tuple[float, float]:
    """`(L1 in units of the training recordings' spread, mean joint distance)` over every frame of
    every generated BVH against the natural val BVH of the same name, from the files alone."""
    joints = read_checkpoint(checkpoint)["gesture"]["pose_joints"]
    std = training_spread(dataset / "trn", joints, floor=0.01)
    natural_dir = dataset / "val" / "bvh"
    errors, distances = [], []
    for generated_path in sorted(generated_dir.glob("*.bvh")):
        generated, natural = read_bvh(generated_path), read_bvh(natural_dir / generated_path.name)
        frames = min(generated.num_frames, natural.num_frames)
        generated.values, natural.values = generated.values[:frames], natural.values[:frames]
        errors.append(np.abs(to_pose_features(generated, joints) - to_pose_features(natural, joints)) / std)
        distances.append(
            np.linalg.norm(
                joint_positions(generated, joints=joints) - joint_positions(natural, joints=joints), axis=-1
            )
        )
    return float(np.concatenate(errors).mean()), float(np.concatenate(distances).mean())


@pytest.mark.parametrize("samples", ["crops", "sentences"])
def test_the_logged_whole_recording_metric_is_the_score_of_what_generate_writes(
    demo_dataset, demo_cache, tmp_path, samples
):
    run = fit(
        demo_dataset, demo_cache, tmp_path / "run", "data.val_recordings=null", "model.preroll_frames=4",
        f"data.training_samples={samples}",
    )  # fmt: skip
    checkpoint = next(run.glob("**/checkpoints/last.ckpt"))
    output = tmp_path / "generated"
    cfg = compose_config(
        "generate",
        [f"checkpoint={checkpoint}", f"input={demo_dataset / 'val' / 'wav'}", f"output={output}",
         "progress=false", "threads=1", f"paths.output_dir={tmp_path}"],
    )  # fmt: skip
    written = generate(cfg)
    assert len(written) == len(list((demo_dataset / "val" / "bvh").glob("*.bvh"))) == 2
    l1, joint_cm = independent_scores(demo_dataset, output, checkpoint)
    assert last_logged(run, "val/recording_l1") == pytest.approx(l1, abs=1e-4)
    assert last_logged(run, "val/recording_joint_cm") == pytest.approx(joint_cm, abs=1e-3)
    assert last_logged(run, "val/free_run_l1") > 0  # the sentence-wise score is logged beside it


def demo_data(root: Path, cache: Path, *overrides: str):
    """The demo experiment's DataModule on the dataset at `root` (nothing built), not set up."""
    cfg = compose_config(
        "train",
        ["+experiment=demo", f"data.root={root}", "data.builder=null", f"data.cache_dir={cache}",
         "paths.output_dir=unused", *overrides],
    )  # fmt: skip
    return hydra.utils.instantiate(cfg.data)


def test_val_recordings_picks_that_many_spread_over_the_split(demo_dataset, demo_cache):
    datamodule = demo_data(demo_dataset, demo_cache, "data.val_recordings=1")
    datamodule.setup("fit")
    (only,) = datamodule.evaluation_recordings("val")
    assert only.start == 0 and only.length == len(datamodule.recordings["val"][0].audio)
    assert len(datamodule.evaluation_recordings("test")) == len(datamodule.recordings["test"]) == 2


def test_the_default_metric_that_picks_checkpoints_is_the_whole_recording_one():
    cfg = compose_config("train", ["+experiment=genea22", "paths.output_dir=unused"])
    assert cfg.optimized_metric == "val/recording_l1"
    assert cfg.callbacks.model_checkpoint.monitor == "val/recording_l1"


def small_net(preroll_frames: int) -> HybridSeq2Seq:
    cfg = compose_config("train", ["+experiment=demo", "paths.output_dir=unused", *TINY_NET])
    torch.manual_seed(0)
    net = hydra.utils.instantiate(cfg.model, preroll_frames=preroll_frames).net.eval()
    return net


def test_the_pre_roll_steps_on_the_first_encoding_and_drops_those_poses():
    net, plain = small_net(6), small_net(0)
    plain.load_state_dict(net.state_dict())
    audio = torch.randn(2, 50, net.encoder.audio_dim)
    start = torch.zeros(2, net.decoder.pose_dim)
    encoding = net.encode(audio)
    prerolled = torch.cat([encoding[:, :1].expand(-1, 6, -1), encoding], dim=1)
    expected = decode(FrameStepper(plain.decoder), prerolled, start)[:, 6:]
    generated = net.generate(audio, start, build_decoding(net))
    assert generated.shape == (2, 50, net.decoder.pose_dim)
    torch.testing.assert_close(generated, expected, atol=0, rtol=0)
    assert not torch.allclose(generated, plain.generate(audio, start, build_decoding(plain)))


@pytest.mark.parametrize("frames", [1, 299, 300, 301, 600, 1800, 1801, 5000])
def test_crops_cover_a_recording_end_to_end_with_whole_crops(frames):
    rng = np.random.default_rng(0)
    for _ in range(20):
        starts = crop_starts(frames, 300, rng)
        assert len(starts) == crop_count(frames, 300)
        assert starts[0] == 0 and starts == sorted(starts)
        ends = [min(s + 300, frames) for s in starts]
        assert ends[-1] == frames
        assert all(start <= end for start, end in zip(starts[1:], ends[:-1], strict=False))  # no gap
        assert all(e - s == min(300, frames) for s, e in zip(starts, ends, strict=True))


def test_crops_move_between_epochs_and_repeat_for_the_same_epoch():
    sampler = CropBatchSampler([1800, 2500, 250], 300, batch_size=4, bucket_factor=2, seed=3)
    sampler.set_epoch(0)
    first = sampler.epoch_crops()
    sampler.set_epoch(1)
    second = sampler.epoch_crops()
    sampler.set_epoch(0)
    assert sampler.epoch_crops() == first != second
    assert len(first) == crop_count(1800, 300) + crop_count(2500, 300) + 1


def test_crop_batches_shard_over_processes_without_overlap():
    lengths = [1800, 2500, 900, 250, 4000]
    shards = [CropBatchSampler(lengths, 300, 3, 2, seed=1, num_replicas=2, rank=r) for r in (0, 1)]
    for shard in shards:
        shard.set_epoch(5)
    batches = [list(shard) for shard in shards]
    assert len(batches[0]) == len(batches[1]) == len(shards[0])
    seen = [crop for rank in batches for batch in rank for crop in batch]
    assert len(seen) == len(set(seen))


def test_crop_training_fits_and_validates(demo_dataset, demo_cache, tmp_path):
    run = fit(
        demo_dataset, demo_cache, tmp_path / "run", "data.training_samples=crops", "data.crop_frames=200",
        "model.encoder_window=200", "model.encoder_overlap=50", "data.val_recordings=1",
    )  # fmt: skip
    assert np.isfinite(last_logged(run, "train/loss_epoch"))
    assert np.isfinite(last_logged(run, "val/recording_l1"))


@pytest.mark.parametrize(
    ("override", "problem"),
    [("data.crop_frames=null", "data.crop_frames"),
     ("data.training_samples=words", "data.training_samples must be one of"),
     ("data.val_recordings=0", "data.val_recordings must be null"),
     ("data.val_recordings=-2", "data.val_recordings must be null")],
)  # fmt: skip
def test_data_settings_that_cannot_train_are_refused(demo_dataset, override, problem):
    base = [
        "+experiment=demo",
        f"data.root={demo_dataset}",
        "paths.output_dir=unused",
        "data.training_samples=crops",
    ]
    with pytest.raises(InstantiationException) as raised:
        hydra.utils.instantiate(compose_config("train", [*base, override]).data)
    assert isinstance(raised.value.__cause__, InputError) and problem in str(raised.value.__cause__)


def test_a_silent_recording_is_left_out_with_a_warning_and_the_run_goes_on(demo_dataset, tmp_path, caplog):
    root = tmp_path / "demo"
    shutil.copytree(demo_dataset, root)
    silent = sorted((root / "val" / "tsv").glob("*.tsv"))[0]
    silent.write_text("")
    datamodule = demo_data(root, tmp_path / "cache", "data.cache_workers=1")
    with caplog.at_level(logging.WARNING):
        datamodule.setup("fit")
    warnings = [
        r.getMessage()
        for r in caplog.records
        if r.levelno == logging.WARNING and silent.stem in r.getMessage()
    ]
    assert len(warnings) == 1 and "no words" in warnings[0]
    assert {s.recording for s in datamodule.datasets["val"].samples} == {
        p.stem for p in (root / "val" / "tsv").glob("*.tsv")
    } - {silent.stem}
    for other in (root / "val" / "tsv").glob("*.tsv"):
        other.write_text("")
    with pytest.raises(InputError, match="no usable sentences"):
        demo_data(root, tmp_path / "cache2", "data.cache_workers=1").setup("fit")


def test_crops_train_on_recordings_whose_transcripts_are_silent(demo_dataset, tmp_path):
    root = tmp_path / "demo"
    shutil.copytree(demo_dataset, root)
    for transcript in (root / "trn" / "tsv").glob("*.tsv"):
        transcript.write_text("")
    datamodule = demo_data(root, tmp_path / "cache", "data.cache_workers=1")
    datamodule.setup("fit")
    assert len(datamodule.datasets["train"]) == sum(
        crop_count(r.length, datamodule.hparams.crop_frames) for r in datamodule.recordings["train"]
    )
    with pytest.raises(InputError, match="trn: no usable sentences"):
        demo_data(root, tmp_path / "c2", "data.cache_workers=1", "data.training_samples=sentences").setup(
            "fit"
        )


def test_the_relative_curriculum_reaches_its_cap_at_that_fraction_of_the_epochs():
    epochs = (0, 24, 25, 249, 250, 500)
    assert [relative_self_fed_frames(e, 501, 0.5, 10) for e in epochs] == [0, 0, 1, 9, 10, 10]
    assert [relative_self_fed_frames(e, 25, 1.0, 20) for e in (0, 23, 24)] == [0, 19, 20]  # the last epoch
    assert relative_self_fed_frames(0, 1, 0.5, 20) == 20
    callback = CurriculumCallback(teacher_frames=10, rate=0.01, max_self_fed=10)
    assert callback.self_fed_frames(499, 500) == 4  # the paper's schedule never reaches its cap
    with pytest.raises(InputError, match="reach_cap_at"):
        CurriculumCallback(teacher_frames=10, rate=0.01, max_self_fed=10, reach_cap_at=1.5)
    with pytest.raises(InputError, match="trainer.max_epochs"):
        CurriculumCallback(10, 0.01, 10, reach_cap_at=0.5).self_fed_frames(3, -1)


def test_a_run_config_older_than_crops_and_the_pre_roll_reads_as_what_it_did():
    from gesture.checkpoint import NET_TARGET, updated_run_config
    from gesture.data.old_settings import OLD_DATA_SETTINGS

    old = {"model": {"encoder_window": 900}, "data": {"fps": 30}, "seed": 1}
    assert updated_run_config(old) == {
        "model": {"preroll_frames": 0, "net": NET_TARGET, "encoder_window": 900},
        "data": {
            "training_samples": "sentences",
            "layout": {"_target_": "gesture.data.layouts.genea2022.Genea2022Layout"},
            "word_tier": None,
            "motion_fps_override": None,
            "pauses": OLD_DATA_SETTINGS["pauses"],
            "motion_rates": OLD_DATA_SETTINGS["motion_rates"],
            "fps": 30,
        },
        "seed": 1,
    }
    layout = {"_target_": "gesture.data.layouts.folder.FolderLayout"}
    data = {"training_samples": "crops", "layout": layout, "word_tier": "words", "motion_fps_override": 120}
    data["pauses"] = {**OLD_DATA_SETTINGS["pauses"], "threshold": 0.5}
    data["motion_rates"] = {**OLD_DATA_SETTINGS["motion_rates"], "tolerance": 0.05}
    new = {"model": {"net": NET_TARGET, "preroll_frames": 30}, "data": data}
    assert updated_run_config(new) == new


def test_a_data_config_from_before_layouts_rates_and_pauses_reads_as_the_current_one():
    """The data section of today's demo config without the settings that layouts, any frame rate
    and sentences from pauses added reads back (`updated_run_config`) with no changed setting: a
    resume of a checkpoint from before them warns of nothing."""
    from gesture.checkpoint import changed_settings, updated_run_config

    data = OmegaConf.to_container(compose_config("train", ["+experiment=demo"]).data, resolve=True)
    old = {k: v for k, v in data.items() if k not in ("layout", "word_tier", "motion_fps_override", "pauses")}
    assert changed_settings(updated_run_config({"data": old})["data"], data, "data") == []
