"""Motion chunks and the Fréchet distance between two sets of samples, as GENEA 2022's FGD takes them.

`make_chunks`: per file, `chunk_length` frames at the organisers' starts (`chunk_starts`), each
column normalised by a fixed mean and std (`fgd_normalisation`), float32. `raw_fgd`: the Fréchet
distance between the flattened chunks of generated and natural motion.
`frechet_distance_of_samples`: pytorch-fid's d^2 = |mu_a - mu_b|^2 + tr(C_a) + tr(C_b)
- 2 tr((C_a C_b)^(1/2)), computed exactly without forming a `(dims, dims)` matrix; a negative result
within `ROUNDING_TOLERANCE` is reported as 0 (docs/internals.md, 'The Fréchet distance').
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gesture.errors import InputError

log = logging.getLogger(__name__)

TRUE_FK = "fk"
# Relative to tr(C_a) + tr(C_b): negative distances this small are rounding and reported as 0.
ROUNDING_TOLERANCE = 1e-6


@dataclass(frozen=True)
class ChunkSettings:
    """How motion is cut into FGD chunks; values in conf/evaluate.yaml (`raw_fgd:`, `fgd:`).

    chunk_lengths: frames per chunk (GENEA 2022: 30, 60, 90), one FGD value each. chunk_stride:
    step between chunk starts as a fraction of the chunk length (0.5 gives the organisers' n // 2).
    std_floor: smallest std (cm) when chunks are normalised by natural motion's own statistics.
    """

    chunk_lengths: tuple[int, ...]
    chunk_stride: float
    std_floor: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "chunk_lengths", tuple(int(n) for n in self.chunk_lengths))
        if not self.chunk_lengths or min(self.chunk_lengths) < 4:
            raise InputError(f"chunk_lengths must be at least 4 frames each, got {self.chunk_lengths}")
        if not 0 < self.chunk_stride <= 1:
            raise InputError(
                f"chunk_stride is a fraction of the chunk length in (0, 1], got {self.chunk_stride}"
            )

    def stride(self, chunk_length: int) -> int:
        """Frames between chunk starts: floor(chunk_length x chunk_stride), at least 1."""
        return max(1, int(chunk_length * self.chunk_stride))


def chunk_starts(frames: int, chunk_length: int, stride: int) -> range:
    """Start frames of the chunks of a `frames`-long file: `range(0, frames - chunk_length, stride)`.

    As in the organisers' code a chunk that would end exactly at the last frame is not taken, so a
    file of exactly `chunk_length` frames gives none and one of `chunk_length + 1` gives one.
    """
    return range(0, frames - chunk_length, stride)


def make_chunks(
    files: list[np.ndarray], chunk_length: int, stride: int, mean: np.ndarray, std: np.ndarray
) -> np.ndarray:
    """Normalised chunks `(chunks, chunk_length, dims)` float32 of `(frames, joints, 3)` cm files.

    Each file is flattened to `(frames, 3 * joints)` ([x0, y0, z0, x1, ...] per frame) and
    normalised as `(value - mean) / std` per column (`mean`, `std`: `(dims,)`) in float64, then
    cast to float32 as the organisers' tensors are.
    """
    dims = mean.shape[0]
    chunks = []
    for positions in files:
        flat = (positions.reshape(positions.shape[0], -1) - mean) / std
        chunks.extend(
            flat[start : start + chunk_length] for start in chunk_starts(len(flat), chunk_length, stride)
        )
    if not chunks:
        return np.zeros((0, chunk_length, dims), dtype=np.float32)
    return np.stack(chunks).astype(np.float32)


def require_chunks(chunks: np.ndarray, chunk_length: int, what: str) -> None:
    """InputError naming `what` when there are fewer than 2 chunks (no covariance can be formed)."""
    if chunks.shape[0] < 2:
        raise InputError(
            f"{what}: {chunks.shape[0]} chunk(s) of {chunk_length} frames; FGD needs at least 2 "
            f"(longer files, or smaller chunk_lengths)"
        )


def _row_space_factor(centred: np.ndarray) -> np.ndarray:
    """A matrix R with R^T R = X^T X for centred samples X `(n, dims)`: X itself, or its thin QR
    factor `(dims, dims)` when n > dims (fewer rows for the SVD, same singular values of X Y^T)."""
    if centred.shape[0] > centred.shape[1]:
        return np.linalg.qr(centred, mode="r")
    return centred


def frechet_distance_of_samples(samples_a: np.ndarray, samples_b: np.ndarray) -> float:
    """Fréchet distance between the Gaussians fitted to samples `(n_a, dims)` and `(n_b, dims)`.

    Means and `np.cov(rowvar=False)` covariances in float64; the trace of the matrix square root
    through the nuclear norm of the scaled cross product (module docstring). Exact; a negative
    result within rounding (`ROUNDING_TOLERANCE`) is clamped to 0, so identical sets give 0.
    """
    a = np.asarray(samples_a, dtype=np.float64)
    b = np.asarray(samples_b, dtype=np.float64)
    if a.shape[0] < 2 or b.shape[0] < 2 or a.shape[1] != b.shape[1]:
        raise InputError(f"Fréchet distance needs 2+ samples of equal width, got {a.shape} and {b.shape}")
    if not (np.isfinite(a).all() and np.isfinite(b).all()):
        raise InputError("Fréchet distance: a sample is not finite")
    mean_a, mean_b = a.mean(axis=0), b.mean(axis=0)
    centred_a, centred_b = a - mean_a, b - mean_b
    scale_a, scale_b = a.shape[0] - 1, b.shape[0] - 1
    trace_a = float(np.einsum("ij,ij->", centred_a, centred_a)) / scale_a
    trace_b = float(np.einsum("ij,ij->", centred_b, centred_b)) / scale_b
    cross = _row_space_factor(centred_a) @ _row_space_factor(centred_b).T
    # its singular values as square roots of the eigenvalues of the smaller Gram matrix (a symmetric
    # eigensolver costs less than an SVD; the clipped rounding is far below 1e-4)
    gram = cross @ cross.T if cross.shape[0] <= cross.shape[1] else cross.T @ cross
    singular_values = np.sqrt(np.clip(np.linalg.eigvalsh(gram), 0.0, None))
    cross_trace = float(singular_values.sum()) / np.sqrt(scale_a * scale_b)
    difference = mean_a - mean_b
    return clamp_rounding(
        float(difference @ difference) + trace_a + trace_b - 2.0 * cross_trace, trace_a + trace_b
    )


def clamp_rounding(distance: float, scale: float) -> float:
    """`distance`, or 0 when it is negative by at most `ROUNDING_TOLERANCE` x `scale` (the sum of the
    covariance traces); a larger negative value is kept and logged (it is not rounding)."""
    if distance >= 0.0:
        return distance
    if -distance <= ROUNDING_TOLERANCE * scale:
        return 0.0
    log.warning(
        "Fréchet distance %.6g is negative beyond rounding (traces %.6g); kept as computed", distance, scale
    )
    return distance


def raw_fgd(generated_chunks: np.ndarray, natural_chunks: np.ndarray) -> float:
    """Raw-data-space FGD: the Fréchet distance of flattened chunks `(n, chunk_length, dims)`."""
    return frechet_distance_of_samples(
        generated_chunks.reshape(generated_chunks.shape[0], -1),
        natural_chunks.reshape(natural_chunks.shape[0], -1),
    )


def raw_fgd_scores(
    generated: list[np.ndarray],
    natural: list[np.ndarray],
    settings: ChunkSettings,
    normalisation: Normalisation,
    what: str,
) -> dict[int, float | None]:
    """Raw-space FGD per chunk length between generated and natural `(frames, joints, 3)` cm files.

    A length at which either side has fewer than 2 chunks (files too short) gives None, logged.
    """
    scores: dict[int, float | None] = {}
    for length in settings.chunk_lengths:
        stride, mean, std = settings.stride(length), normalisation.mean, normalisation.std
        generated_chunks = make_chunks(generated, length, stride, mean, std)
        natural_chunks = make_chunks(natural, length, stride, mean, std)
        try:
            require_chunks(generated_chunks, length, what)
            require_chunks(natural_chunks, length, "natural motion")
        except InputError as error:
            log.warning("raw-space FGD at %d frames skipped: %s", length, error)
            scores[length] = None
            continue
        scores[length] = raw_fgd(generated_chunks, natural_chunks)
    return scores


@dataclass(frozen=True)
class Normalisation:
    """Per-column mean and std `(dims,)` float64 (cm) that FGD chunks are normalised by, and where
    they came from (`source`: the statistics file and tier, or natural motion's own)."""

    mean: np.ndarray
    std: np.ndarray
    source: str
    # the organisers' published statistics (`tier` names it), not natural motion's own
    tier: str | None = None


def published_normalisation(path: Path, joints: list[str]) -> Normalisation | None:
    """The tier of the organisers' statistics file whose joint list is `joints`, or None if none is.

    The file (`genea2022_eval_positions_mean_std.json`) holds per tier a `joint_order`, `mean` and
    `std` (3 per joint). InputError naming the file when it is unreadable or malformed.
    """
    try:
        tiers = json.loads(Path(path).read_text())
        for tier, entry in tiers.items():
            if isinstance(entry, dict) and entry.get("joint_order") == list(joints):
                mean, std = np.asarray(entry["mean"], float), np.asarray(entry["std"], float)
                if mean.shape != (3 * len(joints),) or std.shape != mean.shape or (std <= 0).any():
                    raise InputError(f"{path}: tier {tier!r} needs {3 * len(joints)} means and positive stds")
                return Normalisation(mean=mean, std=std, source=f"{path} ({tier})", tier=tier)
    except (OSError, json.JSONDecodeError, KeyError, TypeError, AttributeError) as error:
        raise InputError(f"{path}: not a readable FGD statistics file ({error})") from error
    return None


def natural_normalisation(natural: list[np.ndarray], std_floor: float, source: str) -> Normalisation:
    """Mean and std (floored at `std_floor` cm) per column of natural `(frames, joints, 3)` files."""
    flat = np.concatenate([p.reshape(p.shape[0], -1) for p in natural], axis=0)
    return Normalisation(mean=flat.mean(axis=0), std=np.maximum(flat.std(axis=0), std_floor), source=source)


def fgd_normalisation(
    statistics: Path | None, joints: list[str], natural: list[np.ndarray], std_floor: float, convention: str
) -> Normalisation:
    """The organisers' published statistics for `joints` when the positions are in their convention
    (`convention` not `fk`) and the file `statistics` has a tier with these joints; otherwise
    natural motion's own, with a warning saying why (such FGD values cannot be set beside published
    ones): `fk` positions (bones half as long as theirs), `fgd_statistics=null`, or no such tier.

    InputError naming the file when positions are in the organisers' convention and `statistics`
    names a file that does not exist (rather than silently normalising another way).
    """
    if convention == TRUE_FK:
        reason = "positions=fk; the published statistics are of the organisers' genea_official positions"
    elif statistics is None:
        reason = "fgd_statistics=null"
    elif not Path(statistics).is_file():
        raise InputError(
            f"fgd_statistics={statistics}: file not found; positions in the organisers' convention are "
            f"normalised by their published statistics (pass fgd_statistics=FILE, or fgd_statistics=null "
            f"for natural motion's own, then FGD cannot be set beside published numbers)"
        )
    else:
        found = published_normalisation(Path(statistics), joints)
        if found is not None:
            return found
        reason = f"{statistics} has no tier with these {len(joints)} joints"
    log.warning(
        "FGD normalised by natural motion's own mean/std (%s): not comparable with published FGD", reason
    )
    return natural_normalisation(natural, std_floor, f"natural motion's own mean/std ({reason})")
