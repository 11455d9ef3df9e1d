"""Building the demo dataset (`ensure_demo_dataset`): synthetic speech, word transcripts and gesture
motion in the GENEA layout, deterministic for a seed:

    ROOT/demo.json                       manifest: format version and settings
    ROOT/{trn,val,tst}/wav/NAME.wav      44.1 kHz mono 16-bit speech-like audio
    ROOT/{trn,val,tst}/tsv/NAME.tsv      start<TAB>end<TAB>word, seconds, no header
    ROOT/{trn,val,tst}/bvh/NAME.bvh      30 fps motion on the demo skeleton (GENEA hierarchy, cm)

NAME is ``<split>_demo_<index>`` (``trn_demo_000``). The training split holds ``minutes`` of audio
in recordings of about ``recording_minutes``; val and tst hold ``eval_recordings`` each, with motion.
"""

from __future__ import annotations

import io
import json
import logging
import numbers
import os
import shutil
import tempfile
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import soundfile

from gesture.audio.features import feature_frame_count
from gesture.errors import InputError
from gesture.files import atomic_write_bytes, ensure_dir
from gesture.motion import Motion, Skeleton, write_bvh
from gesture.motion.resample import resample_motion
from gesture.synthetic.motion import gesture_motion, speech_drivers
from gesture.synthetic.skeleton import demo_skeleton
from gesture.synthetic.speech import SpeechPlan, pitch_contour, plan_speech, synthesize_speech, voiced_mask
from gesture.synthetic.zeggs import on_zeggs_skeleton

log = logging.getLogger(__name__)

DEMO_VERSION = 1
"""Bump whenever the generated files change, so that `ensure_demo_dataset` regenerates old copies."""

MANIFEST = "demo.json"
SPLITS = ("trn", "val", "tst")
SAMPLE_RATE = 44100
FPS = 30
FRAME_TIME = 0.0333333
"""Seconds per frame as the GENEA BVH files write it."""
ANOTHER_FOLDER = "choose another folder (data.root, or output= of python -m gesture.synthetic)"
"""What the builder's folder errors advise: the folder is a training setting or the command's."""
MIN_RECORDING_S = 15.0
"""Shortest recording: the longest phrase `plan_speech` can draw, with lead-in and tail, is 13.5 s."""


@dataclass(frozen=True)
class DemoSettings:
    """What a demo dataset is made from; two datasets with equal settings are byte-identical.

    minutes: training audio in minutes; recording_minutes: nominal length of every recording;
    eval_recordings: recordings in each of val/ and tst/; seed: the random seed (>= 0).
    """

    minutes: float
    seed: int
    recording_minutes: float
    eval_recordings: int

    def __post_init__(self) -> None:
        if not _is_whole(self.seed) or self.seed < 0:
            raise InputError(f"demo dataset: seed must be a non-negative integer, got {self.seed!r}")
        if not _is_whole(self.eval_recordings) or not self.eval_recordings >= 1:
            raise InputError(
                f"demo dataset: eval_recordings must be an integer >= 1, got {self.eval_recordings!r}"
            )
        if not (self.minutes > 0 and self.recording_minutes > 0):
            raise InputError(
                f"demo dataset: minutes and recording_minutes must be positive, got {self.minutes} and "
                f"{self.recording_minutes}"
            )
        shortest = min(min(lengths) for lengths in self.recording_seconds().values())
        if not shortest >= MIN_RECORDING_S:
            raise InputError(
                f"demo dataset: minutes={self.minutes}, recording_minutes={self.recording_minutes} give "
                f"recordings of {shortest:.1f} s, but each needs at least {MIN_RECORDING_S} s"
            )

    def recording_seconds(self) -> dict[str, list[float]]:
        """Per split, the length in seconds of each recording, in name order: `minutes` of training
        audio split evenly into the whole number of recordings closest to `recording_minutes` each."""
        train_count = max(1, round(self.minutes / self.recording_minutes))
        evaluation = [self.recording_minutes * 60.0] * self.eval_recordings
        return {
            "trn": [self.minutes * 60.0 / train_count] * train_count,
            "val": evaluation,
            "tst": evaluation,
        }


MOTION_SKELETONS = ("genea", "zeggs")
"""The skeletons the demo motion can be written on: the demo's GENEA-named one, or the 75-joint
ZEGGS-named one (`gesture.synthetic.zeggs`)."""


