"""Building the demo dataset (`ensure_demo_dataset`): synthetic speech, word transcripts and gesture
motion in the GENEA layout (or another: `gesture.synthetic.layouts`; the motion on another skeleton
or at another rate: `gesture.synthetic.demo_motion`), deterministic for a seed:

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
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import soundfile

from gesture.audio.features import feature_frame_count
from gesture.errors import InputError
from gesture.files import atomic_write_bytes, ensure_dir
from gesture.motion import Skeleton
from gesture.synthetic.demo_motion import DEMO_MOTION, FPS, FRAME_TIME, DemoMotion
from gesture.synthetic.layouts import DEFAULT_LAYOUT, LayoutWriter, layout_writer
from gesture.synthetic.motion import gesture_motion, speech_drivers
from gesture.synthetic.skeleton import demo_skeleton
from gesture.synthetic.speech import SpeechPlan, pitch_contour, plan_speech, synthesize_speech, voiced_mask

log = logging.getLogger(__name__)

DEMO_VERSION = 1
"""Bump whenever the generated files change, so that `ensure_demo_dataset` regenerates old copies."""

MANIFEST = "demo.json"
SPLITS = ("trn", "val", "tst")
SAMPLE_RATE = 44100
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


def _is_whole(value: object) -> bool:
    """True for an int that is not a bool."""
    return isinstance(value, int) and not isinstance(value, bool)


def _minutes(setting: str, value: object) -> float:
    """`value` of the setting named `setting` as float minutes; InputError when it is not a number."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise InputError(f"demo dataset: {setting} must be a number of minutes, got {value!r}")
    return float(value)


def ensure_demo_dataset(
    root: Path | str,
    *,
    minutes: float,
    seed: int,
    recording_minutes: float,
    eval_recordings: int,
    layout: str = DEFAULT_LAYOUT,
    motion_skeleton: str = "genea",
    motion_fps: float = FPS,
) -> Path:
    """Make sure `root` holds the complete demo dataset for these settings (`DemoSettings`; their
    values: conf/common/demo_dataset.yaml), written in `layout` (`gesture.synthetic.layouts`);
    returns `root`.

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
    if _is_complete(root, settings, layout, motion):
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
        generate_demo_dataset(partial, settings, layout, motion)
        _move_into_place(partial, root, settings, layout, motion)
    finally:
        shutil.rmtree(partial, ignore_errors=True)
    log.info("demo dataset ready at %s", root)
    return root


def generate_demo_dataset(
    out_dir: Path, settings: DemoSettings, layout: str = DEFAULT_LAYOUT, motion: DemoMotion = DEMO_MOTION
) -> None:
    """Write the whole dataset in `layout`, its motion as `motion` says, into the existing, empty
    folder `out_dir`, the manifest last."""
    skeleton = demo_skeleton()
    writer = layout_writer(layout)
    recordings = _recording_names(settings, writer)
    for split_index, split in enumerate(recordings):
        for index, name in enumerate(recordings[split]):
            rng = np.random.default_rng(np.random.SeedSequence([settings.seed, split_index, index]))
            seconds = settings.recording_seconds()[split][index]
            write_demo_recording(out_dir, writer.paths(split, name), seconds, rng, skeleton, writer, motion)
    if writer.finish is not None:
        writer.finish(out_dir, recordings)
    manifest = _manifest(settings, layout, motion)
    atomic_write_bytes(out_dir / MANIFEST, (json.dumps(manifest, indent=2) + "\n").encode())


def _recording_names(settings: DemoSettings, writer: LayoutWriter) -> dict[str, list[str]]:
    """Per split, the names of its recordings in `writer`'s layout."""
    names, pool = {}, 0
    for split, lengths in settings.recording_seconds().items():
        names[split] = [writer.name_of(split, index, pool + index) for index in range(len(lengths))]
        pool += len(lengths)
    return names


def _manifest(settings: DemoSettings, layout: str, motion: DemoMotion) -> dict:
    """What demo.json says: the format version, the settings, the layout and the motion (each when
    not the default, so that the default's manifest stays as it was) and each split's recordings."""
    recordings = _recording_names(settings, layout_writer(layout))
    chosen = {} if layout == DEFAULT_LAYOUT else {"layout": layout}
    if motion != DEMO_MOTION:
        chosen["motion"] = asdict(motion)
    return {"version": DEMO_VERSION, "settings": asdict(settings), **chosen, "recordings": recordings}


def write_demo_recording(
    root: Path,
    paths: Mapping[str, Path],
    seconds: float,
    rng: np.random.Generator,
    skeleton: Skeleton,
    writer: LayoutWriter,
    motion: DemoMotion = DEMO_MOTION,
) -> None:
    """Write one recording of `seconds` under `root` at its layout's `paths` (relative; a part left
    out is not written): its audio and transcript (`write_demo_speech`) and its motion (as `motion`
    says). `skeleton` is the demo skeleton."""
    plan, audio = write_demo_speech(root, paths, seconds, rng, writer)
    if "motion" in paths:
        frames = feature_frame_count(audio.shape[0], SAMPLE_RATE, FPS)
        drivers = speech_drivers(audio, SAMPLE_RATE, _frame_pitch(plan, frames), FPS)
        (root / paths["motion"]).parent.mkdir(parents=True, exist_ok=True)
        motion.write(gesture_motion(skeleton, drivers, FRAME_TIME, rng), root / paths["motion"])


def write_demo_speech(
    root: Path,
    paths: Mapping[str, Path],
    seconds: float,
    rng: np.random.Generator,
    writer: LayoutWriter,
) -> tuple[SpeechPlan, np.ndarray]:
    """Write the synthetic speech of one recording of `seconds` under `root`: its audio at
    `paths["audio"]` and, when `paths` has one and `writer` writes transcripts, its transcript at
    `paths["transcript"]` (in `writer`'s format); returns its plan and its `(samples,)` float audio
    at `SAMPLE_RATE` (e.g. to pair with motion of one's own)."""
    plan = plan_speech(seconds, rng)
    audio = synthesize_speech(plan, SAMPLE_RATE, rng)
    (root / paths["audio"]).parent.mkdir(parents=True, exist_ok=True)
    _write_wav(root / paths["audio"], audio)
    if "transcript" in paths and writer.transcript is not None:
        (root / paths["transcript"]).parent.mkdir(parents=True, exist_ok=True)
        writer.transcript(root / paths["transcript"], plan.words, audio.shape[0] / SAMPLE_RATE)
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


def _is_complete(root: Path, settings: DemoSettings, layout: str, motion: DemoMotion) -> bool:
    """True when `root/demo.json` is the manifest of `settings`, `layout`, `motion` and DEMO_VERSION
    and every file it implies exists."""
    try:
        manifest = json.loads((root / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    if manifest != _manifest(settings, layout, motion):
        return False
    writer = layout_writer(layout)
    return all(
        (root / path).is_file()
        for split, names in manifest["recordings"].items()
        for name in names
        for path in writer.paths(split, name).values()
    )


def _move_into_place(
    partial: Path, root: Path, settings: DemoSettings, layout: str, motion: DemoMotion
) -> None:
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
        if not _is_complete(root, settings, layout, motion):
            raise


def _describe(settings: DemoSettings) -> str:
    return ", ".join(f"{key}={value}" for key, value in asdict(settings).items())
