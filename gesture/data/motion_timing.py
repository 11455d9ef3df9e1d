"""A recording's motion at the pipeline's frame rate, its length checked against its audio.

`motion_at_fps` takes a BVH's motion, its frame rate from the Frame Time (`gesture.motion.resample.file_fps`),
checks that the motion lasts as long as the audio (within `max_audio_shortfall_s`) and resamples it
to the pipeline's rate when the rates differ (`gesture.motion.resample.resample_motion`, one log
line per file). A Frame Time that is plainly wrong for its file (BEAT has files that claim 24 fps
for 120 fps data) shows as a motion several times longer or shorter than its audio: that is an
InputError naming both files, the rate the Frame Time claims and the rate the audio implies, unless
`motion_fps_override` is set and the motion at that rate fits the audio (then it is read at that
rate, logged).
"""

from __future__ import annotations

import logging
from pathlib import Path

from gesture.errors import InputError
from gesture.motion import Motion
from gesture.motion.resample import file_fps, resample_motion, same_rate

log = logging.getLogger(__name__)


def motion_at_fps(
    motion: Motion,
    bvh: Path,
    wav: Path,
    fps: int,
    audio_s: float,
    max_audio_shortfall_s: float,
    motion_fps_override: float | None = None,
    motion_rates: dict | None = None,
) -> Motion:
    """`motion`, read from `bvh`, at `fps` frames per second (itself, untouched, when it is already
    at that rate). `audio_s`: the length of its audio `wav`, seconds. InputError naming both files
    when the motion's length differs from the audio's by more than `max_audio_shortfall_s` (at the
    Frame Time's rate, and at `motion_fps_override` when that is set); `motion_rates`: when that
    error suggests an override (`length_mismatch`)."""
    claimed = file_fps(motion.frame_time)
    source = claimed
    if not _fits(motion.num_frames / claimed, audio_s, max_audio_shortfall_s):
        if motion_fps_override is None or not _fits(
            motion.num_frames / motion_fps_override, audio_s, max_audio_shortfall_s
        ):
            raise length_mismatch(
                bvh, wav, motion.num_frames, claimed, audio_s, max_audio_shortfall_s, motion_rates
            )
        source = float(motion_fps_override)
        log.info(
            "%s: Frame Time says %.2f fps, which does not fit its audio; read at data.motion_fps_override=%g",
            bvh,
            claimed,
            source,
        )
    if same_rate(source, fps) and source == claimed:
        return motion
    log.info("%s: motion resampled from %g to %d fps", bvh, source, fps)
    return resample_motion(motion, fps, source)


def _fits(motion_s: float, audio_s: float, max_audio_shortfall_s: float) -> bool:
    """Whether motion and audio lengths (seconds) differ by at most `max_audio_shortfall_s`."""
    return abs(motion_s - audio_s) <= max_audio_shortfall_s


def length_mismatch(
    bvh: Path,
    wav: Path,
    frames: int,
    claimed_fps: float,
    audio_s: float,
    max_audio_shortfall_s: float,
    motion_rates: dict | None = None,
) -> InputError:
    """The one-line refusal of a motion whose length does not fit its audio's. It suggests
    `data.motion_fps_override` only when the rate the audio implies is near one of
    `motion_rates["common"]` (within the relative `tolerance`) and differs from the Frame Time's by
    at least `min_ratio`, a wrong Frame Time; otherwise (a WAV cut or padded, or no `motion_rates`)
    it asks whether the file is the right one."""
    motion_s = frames / claimed_fps
    relation = "shorter" if audio_s < motion_s else "longer"
    implied = frames / audio_s if audio_s > 0 else float("inf")
    head = (
        f"{wav}: audio is {abs(motion_s - audio_s):.2f} s {relation} than the motion in {bvh} (more than "
        f"data.max_audio_shortfall_s={max_audio_shortfall_s}); is it the right file?"
    )
    rate = _common_rate(implied, claimed_fps, motion_rates)
    if rate is None:
        return InputError(
            f"{head} Audio and motion lengths differ by {abs(motion_s - audio_s):.2f} s "
            f"(audio {audio_s:.2f} s, motion {motion_s:.2f} s at the Frame Time's {claimed_fps:.2f} fps)"
        )
    return InputError(
        f"{head} The BVH's Frame Time "
        f"says {claimed_fps:.2f} fps ({frames} frames, {motion_s:.2f} s), its audio's length implies "
        f"{implied:.2f} fps: if the Frame Time is wrong, set data.motion_fps_override={rate:g}"
    )


def _common_rate(implied: float, claimed: float, motion_rates: dict | None) -> float | None:
    """The common mocap rate that `implied` is near, when it is far from `claimed`; else None."""
    if not motion_rates or not 0 < implied < float("inf"):
        return None
    if max(implied, claimed) / min(implied, claimed) < motion_rates["min_ratio"]:
        return None
    for rate in motion_rates["common"]:
        if abs(implied - rate) <= motion_rates["tolerance"] * rate:
            return rate
    return None