@dataclass(frozen=True)
class DemoMotion:
    """How the demo motion is written: on which skeleton (`MOTION_SKELETONS`) and at what frame
    rate (resampled from the demo's 30 fps, `gesture.motion.resample`). The defaults are the demo's,
    whose datasets' manifests do not name them."""

    skeleton: str = "genea"
    fps: float = FPS

    def __post_init__(self) -> None:
        if self.skeleton not in MOTION_SKELETONS:
            raise InputError(
                f"demo dataset: motion_skeleton={self.skeleton!r} is not one of {', '.join(MOTION_SKELETONS)}"
            )
        if isinstance(self.fps, bool) or not isinstance(self.fps, numbers.Real) or not self.fps > 0:
            raise InputError(f"demo dataset: motion_fps must be a positive number, got {self.fps!r}")

    def write(self, motion: Motion, path: Path) -> None:
        """Write the demo `motion` (demo skeleton, 30 fps) as a BVH on this skeleton at this rate."""
        if self.skeleton == "zeggs":
            motion = on_zeggs_skeleton(motion)
        if self.fps != FPS:
            motion = resample_motion(motion, self.fps)
        write_bvh(motion, path)


def _is_whole(value: object) -> bool:
    """True for an int that is not a bool."""
    return isinstance(value, int) and not isinstance(value, bool)


