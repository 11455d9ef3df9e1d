"""One recording's files -> its cache entry: audio features and pose features at the dataset's fps,
checked against each other and against the transcript (each problem an InputError naming the file)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gesture.audio import extract_audio_features
from gesture.data.cache import CachedRecording
from gesture.data.genea import Recording
from gesture.data.transcripts import check_transcript_fits, read_transcript
from gesture.errors import InputError
from gesture.motion import read_bvh, to_pose_features


@dataclass(frozen=True)
class RecordingFeatures:
    """`RecordingFeatures(...)(recording, key)`: the recording's `CachedRecording`; picklable, so
    that worker processes can compute entries.

    fps: feature and motion frame rate; audio: `extract_audio_features` settings; pose_joints: the
    joints of the pose features; max_audio_shortfall_s: how much shorter than the motion the audio
    may be (seconds).
    """

    fps: int
    audio: dict
    pose_joints: tuple[str, ...]
    max_audio_shortfall_s: float

    def __call__(self, recording: Recording, key: str) -> CachedRecording:
        audio = extract_audio_features(recording.wav, fps=self.fps, **self.audio)
        if not np.isfinite(audio).all():
            raise InputError(f"{recording.wav}: audio features contain NaN or infinite values")
        duration_s = len(audio) / self.fps
        words: tuple = ()
        if recording.tsv is not None:
            words = tuple(read_transcript(recording.tsv, allow_empty=True))
            check_transcript_fits(words, duration_s, recording.tsv, tolerance_s=self.max_audio_shortfall_s)
        poses = None
        if recording.bvh is not None:
            poses = self._pose_features(recording.bvh)
            shortfall = (len(poses) - len(audio)) / self.fps
            if shortfall > self.max_audio_shortfall_s:
                raise InputError(
                    f"{recording.wav}: audio is {shortfall:.2f} s shorter than the motion in {recording.bvh} "
                    f"(more than data.max_audio_shortfall_s={self.max_audio_shortfall_s}); is it the right file?"
                )
            frames = min(len(poses), len(audio))
            audio, poses = audio[:frames], poses[:frames]
        return CachedRecording(name=recording.name, key=key, audio=audio, poses=poses, words=words)

    def _pose_features(self, bvh: Path) -> np.ndarray:
        """(frames, 12 * joints) float32 pose features of the BVH file."""
        motion = read_bvh(bvh)
        if abs(motion.frame_time * self.fps - 1.0) > 1e-3:
            raise InputError(
                f"{bvh}: {motion.fps:.2f} fps, but the pipeline runs at data.fps={self.fps}; "
                f"resample the BVH to {self.fps} fps first"
            )
        try:
            poses = to_pose_features(motion, joints=self.pose_joints)
        except (KeyError, InputError) as error:
            raise InputError(f"{bvh}: {error} (skeleton mismatch: set data.pose_joints=...)") from None
        if not np.isfinite(poses).all():
            raise InputError(f"{bvh}: motion contains NaN or infinite values")
        return poses
