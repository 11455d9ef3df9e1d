"""`GestureDataModule`: GENEA-layout folders -> cached features -> sentence batches.

`prepare_data` makes sure the dataset exists (building the demo dataset when a builder is
configured) and fills the feature cache; `setup` reads the cache, segments the transcripts into
sentences, and standardises with statistics of the training samples, which are saved next to the
cache and travel in the checkpoint. The training samples are the sentences (the paper) or crops of
whole recordings (`training_samples="crops"`, `gesture.data.crops`); the whole val and test
recordings with motion are kept for the whole-recording metrics (`evaluation_recordings`).
"""

from __future__ import annotations

import io
import itertools
import logging
import zlib
from collections.abc import Callable
from pathlib import Path

import lightning as L
import numpy as np
import torch
from torch.utils.data import DataLoader

from gesture.data.batching import (
    BucketBatchSampler,
    Normalisation,
    SentenceDataset,
    SentenceSample,
    collate_sentences,
)
from gesture.data.cache import (
    CachedRecording,
    available_cores,
    cached_recordings,
    release_pages,
    settings_digest,
)
from gesture.data.crops import CropBatchSampler, CropDataset
from gesture.data.features import RecordingFeatures
from gesture.data.genea import Recording, scan_split
from gesture.data.ranks import build_then_wait, several_processes
from gesture.data.segmentation import segment_sentences, sentence_frame_spans
from gesture.data.statistics import ColumnMoments
from gesture.errors import DataNotFoundError, InputError
from gesture.files import atomic_write_bytes
from gesture.motion import GENEA_56, format_bvh, read_bvh
from gesture.motion.representation import FEATURES_PER_JOINT

log = logging.getLogger(__name__)