def _minutes(setting: str, value: object) -> float:
    """`value` of the setting named `setting` as float minutes; InputError when it is not a number."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise InputError(f"demo dataset: {setting} must be a number of minutes, got {value!r}")
    return float(value)


def recording_name(split: str, index: int) -> str:
    """`trn_demo_000` style name of recording `index` of `split`."""
    return f"{split}_demo_{index:03d}"


def ensure_demo_dataset(
    root: Path | str,
    *,
    minutes: float,
    seed: int,
    recording_minutes: float,
    eval_recordings: int,
    motion_skeleton: str = "genea",
    motion_fps: float = FPS,
) -> Path:
    """Make sure `root` holds the complete demo dataset for these settings (`DemoSettings`; their
    values: conf/common/demo_dataset.yaml); returns `root`.

    Does nothing when `root/demo.json` names these settings and the current `DEMO_VERSION` and every
    listed file exists. Otherwise generates the dataset into a temporary folder beside `root` and
    renames it into place at the end (a killed run leaves `root` as it was), replacing an outdated or
    incomplete demo dataset. `motion_skeleton` and `motion_fps`: `DemoMotion`. Raises InputError for bad settings, or when `root` is a non-empty folder
    that is not a demo dataset (it is never overwritten).
    """
    root = Path(root)
    settings = DemoSettings(
        _minutes("minutes", minutes), seed, _minutes("recording_minutes", recording_minutes), eval_recordings
    )
    motion = DemoMotion(motion_skeleton, motion_fps)
    if _is_complete(root, settings, motion):
        log.info("demo dataset at %s is complete (%s); nothing to do", root, _describe(settings))
        return root
    if root.is_dir() and any(root.iterdir()) and not (root / MANIFEST).is_file():
        raise InputError(
            f"{root}: folder exists and is not a demo dataset (no {MANIFEST}); empty it or {ANOTHER_FOLDER}"
        )
    if root.exists() and not root.is_dir():
        raise InputError(f"{root}: exists and is not a folder; {ANOTHER_FOLDER}")
    try:
        ensure_dir(root.parent, "folder of the demo dataset")
    except InputError as error:
        raise InputError(f"{error}; {ANOTHER_FOLDER}") from None
    log.info("generating the demo dataset at %s (%s)", root, _describe(settings))
    partial = Path(tempfile.mkdtemp(prefix=f".{root.name}.", suffix=".partial", dir=root.parent))
    try:
        generate_demo_dataset(partial, settings, motion)
        _move_into_place(partial, root, settings, motion)
    finally:
        shutil.rmtree(partial, ignore_errors=True)
    log.info("demo dataset ready at %s", root)
    return root


def generate_demo_dataset(out_dir: Path, settings: DemoSettings, motion: DemoMotion = DemoMotion()) -> None:
    """Write the whole dataset into the existing, empty folder `out_dir`, the manifest last."""
    skeleton = demo_skeleton()
    recordings: dict[str, list[str]] = {}
    for split_index, (split, lengths) in enumerate(settings.recording_seconds().items()):
        for part in ("wav", "bvh", "tsv"):
            (out_dir / split / part).mkdir(parents=True)
        recordings[split] = []
        for index, seconds in enumerate(lengths):
            name = recording_name(split, index)
            rng = np.random.default_rng(np.random.SeedSequence([settings.seed, split_index, index]))
            write_demo_recording(out_dir / split, name, seconds, rng, skeleton, motion)
            recordings[split].append(name)
    manifest = {"version": DEMO_VERSION, "settings": asdict(settings), "recordings": recordings}
    if motion != DemoMotion():
        manifest["motion"] = asdict(motion)
    atomic_write_bytes(out_dir / MANIFEST, (json.dumps(manifest, indent=2) + "\n").encode("utf-8"))


def write_demo_recording(
    split_dir: Path,
    name: str,
    seconds: float,
    rng: np.random.Generator,
    skeleton: Skeleton,
    motion: DemoMotion = DemoMotion(),
) -> None:
    """Write `wav/NAME.wav`, `tsv/NAME.tsv` and `bvh/NAME.bvh` of one recording of `seconds` into
    `split_dir` (whose part folders exist). `skeleton` is the demo skeleton; `motion` says how the
    BVH is written."""
    plan, audio = write_demo_speech(split_dir, name, seconds, rng)
    frames = feature_frame_count(audio.shape[0], SAMPLE_RATE, FPS)
    drivers = speech_drivers(audio, SAMPLE_RATE, _frame_pitch(plan, frames), FPS)
    motion.write(gesture_motion(skeleton, drivers, FRAME_TIME, rng), split_dir / "bvh" / f"{name}.bvh")


def write_demo_speech(
    split_dir: Path, name: str, seconds: float, rng: np.random.Generator
) -> tuple[SpeechPlan, np.ndarray]:
    """Write the synthetic speech of one recording of `seconds`, `wav/NAME.wav` and its transcript
    `tsv/NAME.tsv`, into `split_dir` (whose part folders exist); returns its plan and its
    `(samples,)` float audio at `SAMPLE_RATE` (e.g. to pair with motion of one's own)."""
    plan = plan_speech(seconds, rng)
    audio = synthesize_speech(plan, SAMPLE_RATE, rng)
    _write_wav(split_dir / "wav" / f"{name}.wav", audio)
    _write_transcript(split_dir / "tsv" / f"{name}.tsv", plan)
    return plan, audio


def _frame_pitch(plan: SpeechPlan, frames: int) -> np.ndarray:
    """`(frames,)` Hz at the motion frame times k / FPS: the intonation where voiced, else 0."""
    times = np.arange(frames, dtype=np.float64) / FPS
    return np.where(voiced_mask(plan, times), pitch_contour(plan, times), 0.0)


def _write_wav(path: Path, audio: np.ndarray) -> None:
    """`(samples,)` float audio -> 16-bit PCM mono WAV at SAMPLE_RATE, atomically."""
    buffer = io.BytesIO()
    soundfile.write(buffer, audio, SAMPLE_RATE, subtype="PCM_16", format="WAV")
    atomic_write_bytes(path, buffer.getvalue())


def _write_transcript(path: Path, plan: SpeechPlan) -> None:
    """The plan's words as GENEA TSV rows `start<TAB>end<TAB>word` (milliseconds), atomically."""
    rows = "".join(f"{word.start:.3f}\t{word.end:.3f}\t{word.text}\n" for word in plan.words)
    atomic_write_bytes(path, rows.encode("utf-8"))


def _is_complete(root: Path, settings: DemoSettings, motion: DemoMotion) -> bool:
    """True when `root/demo.json` matches `settings`, `motion` and DEMO_VERSION and every listed file
    exists."""
    try:
        manifest = json.loads((root / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    if not isinstance(manifest, dict) or manifest.get("version") != DEMO_VERSION:
        return False
    if manifest.get("settings") != asdict(settings):
        return False
    if manifest.get("motion", asdict(DemoMotion())) != asdict(motion):
        return False
    expected = {
        split: [recording_name(split, i) for i in range(len(lengths))]
        for split, lengths in settings.recording_seconds().items()
    }
    if manifest.get("recordings") != expected:
        return False
    return all(
        (root / split / part / f"{name}.{part}").is_file()
        for split, names in expected.items()
        for name in names
        for part in ("wav", "bvh", "tsv")
    )


def _move_into_place(partial: Path, root: Path, settings: DemoSettings, motion: DemoMotion) -> None:
    """Rename the finished `partial` folder to `root`, setting an outdated demo dataset aside first.

    When another process installed the same dataset meanwhile, its copy is kept and ours dropped.
    """
    if root.is_dir() and any(root.iterdir()):
        outdated = partial.with_suffix(".outdated")
        log.info("replacing the outdated or incomplete demo dataset at %s", root)
        os.rename(root, outdated)
        try:
            os.rename(partial, root)
        finally:
            shutil.rmtree(outdated, ignore_errors=True)
        return
    try:
        os.rename(partial, root)
    except OSError:
        if not _is_complete(root, settings, motion):
            raise


def _describe(settings: DemoSettings) -> str:
    return ", ".join(f"{key}={value}" for key, value in asdict(settings).items())
