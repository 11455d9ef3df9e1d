"""The GENEA 2022 objective metrics on joint-position arrays, as the organisers' numerical
evaluation computes them (docs/evaluation.md, 'How the metrics are computed').

Every function takes positions `(frames, joints, 3)` in cm (any float dtype) at `fps` frames per
second: jerk and acceleration (`per_joint_jerk`, `per_joint_acceleration`), the speed histograms
(`condition_histogram`) and their `hellinger_distance`, global and per-file CCA (`cca_score`);
`condition_metrics` gives them all for one condition against natural motion.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
from scipy import stats
from sklearn.cross_decomposition import CCA
from threadpoolctl import threadpool_limits

from gesture.errors import InputError

log = logging.getLogger(__name__)

HELLINGER_MODES = ("joints", "genea_official")


@dataclass(frozen=True)
class MetricSettings:
    """Parameters of the metrics; their values live in `conf/evaluate.yaml` (`metrics:`).

    fps: frames per second of the positions (the finite differences are scaled by it).
    bin_width, max_speed: speed-histogram bins, cm/s (GENEA: 0.05 and 49).
    hellinger_mode: `joints` (group coordinates by real joint) or `genea_official`.
    official_drop_columns: flattened columns the official mode drops first (GENEA: 8).
    constant_std: a column whose std is at or below this is constant and left out of CCA.
    cca_max_iter: iteration cap of sklearn's CCA.
    cca_blas_threads: BLAS threads while fitting CCA, or None for the library default (which
        oversubscribes shared cores).
    """

    fps: float
    bin_width: float
    max_speed: float
    hellinger_mode: str
    official_drop_columns: int
    constant_std: float
    cca_max_iter: int
    cca_blas_threads: int | None

    def __post_init__(self) -> None:
        if self.hellinger_mode not in HELLINGER_MODES:
            raise InputError(f"hellinger_mode must be one of {HELLINGER_MODES}, got {self.hellinger_mode!r}")
        if self.fps <= 0 or self.bin_width <= 0 or self.max_speed <= 0:
            raise InputError(
                "fps, bin_width and max_speed must be positive, "
                f"got {self.fps}, {self.bin_width}, {self.max_speed}"
            )


def derivative_norms(positions: np.ndarray, order: int, fps: float) -> np.ndarray:
    """Norm of the `order`-th finite difference of each joint, scaled by fps**order.

    positions: `(frames, joints, 3)` cm. Returns `(frames - order, joints)` in cm/s**order.
    """
    return np.linalg.norm(np.diff(positions, n=order, axis=0), axis=-1) * fps**order


def per_joint_jerk(positions: np.ndarray, fps: float) -> np.ndarray:
    """Average jerk of each joint: `(frames, joints, 3)` cm -> `(joints,)` cm/s^3."""
    return derivative_norms(positions, 3, fps).mean(axis=0)


def per_joint_acceleration(positions: np.ndarray, fps: float) -> np.ndarray:
    """Average acceleration of each joint: `(frames, joints, 3)` cm -> `(joints,)` cm/s^2."""
    return derivative_norms(positions, 2, fps).mean(axis=0)


def mean_std_over_files(per_joint_values: list[np.ndarray]) -> tuple[float, float]:
    """Each file's value is the mean over its joints; returns (mean, population std) over files."""
    per_file = np.array([values.mean() for values in per_joint_values])
    return float(per_file.mean()), float(per_file.std())


def joint_speeds(positions: np.ndarray, fps: float) -> np.ndarray:
    """Speed of each real joint: `(frames, joints, 3)` cm -> `(frames - 1, joints)` cm/s."""
    return derivative_norms(positions, 1, fps)