class GestureDataModule(L.LightningDataModule):
    """Sentence samples `(audio (T, 2*n_mfcc), poses (T, 12*joints), padding mask)` of a GENEA-layout dataset.

    Args:
        root: folder with the split folders (`splits` names them).
        cache_dir: where cached features and normalisation statistics go.
        splits: {"train": ..., "val": ..., "test": ...} split folder names; test may be absent.
        fps: motion and feature frame rate.
        audio: feature settings passed to `gesture.audio.extract_audio_features` (sample_rate, n_mfcc, n_fft).
        segmentation: `segment_sentences` settings (max_gap_s, max_duration_s, long_sentences).
        pose_joints: the joints of the pose features, None for GENEA_56.
        std_floor: lower bound of the per-column std used to standardise.
        max_audio_shortfall_s: how much shorter than the motion the audio may be.
        min_sentence_frames: shorter sentences are left out.
        batch_size, bucket_factor: see `BucketBatchSampler`.
        num_workers, pin_memory: DataLoader settings.
        val_free_run_sentences: how many fixed val sentences the model generates free-running.
        val_recordings: how many val recordings (spread over the split) the whole-recording
            metric decodes at each validation; None: all of them.
        training_samples: "sentences" (the paper: each training sample is one sentence of the
            transcript) or "crops" (crops of `crop_frames` frames of whole recordings, pauses
            included, cut anew every epoch; `gesture.data.crops`).
        crop_frames: the length of a crop (the encoder window's, by default in conf).
        builder: called as `builder(root)` to create the dataset when root is missing (the demo).
        missing_hint: the message when root is missing and there is no builder.
        shuffle_train_audio: a control experiment: pair each training sentence's poses with the audio
            of another sentence (cut to the shorter), so the audio carries no information.
        seed: the batch order's (and the control's) seed.
        cache_workers: processes that compute missing cache entries at once; None: one per core.
    """

    def __init__(
        self,
        root: str | Path,
        cache_dir: str | Path,
        splits: dict,
        fps: int,
        audio: dict,
        segmentation: dict,
        pose_joints: list[str] | None,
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
    ):
        super().__init__()
        self.root = Path(root)
        self.cache_dir = Path(cache_dir)
        self.splits = dict(splits)
        self.fps = int(fps)
        self.audio_settings = dict(audio)
        self.segmentation = dict(segmentation)
        self.pose_joints = tuple(pose_joints) if pose_joints else GENEA_56
        self.std_floor = float(std_floor)
        self.max_audio_shortfall_s = float(max_audio_shortfall_s)
        self.min_sentence_frames = int(min_sentence_frames)
        self.batch_size = int(batch_size)
        self.bucket_factor = int(bucket_factor)
        self.num_workers = int(num_workers)
        self.pin_memory = bool(pin_memory)
        self.val_free_run_sentences = int(val_free_run_sentences)
        self.builder = builder
        self.missing_hint = missing_hint
        self.shuffle_train_audio = bool(shuffle_train_audio)
        self.seed = int(seed)
        self.cache_workers = int(cache_workers) if cache_workers is not None else available_cores()
        if val_recordings is not None and (
            isinstance(val_recordings, bool) or not isinstance(val_recordings, int) or val_recordings < 1
        ):
            raise InputError(
                f"data.val_recordings must be null (all) or a whole number >= 1, got {val_recordings!r}"
            )
        self.val_recordings = val_recordings
        self.training_samples = check_training_samples(training_samples, crop_frames)
        self.crop_frames = None if crop_frames is None else int(crop_frames)
        self.recordings: dict[str, list[SentenceSample]] = {}
        self.datasets: dict[str, SentenceDataset] = {}
        self.normalisation: Normalisation | None = None
        self.template_bvh: str | None = None
        self._samples: dict[str, dict[str, list[SentenceSample]]] | None = None
        self._prepare_error: Exception | None = None

    # ----- files -> cache ---------------------------------------------------------------------

    def check_root(self) -> None:
        """Build the dataset if a builder is configured, else fail with the hint when root is missing."""
        if self.builder is not None:
            self.builder(self.root)
        if not self.root.is_dir():
            hint = f" {self.missing_hint}" if self.missing_hint else ""
            raise DataNotFoundError(f"dataset folder {self.root} does not exist.{hint}")

    def cache_settings(self) -> dict:
        """Every setting that changes a cache entry."""
        return {
            "fps": self.fps,
            "audio": self.audio_settings,
            "pose_joints": list(self.pose_joints),
            # An entry is made only if the audio fits the motion and words within this tolerance.
            "max_audio_shortfall_s": self.max_audio_shortfall_s,
        }

    def _split_recordings(self, split: str) -> list[Recording]:
        folder = self.root / self.splits[split]
        scan = scan_split(folder, require_motion=split != "test")
        log.info("%s split: %s", split, scan.summary())
        return scan.recordings

    def features(self) -> RecordingFeatures:
        """What computes one recording's cache entry (picklable, for the caching workers)."""
        return RecordingFeatures(self.fps, self.audio_settings, self.pose_joints, self.max_audio_shortfall_s)

    def _load_splits(self, build: bool = True) -> dict[str, list[CachedRecording]]:
        """Every split's cache entries (cached together, so that workers share the whole cold start);
        `build`: compute the missing ones, else a missing one is an error."""
        recordings = {split: self._split_recordings(split) for split in self.splits}
        entries = cached_recordings(
            [r for split in self.splits for r in recordings[split]],
            self.cache_dir,
            self.cache_settings(),
            self.features() if build else None,
            workers=self.cache_workers,
        )
        result, start = {}, 0
        for split in self.splits:
            result[split] = entries[start : start + len(recordings[split])]
            start += len(recordings[split])
        return result

    def prepare_data(self) -> None:
        """Make sure the dataset exists, every split's features are cached and the training split's
        statistics are saved. Lightning calls it in the first process of each machine only; `setup`
        calls it there when it has not run, and the other processes only read what it wrote. Under
        DDP its error is raised in `setup`, where every process learns of it (`build_then_wait`)."""
        try:
            self._prepare()
        except Exception as error:
            if not several_processes():
                raise
            self._prepare_error = error

    def _prepare(self) -> None:
        self.check_root()
        self._samples = self._read_samples(build=True)

    def _prepare_once(self) -> None:
        """What `prepare_data` did in this process (Lightning calls it before `setup`), its error
        raised, or `prepare_data` now."""
        if self._prepare_error is not None:
            raise self._prepare_error
        if self._samples is None:
            self._prepare()

    # ----- cache -> sentences -> datasets --------------------------------------------------------

    def sentences(self, entries: list[CachedRecording]) -> list[SentenceSample]:
        """Sentence samples of the given recordings, in recording order. A recording whose
        transcript holds no words (silence only) gives none, with a warning naming it."""
        samples = []
        max_duration_s = self.segmentation["max_duration_s"]
        for entry in entries:
            frames = len(entry.audio)
            if not entry.words:
                log.warning(
                    "%s: its transcript holds no words (silence only): no sentences from it", entry.name
                )
                continue
            sentences = segment_sentences(list(entry.words), **self.segmentation)
            for start, end in sentence_frame_spans(sentences, self.fps, max_duration_s):
                end = min(end, frames)
                if end - start < max(self.min_sentence_frames, 1):
                    continue
                poses = previous = None
                if entry.poses is not None:
                    poses = entry.poses[start:end]
                    previous = entry.poses[start - 1] if start > 0 else None
                samples.append(
                    SentenceSample(entry.name, start, end, entry.audio[start:end], poses, previous)
                )
        return samples

    def setup(self, stage: str | None = None) -> None:
        """Datasets of every split. Under DDP, the first process of each machine fills the cache
        (`prepare_data`) while the others wait, then they read it: no process computes twice."""
        if self.datasets:
            return
        first = self.trainer is None or self.trainer.local_rank == 0
        build_then_wait(self._prepare_once, builds=first)
        samples = self._samples if first else self._read_samples(build=False)
        self._samples = None
        self.recordings = samples["recordings"]
        self.datasets = {
            split: SentenceDataset(s, self.normalisation) for split, s in samples["sentences"].items() if s
        }
        if self.training_samples == "crops":
            self.datasets["train"] = CropDataset(
                self.recordings["train"], self.crop_frames, self.normalisation
            )
        for split, dataset in self.datasets.items():
            kind = "crops" if isinstance(dataset, CropDataset) else "sentences"
            log.info("%s: %d %s, %.1f min", split, len(dataset), kind, sum(dataset.lengths) / self.fps / 60)

    def _read_samples(self, build: bool) -> dict[str, dict[str, list[SentenceSample]]]:
        """Every split's sentence samples and whole recordings with motion (views into the cache),
        as `{"sentences": {split: ...}, "recordings": {split: ...}}`, and the training statistics
        (`self.normalisation`, `self.template_bvh`); `build`: compute what the cache lacks."""
        entries = self._load_splits(build)
        samples = {split: self.sentences(entries[split]) for split in self.splits}
        recordings = {split: whole_recordings(entries[split]) for split in self.splits}
        for split in ("val",) if self.training_samples == "crops" else ("train", "val"):
            if not samples.get(split):
                folder = self.root / self.splits[split]
                raise InputError(
                    f"{folder}: no usable sentences (need transcripts with words and at least "
                    f"{self.min_sentence_frames} frames per sentence)"
                )
        if self.shuffle_train_audio and self.training_samples == "crops":
            recordings["train"] = self._shuffled_audio(recordings["train"], derange=True)
        elif self.shuffle_train_audio:
            samples["train"] = self._shuffled_audio(samples["train"])
        statistics_of = recordings["train"] if self.training_samples == "crops" else samples["train"]
        self.normalisation, self.template_bvh = self._normalisation(entries["train"], statistics_of, build)
        return {"sentences": samples, "recordings": recordings}

    def _shuffled_audio(self, samples: list[SentenceSample], derange: bool = False) -> list[SentenceSample]:
        """Each sample's poses with the audio of the sample a permutation of `seed` gives (with
        `derange`, never its own: for the few whole recordings crops train on), both cut to the
        shorter length."""
        log.warning(
            "control experiment: training audio is shuffled across %s",
            "recordings" if derange else "sentences",
        )
        order = np.random.default_rng(self.seed).permutation(len(samples))
        if derange and len(samples) > 1:
            order = order[np.argsort(np.roll(order, 1))]
        shuffled = []
        for sample, donor in zip(samples, (samples[i] for i in order), strict=True):
            frames = min(sample.length, donor.length)
            shuffled.append(
                SentenceSample(
                    sample.recording,
                    sample.start,
                    sample.start + frames,
                    donor.audio[:frames],
                    sample.poses[:frames],
                    sample.previous_pose,
                )
            )
        return shuffled

    def _normalisation(
        self, train: list[CachedRecording], samples: list[SentenceSample], build: bool
    ) -> tuple[Normalisation, str]:
        """Statistics of the training sentences and a one-frame template BVH, cached by content;
        `build`: compute them when they are not cached, else that is an error."""
        key = settings_digest(
            {
                "entries": [e.key for e in train],
                "floor": self.std_floor,
                "seg": self.segmentation,
                "min_frames": self.min_sentence_frames,
                "shuffled_audio_seed": self.seed if self.shuffle_train_audio else None,
                # Sentence statistics keep the key they had before crops existed.
                **({"samples": "crops"} if self.training_samples == "crops" else {}),
            }
        )
        path = self.cache_dir / f"normalisation-{key}.npz"
        if path.exists():
            with np.load(path, allow_pickle=False) as data:
                norm = Normalisation(*(data[k] for k in ("audio_mean", "audio_std", "pose_mean", "pose_std")))
                return norm, str(data["template_bvh"])
        if not build:
            raise InputError(
                f"{path}: normalisation statistics missing after the first process of this machine "
                "computed them; data.cache_dir must be one folder all of them see"
            )
        audio, poses = ColumnMoments(), ColumnMoments()
        entries = {entry.name: entry for entry in train}
        for name, group in itertools.groupby(samples, key=lambda sample: sample.recording):
            for sample in group:
                audio.add(sample.audio)
                poses.add(sample.poses)
            release_pages(entries[name])  # so the pass holds one recording's pages at a time
        for entry in train:  # and the shuffled-audio control's donors
            release_pages(entry)
        norm = Normalisation(
            audio_mean=audio.mean.astype(np.float32),
            audio_std=np.maximum(audio.std, self.std_floor).astype(np.float32),
            pose_mean=poses.mean.astype(np.float32),
            pose_std=np.maximum(poses.std, self.std_floor).astype(np.float32),
        )
        template = self._template_text(self._split_recordings("train")[0].bvh)
        buffer = io.BytesIO()
        np.savez(buffer, template_bvh=np.array(template), **norm.__dict__)
        atomic_write_bytes(path, buffer.getvalue())
        return norm, template

    # ----- checkpoint state ---------------------------------------------------------------------

    def state_dict(self) -> dict:
        """What a checkpoint keeps of the data: the normalisation statistics it is standardised with."""
        if self.normalisation is None:
            return {}
        return {"normalisation": {k: torch.from_numpy(v) for k, v in self.normalisation.__dict__.items()}}

    def load_state_dict(self, state_dict: dict) -> None:
        """Resuming (Lightning calls this after `setup`): standardise with the checkpoint's statistics,
        which the net was trained on and the module carries, also when the training data or
        `std_floor` changed since (logged as a warning naming the largest change)."""
        saved = state_dict.get("normalisation")
        if saved is None or self.normalisation is None:
            return
        restored = Normalisation(**{k: v.numpy() for k, v in saved.items()})
        changes = {
            name: float(np.abs(getattr(restored, name) - getattr(self.normalisation, name)).max())
            for name in restored.__dict__
            if getattr(restored, name).shape == getattr(self.normalisation, name).shape
        }
        if any(changes.values()):
            largest = max(changes, key=changes.get)
            log.warning(
                "resuming with the checkpoint's normalisation statistics: the current training data gives "
                "other ones (the data or data.std_floor changed since it was saved; largest change: %s by %.3g)",
                largest,
                changes[largest],
            )
        self.normalisation = restored
        for dataset in self.datasets.values():
            dataset.norm = restored

    def _template_text(self, bvh: Path) -> str:
        """The first frame of a training BVH, as BVH text (the skeleton generated motion is written on)."""
        motion = read_bvh(bvh)
        motion.values = motion.values[:1]
        return format_bvh(motion)

    # ----- loaders ---------------------------------------------------------------------------------

    def _loader(self, split: str, shuffle: bool) -> DataLoader:
        dataset = self.datasets[split]
        world, rank = 1, 0
        if self.trainer is not None:
            world, rank = self.trainer.world_size, self.trainer.global_rank
        try:
            if isinstance(dataset, CropDataset):
                sampler = CropBatchSampler(
                    [r.length for r in dataset.recordings],
                    dataset.crop_frames,
                    self.batch_size,
                    self.bucket_factor,
                    seed=self.seed,
                    num_replicas=world,
                    rank=rank,
                )
            else:
                sampler = BucketBatchSampler(
                    dataset.lengths,
                    self.batch_size,
                    self.bucket_factor,
                    shuffle=shuffle,
                    seed=self.seed,
                    num_replicas=world,
                    rank=rank,
                )
        except InputError as error:
            raise InputError(
                f"{self.root / self.splits[split]}: {error} (data.batch_size, trainer.devices)"
            ) from None
        if self.trainer is not None:
            # Lightning sets the epoch when each epoch starts, but a loader with workers fetches its
            # first batches when it is first iterated, before that: on a resume, that is after the
            # checkpoint is restored, so the restored epoch count (what Lightning passes) is right.
            sampler.set_epoch(self.trainer.fit_loop.epoch_progress.current.processed)
        return DataLoader(
            dataset,
            batch_sampler=sampler,
            collate_fn=collate_sentences,
            num_workers=self.num_workers,
            pin_memory=self.pin_memory,
            persistent_workers=self.num_workers > 0,
            generator=self._loader_generator(split),
        )

    def _loader_generator(self, split: str) -> torch.Generator:
        """The generator a DataLoader of `split` draws its workers' base seed from, seeded from
        (`seed`, split). A DataLoader without one draws from torch's global generator, which dropout
        uses: once per iteration, so persistent workers (one draw in a run, made again when a run
        resumes) would shift the dropout stream of a resumed run against the uninterrupted one."""
        state = np.random.SeedSequence([self.seed, zlib.crc32(split.encode())]).generate_state(1, np.uint64)
        return torch.Generator().manual_seed(int(state[0]))

    def train_dataloader(self) -> DataLoader:
        return self._loader("train", shuffle=True)

    def val_dataloader(self) -> DataLoader:
        return self._loader("val", shuffle=False)

    def test_dataloader(self) -> DataLoader:
        if "test" not in self.datasets:
            raise InputError(f"{self.root / self.splits.get('test', 'tst')}: no test sentences with motion")
        return self._loader("test", shuffle=False)

    def free_run_batch(self) -> dict:
        """A fixed batch of `val_free_run_sentences` val sentences spread over the split."""
        dataset = self.datasets["val"]
        count = min(self.val_free_run_sentences, len(dataset))
        picks = np.linspace(0, len(dataset) - 1, count).round().astype(int)
        return collate_sentences([dataset[int(i)] for i in picks])

    def evaluation_recordings(self, split: str) -> list[SentenceSample]:
        """The whole recordings with motion that the whole-recording metric of `split` decodes:
        for "val", `val_recordings` of them spread over the split (all when None), else all."""
        recordings = self.recordings.get(split, [])
        if split != "val" or self.val_recordings is None or self.val_recordings >= len(recordings):
            return list(recordings)
        picks = np.linspace(0, len(recordings) - 1, self.val_recordings).round().astype(int)
        return [recordings[int(i)] for i in picks]

    @property
    def audio_dim(self) -> int:
        return 2 * int(self.audio_settings["n_mfcc"])

    @property
    def pose_dim(self) -> int:
        return FEATURES_PER_JOINT * len(self.pose_joints)


TRAINING_SAMPLES = ("sentences", "crops")


def check_training_samples(kind: str, crop_frames: int | None) -> str:
    """`data.training_samples`, checked: InputError unless it is one of `TRAINING_SAMPLES`, and for
    crops unless `data.crop_frames` is a whole number >= 1."""
    if kind not in TRAINING_SAMPLES:
        raise InputError(f"data.training_samples must be one of {list(TRAINING_SAMPLES)}, got {kind!r}")
    if kind == "crops" and (
        isinstance(crop_frames, bool) or not isinstance(crop_frames, int) or crop_frames < 1
    ):
        raise InputError(
            f"data.training_samples=crops needs data.crop_frames, a whole number >= 1, got {crop_frames!r}"
        )
    return kind


def whole_recordings(entries: list[CachedRecording]) -> list[SentenceSample]:
    """Every recording with motion as one sample of all its frames (views into the cache)."""
    return [
        SentenceSample(entry.name, 0, len(entry.audio), entry.audio, entry.poses, None)
        for entry in entries
        if entry.poses is not None and len(entry.audio) > 0
    ]
