"""One recording's files -> its cache entry: audio features and pose features at the dataset's fps,
checked against each other and against the transcript (each problem an InputError naming the file)."""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gesture.audio import extract_audio_features
from gesture.data.audio_sentences import words_from_pauses
from gesture.data.cache import CachedRecording
from gesture.data.layouts.recordings import Recording
from gesture.data.motion_timing import motion_at_fps
from gesture.data.transcripts import check_transcript_fits, read_transcript
from gesture.errors import InputError
from gesture.motion import read_bvh, to_pose_features

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class RecordingFeatures:
    """`RecordingFeatures(...)(recording, key)`: the recording's `CachedRecording`; picklable, so
    that worker processes can compute entries.

    fps: feature and motion frame rate; audio: `extract_audio_features` settings; pose_joints: the
    joints of the pose features; max_audio_shortfall_s: how much shorter than the motion the audio
    may be (seconds), and longer; word_tier: a TextGrid transcript's word tier (`read_transcript`);
    motion_fps_override: the rate of a BVH whose Frame Time does not fit its audio
    (`gesture.data.motion_timing`); pauses: the pause detector's settings, whose speech spans stand
    in for the words of a recording without a transcript (`gesture.data.audio_sentences`; None: it
    has no words); motion_rates: when a length error suggests `motion_fps_override`
    (`gesture.data.motion_timing.length_mismatch`).
    """

    fps: int
    audio: dict
    pose_joints: tuple[str, ...]
    max_audio_shortfall_s: float
    word_tier: str | None = None
    motion_fps_override: float | None = None
    pauses: dict | None = None
    motion_rates: dict | None = None

    def __call__(self, recording: Recording, key: str) -> CachedRecording:
        audio = extract_audio_features(recording.audio, fps=self.fps, **self.audio)
        if not np.isfinite(audio).all():
            raise InputError(f"{recording.audio}: audio features contain NaN or infinite values")
        duration_s = len(audio) / self.fps
        words: tuple = ()
        if recording.transcript is not None:
            words = tuple(read_transcript(recording.transcript, allow_empty=True, word_tier=self.word_tier))
            check_transcript_fits(
                words, duration_s, recording.transcript, tolerance_s=self.max_audio_shortfall_s
            )
        elif self.pauses is not None:
            words = words_from_pauses(recording.audio, self.pauses)
        poses = None
        if recording.motion is not None:
            poses = self._pose_features(recording.motion, recording.audio, duration_s)
            frames = min(len(poses), len(audio))
            if len(poses) != len(audio):
                log.info(
                    "%s: %d audio frames, %d motion frames in %s: both cropped to the %d they share",
                    recording.audio, len(audio), len(poses), recording.motion, frames,
                )  # fmt: skip
            audio, poses = audio[:frames], poses[:frames]
        return CachedRecording(name=recording.name, key=key, audio=audio, poses=poses, words=words)

    def _pose_features(self, bvh: Path, wav: Path, audio_s: float) -> np.ndarray:
        """(frames, 12 * joints) float32 pose features of the BVH file at `fps` (`motion_at_fps`:
        resampled when the file has another rate); `audio_s`: the length of its audio `wav`."""
        motion = read_bvh(bvh)
        try:
            motion.skeleton.indices(self.pose_joints)  # a skeleton mismatch says more than the lengths
        except InputError as error:
            raise _skeleton_mismatch(bvh, error) from None
        motion = motion_at_fps(
            motion, bvh, wav, self.fps, audio_s, self.max_audio_shortfall_s, self.motion_fps_override,
            self.motion_rates,
        )  # fmt: skip
        try:
            poses = to_pose_features(motion, joints=self.pose_joints)
        except (KeyError, InputError) as error:
            raise _skeleton_mismatch(bvh, error) from None
        if not np.isfinite(poses).all():
            raise InputError(f"{bvh}: motion contains NaN or infinite values")
        return poses


def _skeleton_mismatch(bvh: Path, error: Exception) -> InputError:
    """The refusal of a BVH whose skeleton lacks the pose joints (or their rotation channels)."""
    return InputError(f"{bvh}: {error} (skeleton mismatch: set data.pose_joints=...)")
