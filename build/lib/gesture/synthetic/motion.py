"""Demo motion driven by the demo audio: gestures that a model can learn to predict from speech.

`speech_drivers` gives per-frame drivers `(frames,)` in [0, 1] (`SpeechDrivers`: loudness, activity,
emphasis, onsets, pitch); `gesture_motion` turns them into joint rotations, a smooth and nearly
deterministic function of the drivers, plus a small random idle sway that the audio cannot explain
(docs/training.md, 'The demo dataset'). Angles are written for the left side; the right side mirrors
them (Y and Z rotations negated), as the skeleton mirrors x.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import gaussian_filter1d, shift

from gesture.motion.skeleton import Motion, Skeleton


@dataclass(frozen=True)
class SpeechDrivers:
    """Per-frame speech descriptors, each `(frames,)` float64 in [0, 1].

    loudness: frame RMS in dB mapped from `[floor_db, ceiling_db]`; activity: loudness smoothed over
    a phrase (speaking vs pausing); emphasis: loudness cubed and lightly smoothed (stressed
    syllables stand out); onset: rises of loudness; pitch: octaves above `pitch_floor_hz` of voiced
    frames (0 when unvoiced), lightly smoothed.
    """

    loudness: np.ndarray
    activity: np.ndarray
    emphasis: np.ndarray
    onset: np.ndarray
    pitch: np.ndarray


@dataclass(frozen=True)
class DriverSettings:
    """How the drivers are measured; times in seconds."""

    floor_db: float = -50.0
    ceiling_db: float = -12.0
    activity_sigma_s: float = 0.3
    emphasis_sigma_s: float = 0.06
    onset_scale: float = 0.12  # loudness rise per frame that counts as a full onset
    pitch_floor_hz: float = 90.0
    pitch_octaves: float = 1.3


@dataclass(frozen=True)
class SwaySettings:
    """Idle sway: smoothed noise of `sigma_s` seconds, amplitudes in degrees, weighted by pausing."""

    sigma_s: float = 1.2
    speaking_weight: float = 0.35
    spine_bend_deg: float = 1.2
    spine_twist_deg: float = 2.0
    neck_turn_deg: float = 2.5
    head_tilt_deg: float = 2.0
    arm_deg: float = 2.5


def speech_drivers(
    audio: np.ndarray,
    sample_rate: int,
    f0_hz: np.ndarray,
    fps: int,
    settings: DriverSettings = DriverSettings(),
) -> SpeechDrivers:
    """Drivers for `len(f0_hz)` frames; frame k is centred on time k / fps.

    audio: `(samples,)` float mono at `sample_rate`; f0_hz: `(frames,)` pitch in Hz, 0 where unvoiced.
    Loudness is the RMS over the two motion-frame hops around each frame centre.
    """
    frames = f0_hz.shape[0]
    hop = sample_rate / fps
    energy = np.concatenate([[0.0], np.cumsum(np.asarray(audio, dtype=np.float64) ** 2)])
    centres = np.arange(frames) * hop
    lo = np.clip(np.round(centres - hop).astype(np.int64), 0, audio.size)
    hi = np.clip(np.round(centres + hop).astype(np.int64), 0, audio.size)
    rms = np.sqrt((energy[hi] - energy[lo]) / (2.0 * hop))
    decibels = 20.0 * np.log10(rms + 1e-9)
    loudness = np.clip((decibels - settings.floor_db) / (settings.ceiling_db - settings.floor_db), 0.0, 1.0)
    rise = np.diff(gaussian_filter1d(loudness, 1.5), prepend=loudness[0])
    octaves = np.log2(np.maximum(f0_hz, 1e-3) / settings.pitch_floor_hz) / settings.pitch_octaves
    pitch = np.where(f0_hz > 0, np.clip(octaves, 0.0, 1.0), 0.0)
    return SpeechDrivers(
        loudness=loudness,
        activity=gaussian_filter1d(loudness, settings.activity_sigma_s * fps),
        emphasis=gaussian_filter1d(loudness**3, settings.emphasis_sigma_s * fps),
        onset=np.clip(gaussian_filter1d(np.maximum(rise, 0.0), 2.0) / settings.onset_scale, 0.0, 1.0),
        pitch=gaussian_filter1d(pitch, 2.0),
    )


def gesture_motion(
    skeleton: Skeleton,
    drivers: SpeechDrivers,
    frame_time: float,
    rng: np.random.Generator,
    sway: SwaySettings = SwaySettings(),
) -> Motion:
    """The motion for the drivers on `skeleton` (a demo skeleton: GENEA names, 6 channels per joint).

    Position channels hold the joint offsets (`body_world` stays at the origin); rotations are
    degrees. Returns a Motion of `len(drivers.loudness)` frames.
    """
    frames = drivers.loudness.shape[0]
    fps = 1.0 / frame_time
    values = np.zeros((frames, skeleton.num_channels), dtype=np.float64)
    for joint in range(skeleton.num_joints):
        columns, axes = skeleton.position_columns(joint)
        values[:, columns] = skeleton.offsets[joint][axes]
    pausing = sway.speaking_weight + (1.0 - sway.speaking_weight) * (1.0 - drivers.activity)

    def noise(amplitude: float) -> np.ndarray:
        return amplitude * pausing * _smooth_noise(frames, sway.sigma_s * fps, rng)

    rotations = _centre_rotations(drivers)
    _add(rotations, "b_spine0", "Z", noise(sway.spine_bend_deg))
    _add(rotations, "b_spine0", "Y", noise(sway.spine_twist_deg))
    _add(rotations, "b_neck0", "Y", noise(sway.neck_turn_deg))
    _add(rotations, "b_head", "Z", noise(sway.head_tilt_deg))
    right = _arm_rotations("r", drivers.activity, drivers.emphasis, drivers.onset, drivers.pitch, gain=1.0)
    late = _delayed(drivers, frames=3)
    accents = late.emphasis * (0.4 + late.pitch)
    left = _arm_rotations("l", late.activity, accents, late.onset, late.pitch, gain=0.65)
    for side in (right, left):
        for (joint, axis), angles in side.items():
            _add(rotations, joint, axis, angles)
    _add(rotations, "b_r_arm", "Z", -noise(sway.arm_deg))
    _add(rotations, "b_l_arm", "Z", noise(sway.arm_deg))
    for (name, axis), angles in rotations.items():
        joint = skeleton.index(name)
        columns, order = skeleton.rotation_columns(joint)
        values[:, columns[order.index(axis)]] = angles
    return Motion(skeleton=skeleton, frame_time=frame_time, values=values)


def _centre_rotations(drivers: SpeechDrivers) -> dict[tuple[str, str], np.ndarray]:
    """Spine, neck, head and jaw angles (degrees) from the drivers."""
    d = drivers
    return {
        ("b_spine1", "X"): 2.5 * d.activity,
        ("b_spine2", "X"): 1.0 - 3.5 * d.pitch,
        ("b_spine3", "X"): -2.0 * d.pitch,
        ("b_spine2", "Y"): -3.0 * d.emphasis,  # turns a little towards the (dominant) right arm
        ("b_neck0", "X"): 3.0 + 7.0 * d.onset - 3.0 * d.pitch,
        ("b_head", "X"): 4.0 * d.onset + 2.0 * d.emphasis,
        ("b_head", "Y"): 5.0 * (d.pitch - 0.4) * d.activity,
        ("b_jaw", "X"): 3.0 + 12.0 * gaussian_filter1d(d.loudness, 1.0),
    }


# Finger curl at rest (degrees, proximal segment) and the share each segment takes of it.
_FINGER_REST_CURL = {"index": 6.0, "middle": 9.0, "ring": 12.0, "pinky": 15.0}
_SEGMENT_SHARE = (1.0, 1.2, 0.8)


def _arm_rotations(
    side: str,
    activity: np.ndarray,
    emphasis: np.ndarray,
    onset: np.ndarray,
    pitch: np.ndarray,
    gain: float,
) -> dict[tuple[str, str], np.ndarray]:
    """Shoulder, arm, forearm, wrist and finger angles (degrees) of one side (`"l"` or `"r"`).

    Written for the left side: Z lowers the arm (-80 hangs it down), negative Y swings it forward and
    bends the elbow; the right side gets Y and Z negated.
    """
    mirror = 1.0 if side == "l" else -1.0
    curl = gain * (14.0 * activity + 8.0 * emphasis)
    left_angles: dict[tuple[str, str], np.ndarray] = {
        ("shoulder", "Z"): gain * (3.0 * activity + 2.0 * emphasis),
        ("arm", "Z"): -80.0 + gain * (22.0 * activity + 10.0 * emphasis),
        ("arm", "Y"): -6.0 - gain * (28.0 * activity + 12.0 * emphasis),
        ("arm", "X"): gain * 8.0 * pitch,
        ("forearm", "Y"): -18.0 - gain * (50.0 * activity + 22.0 * emphasis),
        ("wrist_twist", "X"): 10.0 - gain * 25.0 * pitch,
        ("wrist", "Z"): -8.0 - gain * 12.0 * onset + 8.0 * pitch,
        ("wrist", "Y"): gain * 6.0 * emphasis,
        ("thumb1", "Y"): 6.0 + 8.0 * gain * activity,
        ("thumb2", "Z"): -(5.0 + 10.0 * gain * activity),
    }
    for finger, rest in _FINGER_REST_CURL.items():
        for segment, share in enumerate(_SEGMENT_SHARE, start=1):
            left_angles[(f"{finger}{segment}", "Z")] = -share * (rest + curl)
    return {
        (f"b_{side}_{joint}", axis): angles * (mirror if axis in "YZ" else 1.0)
        for (joint, axis), angles in left_angles.items()
    }


def _delayed(drivers: SpeechDrivers, frames: int) -> SpeechDrivers:
    """The drivers `frames` later (edge values repeated), for the left arm's slower reaction."""
    fields = ("loudness", "activity", "emphasis", "onset", "pitch")
    return SpeechDrivers(*(shift(getattr(drivers, name), frames, mode="nearest") for name in fields))


def _smooth_noise(frames: int, sigma_frames: float, rng: np.random.Generator) -> np.ndarray:
    """`(frames,)` slow random wave of unit standard deviation (Gaussian-smoothed white noise)."""
    wave = gaussian_filter1d(rng.standard_normal(frames), sigma_frames, mode="wrap")
    return wave / (wave.std() + 1e-12)


def _add(rotations: dict[tuple[str, str], np.ndarray], joint: str, axis: str, angles: np.ndarray) -> None:
    """Add `angles` to the (joint, axis) entry of `rotations`, creating it when absent."""
    key = (joint, axis)
    rotations[key] = rotations.get(key, 0.0) + angles