def official_group_speeds(positions: np.ndarray, fps: float, drop_columns: int) -> np.ndarray:
    """Speeds as the official histogram script forms them.

    Flattens `(frames, joints, 3)` to `(frames, 3 * joints)`, drops the first `drop_columns`
    columns, groups the rest by 3 (a trailing incomplete group is ignored) and returns the norm
    of each group's 1st difference times fps: `(frames - 1, groups)` cm/s.
    """
    flat = positions.reshape(positions.shape[0], -1)[:, drop_columns:]
    groups = flat.shape[1] // 3
    grouped = flat[:, : 3 * groups].reshape(flat.shape[0], groups, 3)
    return derivative_norms(grouped, 1, fps)


def speed_bin_edges(bin_width: float, max_speed: float) -> np.ndarray:
    """Edges `(bins + 1,)` of equal bins of `bin_width` from 0 to `max_speed` (cm/s)."""
    bins = round(max_speed / bin_width)
    if not np.isclose(bins * bin_width, max_speed, rtol=1e-9, atol=0.0):
        raise InputError(f"max_speed {max_speed} is not a whole number of bins of width {bin_width}")
    return np.linspace(0.0, max_speed, bins + 1)


def speed_histogram(speeds: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Counts `(bins,)` of all speeds (any shape, cm/s) per bin; speeds above the last edge are dropped."""
    counts, _ = np.histogram(speeds.ravel(), bins=edges)
    return counts.astype(np.float64)


def condition_histogram(files: list[np.ndarray], settings: MetricSettings) -> np.ndarray:
    """Speed counts `(bins,)` summed over joints and files of one condition, in the configured mode."""
    edges = speed_bin_edges(settings.bin_width, settings.max_speed)
    total = np.zeros(edges.size - 1)
    for positions in files:
        if settings.hellinger_mode == "genea_official":
            speeds = official_group_speeds(positions, settings.fps, settings.official_drop_columns)
        else:
            speeds = joint_speeds(positions, settings.fps)
        total += speed_histogram(speeds, edges)
    return total


def normalise_histogram(counts: np.ndarray, name: str) -> np.ndarray:
    """Counts `(bins,)` -> frequencies summing to 1; ValueError naming `name` when all counts are 0."""
    total = counts.sum()
    if total <= 0:
        raise InputError(f"{name}: no speed falls inside the histogram range, so it cannot be normalised")
    return counts / total


def hellinger_distance(p: np.ndarray, q: np.ndarray) -> float:
    """H = sqrt(1 - sum(sqrt(p * q))) of two normalised histograms of the same shape; in [0, 1]."""
    if p.shape != q.shape:
        raise InputError(f"histograms differ in shape: {p.shape} vs {q.shape}")
    overlap = float(np.sum(np.sqrt(p * q)))
    # Rounding can push the overlap of identical histograms a hair above 1.
    return float(np.sqrt(max(0.0, 1.0 - overlap)))


def non_constant_columns(flat: np.ndarray, constant_std: float) -> np.ndarray:
    """`(frames, dims)` -> `(frames, kept)`: the columns whose std exceeds `constant_std`."""
    return flat[:, flat.std(axis=0) > constant_std]


def cca_score(first: np.ndarray, second: np.ndarray, settings: MetricSettings) -> float:
    """Pearson r of the first canonical pair of two `(frames, joints, 3)` arrays of equal length.

    Constant columns are dropped first; NaN when either side has none left (a static motion
    has no canonical direction).
    """
    if first.shape[0] != second.shape[0]:
        raise InputError(f"CCA needs equal frame counts, got {first.shape[0]} and {second.shape[0]}")
    x = non_constant_columns(first.reshape(first.shape[0], -1), settings.constant_std)
    y = non_constant_columns(second.reshape(second.shape[0], -1), settings.constant_std)
    if x.shape[1] == 0 or y.shape[1] == 0:
        return float("nan")
    model = CCA(n_components=1, max_iter=settings.cca_max_iter)
    with threadpool_limits(limits=settings.cca_blas_threads, user_api="blas"):
        x_scores, y_scores = model.fit(x, y).transform(x, y)
    return float(stats.pearsonr(x_scores[:, 0], y_scores[:, 0]).statistic)


def pair_by_name(
    generated: dict[str, np.ndarray], natural: dict[str, np.ndarray], sources: dict[str, str] | None = None
) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """Pair generated and natural files by name, each pair cut to the shorter length.

    Both maps are name -> `(frames, joints, 3)`; `sources` (name -> file path) words the error.
    Returns `(name, generated, natural)` sorted by name; InputError naming the first generated
    file without a natural partner.
    """
    missing = sorted(set(generated) - set(natural))
    if missing:
        label = (sources or {}).get(missing[0], missing[0])
        raise InputError(
            f"{label}: generated file has no natural file of the same name "
            f"({len(missing)} unpaired: {', '.join(missing[:5])})"
        )
    unmatched = len(set(natural) - set(generated))
    if unmatched:
        log.info("%d natural file(s) have no generated partner and are left out of CCA", unmatched)
    pairs = []
    for name in sorted(generated):
        frames = min(generated[name].shape[0], natural[name].shape[0])
        pairs.append((name, generated[name][:frames], natural[name][:frames]))
    return pairs


def global_cca(pairs: list[tuple[str, np.ndarray, np.ndarray]], settings: MetricSettings) -> float:
    """CCA score of all pairs' frames concatenated (pairs from `pair_by_name`)."""
    generated = np.concatenate([g for _, g, _ in pairs], axis=0)
    natural = np.concatenate([n for _, _, n in pairs], axis=0)
    return cca_score(generated, natural, settings)


def per_file_cca(
    pairs: list[tuple[str, np.ndarray, np.ndarray]], settings: MetricSettings
) -> dict[str, float]:
    """CCA score of each pair on its own: name -> r (NaN for a pair with a static side)."""
    return {name: cca_score(g, n, settings) for name, g, n in pairs}


def condition_metrics(
    generated: dict[str, np.ndarray],
    natural: dict[str, np.ndarray],
    natural_histogram: np.ndarray,
    settings: MetricSettings,
    name: str,
    sources: dict[str, str] | None = None,
) -> dict:
    """All array metrics of one condition against natural motion.

    generated, natural: name -> `(frames, joints, 3)` cm. natural_histogram: normalised `(bins,)`
    from `condition_histogram` on the natural files; sources: name -> file path for errors.
    Returns a JSON-ready dict: jerk and acceleration mean/std (over files) and per joint, the
    normalised speed histogram, Hellinger distance, global CCA and per-file CCA (mean, std over
    the files where it is defined).
    """
    files = [generated[key] for key in sorted(generated)]
    jerks = [per_joint_jerk(p, settings.fps) for p in files]
    accelerations = [per_joint_acceleration(p, settings.fps) for p in files]
    jerk_mean, jerk_std = mean_std_over_files(jerks)
    acc_mean, acc_std = mean_std_over_files(accelerations)
    histogram = normalise_histogram(condition_histogram(files, settings), name)
    pairs = pair_by_name(generated, natural, sources)
    per_file = per_file_cca(pairs, settings)
    defined = np.array([r for r in per_file.values() if np.isfinite(r)])
    if defined.size < len(per_file):
        log.warning("%s: per-file CCA undefined for %d static file(s)", name, len(per_file) - defined.size)
    return {
        "files": len(files),
        "frames": int(sum(p.shape[0] for p in files)),
        "jerk_mean": jerk_mean,
        "jerk_std": jerk_std,
        "acceleration_mean": acc_mean,
        "acceleration_std": acc_std,
        "jerk_per_joint": np.mean(jerks, axis=0).tolist(),
        "acceleration_per_joint": np.mean(accelerations, axis=0).tolist(),
        "speed_histogram": histogram.tolist(),
        "hellinger": hellinger_distance(histogram, natural_histogram),
        "global_cca": global_cca(pairs, settings),
        "cca_per_file": per_file,
        "cca_per_file_mean": float(defined.mean()) if defined.size else float("nan"),
        "cca_per_file_std": float(defined.std()) if defined.size else float("nan"),
    }
