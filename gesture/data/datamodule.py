"""`GestureDataModule`: a dataset's recordings (its layout: `gesture.data.layouts`) -> cached
features -> sentence batches.

`prepare_data` writes files only: the dataset (when a builder is configured), the feature cache and
the training statistics (`gesture.data.statistics`). `setup` reads them back, segments the
transcripts into sentences and standardises with the training statistics, the one copy of them
that the run holds (a resumed or tested run takes the checkpoint's: `restore`). The training
samples are the sentences (the paper) or crops of whole recordings (`training_samples="crops"`,
`gesture.data.crops`); the whole val and test recordings with motion are kept for the
whole-recording metrics (`evaluation_recordings`).
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from pathlib import Path

import lightning as L
import numpy as np
from torch.utils.data import DataLoader

from gesture.audio.features import audio_width
from gesture.config import plain
from gesture.data.audio_sentences import detector_settings, from_pauses
from gesture.data.batching import (
    Normalisation,
    SentenceDataset,
    SentenceSample,
    collate_sentences,
)
from gesture.data.cache import CachedRecording, available_cores, cached_recordings
from gesture.data.crops import CropDataset
from gesture.data.features import RecordingFeatures
from gesture.data.layouts import resolve_layout
from gesture.data.layouts.recordings import Layout, Recording
from gesture.data.loaders import batch_sampler, loader_generator
from gesture.data.ranks import build_then_wait, several_processes
from gesture.data.samples import (
    check_training_samples,
    check_val_recordings,
    sentence_samples,
    shuffled_audio,
    whole_recordings,
)
from gesture.data.statistics import (
    load_statistics,
    save_statistics,
    statistics_file,
    warn_of_changed_statistics,
)
from gesture.errors import DataNotFoundError, InputError
from gesture.motion import Skeleton, read_bvh
from gesture.motion.joint_selection import check_pose_joints, pose_joint_names
from gesture.motion.representation import pose_width

log = logging.getLogger(__name__)

HPARAMS_LEFT_OUT = ("self", "__class__", "builder", "layout")
"""`__init__`'s locals that are not settings (code: the run config keeps the layout's settings)."""


class GestureDataModule(L.LightningDataModule):
    """Training samples `(audio (T, 2*n_mfcc), poses (T, 12*joints), padding mask)` of a dataset,
    standardised; the settings are kept as `hparams` (plain containers: conf/data's
    `_convert_: all`). InputError for `training_samples`, `crop_frames` or `val_recordings` that do
    not fit together, and for a `layout` given as a plain name (`data.layout=NAME`).

    Args:
        root: the dataset's folder.
        cache_dir: where cached features and normalisation statistics go.
        splits: {"train": ..., "val": ..., "test": ...}: what each split is, in the layout's terms
            (GENEA: its folder's name); test may be absent.
        fps: motion and feature frame rate.
        audio: `gesture.audio.extract_audio_features` settings (sample_rate, n_mfcc, n_fft, ...).
        segmentation: `segment_sentences` settings (max_gap_s, max_duration_s, long_sentences).
        pose_joints: the joints of the pose features: None for GENEA_56, a list, a joint-set name
            or `all` (`gesture.motion.joint_selection`; `all` reads the first training BVH).
        std_floor: lower bound of the per-column std used to standardise.
        max_audio_shortfall_s: how much shorter than the motion the audio may be, seconds.
        min_sentence_frames: shorter sentences are left out.
        batch_size, bucket_factor: see `BucketBatchSampler`.
        num_workers, pin_memory: DataLoader settings.
        val_free_run_sentences: how many fixed val sentences the model generates free-running.
        builder: called as `builder(root)` to create the dataset when root is missing (the demo).
        missing_hint: the message when root is missing and there is no builder.
        shuffle_train_audio: a control experiment (`gesture.data.samples.shuffled_audio`).
        seed: the batch order's (and the control's) seed.
        cache_workers: processes that compute missing cache entries at once; None: one per core.
        val_recordings: how many val recordings (spread over the split) the whole-recording
            metric decodes at each validation; None: all of them.
        training_samples: "sentences" (the paper: one transcript sentence each) or "crops" (crops
            of `crop_frames` frames of whole recordings, cut anew every epoch; `gesture.data.crops`).
        crop_frames: the length of a crop (the encoder window's, by default in conf).
        layout: turns `root` into each split's recordings (conf/data/layout/; None: GENEA 2022).
        word_tier: the word tier of TextGrid transcripts (None: `words`, else the first interval tier).
        motion_fps_override: the true frame rate of BVH files whose Frame Time does not fit their
            audio's length (`gesture.data.motion_timing`); None: such a file is an error.
        motion_rates: when the length error suggests `motion_fps_override` (`length_mismatch`).
        pauses: what cuts the sentences of recordings without a transcript (`gesture.audio.pauses`).
    """

    def __init__(
        self,
        root: str | Path,
        cache_dir: str | Path,
        splits: dict,
        fps: int,
        audio: dict,
        segmentation: dict,
        pose_joints: list[str] | str | None,
        std_floor: float,
        max_audio_shortfall_s: float,
        min_sentence_frames: int,
        batch_size: int,
        bucket_factor: int,
        num_workers: int,
        pin_memory: bool,
        val_free_run_sentences: int,
        builder: Callable[[Path], Path] | None = None,
        missing_hint: str | None = None,
        shuffle_train_audio: bool = False,
        seed: int = 0,
        cache_workers: int | None = None,
        val_recordings: int | None = None,
        training_samples: str = "sentences",
        crop_frames: int | None = None,
        layout: Layout | None = None,
        word_tier: str | None = None,
        motion_fps_override: float | None = None,
        pauses: dict | None = None,
        motion_rates: dict | None = None,
    ):
        settings = {name: plain(value) for name, value in locals().items() if name not in HPARAMS_LEFT_OUT}
        super().__init__()
        self.save_hyperparameters(settings, logger=False)
        self.builder = builder
        self.layout = resolve_layout(layout)
        self.sources: dict[str, Path] = {}
        check_training_samples(training_samples, crop_frames)
        check_val_recordings(val_recordings)
        check_pose_joints(pose_joints)
        self.recordings: dict[str, list[SentenceSample]] = {}
        self.datasets: dict[str, SentenceDataset | CropDataset] = {}
        self.normalisation: Normalisation | None = None
        self.template_bvh: str | None = None
        self._pose_joints: tuple[str, ...] | None = None

    @property
    def root(self) -> Path:
        return Path(self.hparams.root)

    @property
    def pose_joints(self) -> tuple[str, ...]:
        """The joint list of the pose features (`pose_joint_names` of the setting, worked out once)."""
        if self._pose_joints is None:  # `all` reads the skeleton of the first training BVH
            self._pose_joints = pose_joint_names(self.hparams.pose_joints, self._first_train_skeleton)
        return self._pose_joints

    def _first_train_skeleton(self) -> Skeleton:
        """The skeleton of the first training recording's BVH."""
        return read_bvh(self.split_recordings("train", build=False)[0].motion).skeleton

    @property
    def audio_dim(self) -> int:
        return audio_width(self.hparams.audio["n_mfcc"])

    @property
    def pose_dim(self) -> int:
        return pose_width(self.pose_joints)

    # ----- files -> cache ---------------------------------------------------------------------

    def check_root(self) -> None:
        """Build the dataset if a builder is configured, else fail with the hint when root is missing."""
        if self.builder is not None:
            self.builder(self.root)
        if not self.root.is_dir():
            hint = f" {self.hparams.missing_hint}" if self.hparams.missing_hint else ""
            raise DataNotFoundError(f"dataset folder {self.root} does not exist.{hint}")

    def cache_settings(self) -> dict:
        """Every setting that changes a cache entry."""
        tier = self.hparams.word_tier
        return {
            "fps": self.hparams.fps,
            "audio": self.hparams.audio,
            "pose_joints": list(self.pose_joints),
            # An entry is made only if the audio fits the motion and words within this tolerance.
            "max_audio_shortfall_s": self.hparams.max_audio_shortfall_s,
            # The default tier adds no entry, so that caches made before the setting keep their keys.
            **({"word_tier": tier} if tier is not None else {}),
            # Absent at its default, so that the caches made before the setting existed stay valid.
            **({"motion_fps_override": override} if (override := self.hparams.motion_fps_override) else {}),
        }

    def features(self) -> RecordingFeatures:
        """What computes one recording's cache entry (picklable, for the caching workers)."""
        h = self.hparams
        checks = {"word_tier": h.word_tier, "motion_fps_override": h.motion_fps_override, "pauses": h.pauses}
        checks["motion_rates"] = h.motion_rates
        return RecordingFeatures(h.fps, h.audio, self.pose_joints, h.max_audio_shortfall_s, **checks)

    def split_recordings(self, split: str, build: bool) -> list[Recording]:
        """The recordings of `split` as the layout finds them (their scan logged when `build`, with
        the count of those without a transcript, whose sentences are cut at their audio's pauses:
        `gesture.data.audio_sentences`, one log line per recording when cached)."""
        scan = self.layout.scan(self.root, self.hparams.splits, split, require_motion=split != "test")
        self.sources[split] = scan.source
        if build:
            log.info("%s split: %s", split, scan.summary())
            if without := sum(recording.transcript is None for recording in scan.recordings):
                log.info(
                    "%s split: %d of %d recording(s) without a transcript: sentences cut at the audio's "
                    "pauses (data.pauses)",
                    split, without, len(scan.recordings),
                )  # fmt: skip
        return scan.recordings

    def split_source(self, split: str) -> Path:
        return self.sources.get(split, self.root)  # the folder of `split`'s recordings, for messages

    def cached_splits(
        self, recordings: dict[str, list[Recording]], build: bool
    ) -> dict[str, list[CachedRecording]]:
        """Every split's cache entries (cached together, so that workers share the whole cold start);
        `build`: compute the missing ones, else a missing one is an error."""
        listed = [r for split in recordings for r in recordings[split]]
        settings = self.cache_settings()
        if any(r.transcript is None for r in listed):  # only the words of those depend on the pause detector
            settings["pauses"] = detector_settings(self.hparams.pauses)
        entries = cached_recordings(
            listed,
            Path(self.hparams.cache_dir),
            settings,
            self.features() if build else None,
            workers=available_cores() if self.hparams.cache_workers is None else self.hparams.cache_workers,
        )
        result, start = {}, 0
        for split, listed in recordings.items():
            result[split] = entries[start : start + len(listed)]
            start += len(listed)
        return result

    def prepare_data(self) -> None:
        """`write_files` in a single process; under DDP `setup` does it, in the first process of each
        machine, so that its error reaches every process (`build_then_wait`)."""
        if not several_processes():
            self.write_files()

    def write_files(self) -> None:
        """Make sure the dataset exists, every split's features are cached and the training split's
        statistics are saved (files only: `setup` reads them)."""
        self.check_root()
        recordings = {split: self.split_recordings(split, build=True) for split in self.hparams.splits}
        entries = self.cached_splits(recordings, build=True)
        path = self.statistics_file(entries["train"])
        if not path.exists():
            train = entries["train"]
            first, floor = recordings["train"][0].motion, self.hparams.std_floor
            save_statistics(path, train, self.train_samples(train), floor, first, self.hparams.fps)

    # ----- cache -> sentences -> datasets --------------------------------------------------------

    def setup(self, stage: str | None = None) -> None:
        """Datasets of every split from the files `prepare_data` wrote (written first when there is
        no Trainer); under DDP the first process of each machine writes them while the others wait."""
        if self.datasets:
            return
        if self.trainer is None:
            self.prepare_data()
        elif several_processes():
            build_then_wait(self.write_files, builds=self.trainer.local_rank == 0)
        hparams = self.hparams
        recordings = {split: self.split_recordings(split, build=False) for split in hparams.splits}
        entries = self.cached_splits(recordings, build=False)
        sentences = {split: self.sentences(entries[split]) for split in hparams.splits if split != "train"}
        if not sentences.get("val"):
            raise no_sentences(self.split_source("val"), hparams.min_sentence_frames)
        train = self.train_samples(entries["train"])
        self.recordings = {split: whole_recordings(entries[split]) for split in hparams.splits}
        self.normalisation, self.template_bvh = load_statistics(self.statistics_file(entries["train"]))
        self.datasets = {split: SentenceDataset(s, self.normalisation) for split, s in sentences.items() if s}
        if hparams.training_samples == "crops":
            self.datasets["train"] = CropDataset(train, hparams.crop_frames, self.normalisation)
        else:
            self.datasets["train"] = SentenceDataset(train, self.normalisation)
        for split, dataset in self.datasets.items():
            kind = "crops" if isinstance(dataset, CropDataset) else "sentences"
            log.info(
                "%s: %d %s, %.1f min", split, len(dataset), kind, sum(dataset.lengths) / hparams.fps / 60
            )

    def sentences(self, entries: list[CachedRecording]) -> list[SentenceSample]:
        """Sentence samples of the given recordings (`gesture.data.samples.sentence_samples`)."""
        h = self.hparams
        return sentence_samples(entries, h.segmentation, h.fps, h.min_sentence_frames, h.pauses)

    def train_samples(self, train: list[CachedRecording]) -> list[SentenceSample]:
        """The training split's samples: its sentences, or with crops its whole recordings with
        motion; the shuffled-audio control applied (with crops, across recordings). InputError for
        sentences when there are none."""
        hparams = self.hparams
        crops = hparams.training_samples == "crops"
        samples = whole_recordings(train) if crops else self.sentences(train)
        if not samples and not crops:
            raise no_sentences(self.split_source("train"), hparams.min_sentence_frames)
        return (
            shuffled_audio(samples, hparams.seed, derange=crops) if hparams.shuffle_train_audio else samples
        )

    def statistics_file(self, train: list[CachedRecording]) -> Path:
        """The cache file of the statistics of the training entries `train` (`gesture.data.statistics`)."""
        hparams = self.hparams
        key = {
            "entries": [e.key for e in train],
            "floor": hparams.std_floor,
            "seg": hparams.segmentation,
            "min_frames": hparams.min_sentence_frames,
            "shuffled_audio_seed": hparams.seed if hparams.shuffle_train_audio else None,
            # Sentences add no `samples` entry, so their statistics files keep their existing keys.
            **({"samples": "crops"} if hparams.training_samples == "crops" else {}),
            **(
                {"pause_seg": hparams.pauses.get("sentences")}
                if any(from_pauses(e.words) for e in train)
                else {}
            ),
        }
        return statistics_file(Path(hparams.cache_dir), key)

    def restore(self, normalisation: Normalisation, template_bvh: str) -> None:
        """Standardise with a checkpoint's statistics and write on its skeleton template (a resumed or
        tested run: the net was trained on them), also when the training data or `std_floor` changed
        since (logged as a warning naming the largest change)."""
        if self.normalisation is not None:
            warn_of_changed_statistics(normalisation, self.normalisation)
        self.normalisation, self.template_bvh = normalisation, template_bvh
        for dataset in self.datasets.values():
            dataset.norm = normalisation

    # ----- loaders ---------------------------------------------------------------------------------

    def _loader(self, split: str, shuffle: bool) -> DataLoader:
        dataset = self.datasets[split]
        hparams = self.hparams
        world, rank = 1, 0
        if self.trainer is not None:
            world, rank = self.trainer.world_size, self.trainer.global_rank
        sampler = batch_sampler(dataset, hparams, shuffle, world, rank, self.split_source(split))
        if self.trainer is not None:
            # Lightning sets the epoch when each epoch starts, but a loader with workers fetches its
            # first batches when it is first iterated, before that: on a resume, that is after the
            # checkpoint is restored, so the restored epoch count (what Lightning passes) is right.
            sampler.set_epoch(self.trainer.fit_loop.epoch_progress.current.processed)
        return DataLoader(
            dataset,
            batch_sampler=sampler,
            collate_fn=collate_sentences,
            num_workers=hparams.num_workers,
            pin_memory=hparams.pin_memory,
            persistent_workers=hparams.num_workers > 0,
            generator=loader_generator(hparams.seed, split),
        )

    def train_dataloader(self) -> DataLoader:
        return self._loader("train", shuffle=True)

    def val_dataloader(self) -> DataLoader:
        return self._loader("val", shuffle=False)

    def test_dataloader(self) -> DataLoader:
        if "test" not in self.datasets:
            raise InputError(f"{self.split_source('test')}: no test sentences with motion")
        return self._loader("test", shuffle=False)

    def free_run_batch(self, count: int | None = None) -> dict:
        """A fixed batch of `count` (None: `val_free_run_sentences`) val sentences spread over the
        split, the first one first."""
        dataset = self.datasets["val"]
        count = min(self.hparams.val_free_run_sentences if count is None else count, len(dataset))
        picks = np.linspace(0, len(dataset) - 1, count).round().astype(int)
        return collate_sentences([dataset[int(i)] for i in picks])

    def evaluation_recordings(self, split: str) -> list[SentenceSample]:
        """The whole recordings with motion that the whole-recording metric of `split` decodes:
        for "val", `val_recordings` of them spread over the split (all when None), else all."""
        recordings = self.recordings.get(split, [])
        wanted = self.hparams.val_recordings
        if split != "val" or wanted is None or wanted >= len(recordings):
            return list(recordings)
        picks = np.linspace(0, len(recordings) - 1, wanted).round().astype(int)
        return [recordings[int(i)] for i in picks]


def no_sentences(folder: Path, min_sentence_frames: int) -> InputError:
    """The refusal of a train or val split folder that gives no sentence samples."""
    return InputError(
        f"{folder}: no usable sentences (need transcripts with words and at least "
        f"{min_sentence_frames} frames per sentence)"
    )
