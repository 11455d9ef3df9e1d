"""The GENEA 2022 objective metrics on synthetic position arrays with known answers."""

from __future__ import annotations

import numpy as np
import pytest
from hydra.utils import instantiate

from gesture.config import compose_config
from gesture.evaluation import metrics as m

FPS = 30.0


@pytest.fixture(scope="module")
def settings() -> m.MetricSettings:
    """The metric settings of the real conf/evaluate.yaml."""
    return instantiate(compose_config("evaluate", ["natural=unused"]).metrics)


def sine_motion(
    frames: int, joints: int, amplitude: float, frequency: float, phase: float = 0.0
) -> np.ndarray:
    """Every joint moves along x as amplitude * sin(2 pi f t + phase); (frames, joints, 3) cm."""
    t = np.arange(frames) / FPS
    positions = np.zeros((frames, joints, 3))
    positions[:, :, 0] = amplitude * np.sin(2 * np.pi * frequency * t + phase)[:, None]
    positions[:, :, 1] = np.arange(joints) * 10.0
    return positions


def circle_motion(frames: int, radius: float, frequency: float, phase: float = 0.0) -> np.ndarray:
    """One joint on a circle of `radius` cm at `frequency` Hz in the x-y plane: (frames, 1, 3)."""
    angle = 2 * np.pi * frequency * np.arange(frames) / FPS + phase
    return np.stack([radius * np.cos(angle), radius * np.sin(angle), np.zeros(frames)], axis=-1)[:, None, :]


def random_motion(rng: np.random.Generator, frames: int, joints: int, scale: float = 0.3) -> np.ndarray:
    return np.cumsum(rng.normal(scale=scale, size=(frames, joints, 3)), axis=0)


def test_constant_motion_has_zero_jerk_and_acceleration():
    positions = np.broadcast_to(np.array([1.0, 90.0, -3.0]), (50, 4, 3))
    assert np.all(m.per_joint_jerk(positions, FPS) == 0)
    assert np.all(m.per_joint_acceleration(positions, FPS) == 0)


def test_uniform_motion_has_zero_acceleration_but_a_speed():
    t = np.arange(40)[:, None, None]
    positions = np.ones((40, 2, 3)) * t * np.array([3.0, 4.0, 0.0])
    assert np.allclose(m.per_joint_acceleration(positions, FPS), 0)
    assert np.allclose(m.joint_speeds(positions, FPS), 5.0 * FPS)


@pytest.mark.parametrize("frequency", [0.5, 2.0, 6.0])
def test_circle_jerk_and_acceleration_match_the_discrete_closed_form(frequency):
    # For x_k = r exp(i w k), the n-th difference has modulus r (2 sin(w / 2))^n at every frame.
    radius = 12.0
    omega = 2 * np.pi * frequency / FPS
    positions = circle_motion(300, radius, frequency, phase=0.3)
    expected_jerk = radius * (2 * np.sin(omega / 2)) ** 3 * FPS**3
    expected_acc = radius * (2 * np.sin(omega / 2)) ** 2 * FPS**2
    assert m.per_joint_jerk(positions, FPS)[0] == pytest.approx(expected_jerk, rel=1e-9)
    assert m.per_joint_acceleration(positions, FPS)[0] == pytest.approx(expected_acc, rel=1e-9)


def test_sine_jerk_and_acceleration_within_one_percent_of_the_continuous_value():
    # A sin(2 pi f t): mean |x'''| = A (2 pi f)^3 * 2/pi, mean |x''| = A (2 pi f)^2 * 2/pi.
    # At f = 0.5 Hz and 30 fps the discretisation error is ~0.15 %, far below the 1 % tolerance;
    # 603 frames give 600 jerk samples, 10 whole periods.
    amplitude, frequency = 20.0, 0.5
    positions = sine_motion(603, 3, amplitude, frequency, phase=0.2)
    continuous_jerk = amplitude * (2 * np.pi * frequency) ** 3 * 2 / np.pi
    continuous_acc = amplitude * (2 * np.pi * frequency) ** 2 * 2 / np.pi
    assert np.allclose(m.per_joint_jerk(positions, FPS), continuous_jerk, rtol=0.01)
    assert np.allclose(m.per_joint_acceleration(positions[:602], FPS), continuous_acc, rtol=0.01)


def test_file_values_average_joints_then_mean_and_std_over_files():
    mean, std = m.mean_std_over_files([np.array([1.0, 3.0]), np.array([6.0, 6.0])])
    assert mean == pytest.approx(4.0)
    assert std == pytest.approx(2.0)


def test_histogram_drops_speeds_above_the_range(settings):
    edges = m.speed_bin_edges(settings.bin_width, settings.max_speed)
    assert edges.size - 1 == round(settings.max_speed / settings.bin_width)
    speeds = np.array([0.01, 10.0, 48.99, 49.5, 120.0, 1e4])
    counts = m.speed_histogram(speeds, edges)
    assert counts.sum() == 3
    assert counts[0] == 1 and counts[int(10.0 / settings.bin_width)] == 1


def test_hellinger_of_identical_and_disjoint_histograms():
    p = np.array([0.2, 0.3, 0.5, 0.0])
    assert m.hellinger_distance(p, p) == pytest.approx(0.0, abs=1e-7)
    assert m.hellinger_distance(np.array([1.0, 0, 0]), np.array([0, 0, 1.0])) == pytest.approx(1.0)
    q = np.array([0.5, 0.5])
    r = np.array([1.0, 0.0])
    assert m.hellinger_distance(q, r) == pytest.approx(np.sqrt(1 - np.sqrt(0.5)))


def test_empty_histogram_is_a_clear_error():
    with pytest.raises(ValueError, match="gen_dir"):
        m.normalise_histogram(np.zeros(5), "gen_dir")


def test_identical_sets_give_hellinger_zero_and_cca_one(settings):
    rng = np.random.default_rng(0)
    natural = {f"f{k}": random_motion(rng, 200 + 10 * k, 5) for k in range(3)}
    hist = m.normalise_histogram(m.condition_histogram(list(natural.values()), settings), "natural")
    result = m.condition_metrics(natural, natural, hist, settings, "natural")
    assert result["hellinger"] == pytest.approx(0.0, abs=1e-6)
    assert result["global_cca"] == pytest.approx(1.0, abs=1e-6)
    assert result["cca_per_file_mean"] == pytest.approx(1.0, abs=1e-6)
    assert result["files"] == 3 and len(result["jerk_per_joint"]) == 5


def test_mirrored_copy_keeps_jerk_acceleration_histogram_and_cca(settings):
    rng = np.random.default_rng(1)
    natural = {f"f{k}": random_motion(rng, 150, 4) for k in range(2)}
    mirrored = {name: p * np.array([-1.0, 1.0, 1.0]) for name, p in natural.items()}
    hist = m.normalise_histogram(m.condition_histogram(list(natural.values()), settings), "natural")
    reference = m.condition_metrics(natural, natural, hist, settings, "natural")
    result = m.condition_metrics(mirrored, natural, hist, settings, "mirrored")
    assert result["jerk_mean"] == pytest.approx(reference["jerk_mean"], rel=1e-12)
    assert result["acceleration_mean"] == pytest.approx(reference["acceleration_mean"], rel=1e-12)
    assert result["hellinger"] == pytest.approx(0.0, abs=1e-6)
    # x -> -x is linear, so the canonical correlation stays 1.
    assert result["global_cca"] == pytest.approx(1.0, abs=1e-6)


def test_time_shift_by_a_full_period_gives_cca_one_and_a_quarter_period_too(settings):
    # Circle motion at 1 Hz (30 frames a period). Shifted by 30 frames it repeats itself; shifted
    # by a quarter period it is the circle rotated by 90 degrees, still a linear map of the original.
    # Radius 5 cm keeps the speed (2 pi 5 = 31 cm/s) inside the histogram range.
    natural = {"a": circle_motion(300, 5.0, 1.0)}
    full = {"a": circle_motion(330, 5.0, 1.0)[30:]}
    quarter = {"a": circle_motion(300, 5.0, 1.0, phase=np.pi / 2)}
    hist = m.normalise_histogram(m.condition_histogram(list(natural.values()), settings), "natural")
    for shifted in (full, quarter):
        result = m.condition_metrics(shifted, natural, hist, settings, "shifted")
        assert result["global_cca"] == pytest.approx(1.0, abs=1e-6)
        assert result["hellinger"] == pytest.approx(0.0, abs=1e-6)


def test_independent_noise_scores_a_low_cca_and_a_high_hellinger(settings):
    rng = np.random.default_rng(2)
    # Speeds of about 7 cm/s against about 35 cm/s, both inside the 49 cm/s range.
    natural = {"a": 0.1 * rng.normal(size=(2000, 3, 3))}
    noise = {"a": 0.5 * rng.normal(size=(2000, 3, 3))}
    hist = m.normalise_histogram(m.condition_histogram(list(natural.values()), settings), "natural")
    result = m.condition_metrics(noise, natural, hist, settings, "noise")
    assert result["global_cca"] < 0.2
    assert result["hellinger"] > 0.5


def test_pairs_are_cut_to_the_shorter_file_and_unpaired_files_name_the_file():
    generated = {"a": np.zeros((10, 2, 3)), "b": np.zeros((30, 2, 3))}
    natural = {"a": np.zeros((20, 2, 3)), "b": np.zeros((25, 2, 3)), "c": np.zeros((5, 2, 3))}
    pairs = m.pair_by_name(generated, natural)
    assert [(name, g.shape[0], n.shape[0]) for name, g, n in pairs] == [("a", 10, 10), ("b", 25, 25)]
    with pytest.raises(ValueError, match=r"gen/zz\.npy.*no natural file"):
        m.pair_by_name({"zz": np.zeros((10, 2, 3))}, natural, {"zz": "gen/zz.npy"})


def test_cca_of_a_static_side_is_nan(settings):
    rng = np.random.default_rng(3)
    assert np.isnan(m.cca_score(np.zeros((50, 2, 3)), rng.normal(size=(50, 2, 3)), settings))


def test_official_hellinger_drops_the_first_eight_columns(settings):
    # All the motion sits in flattened columns 0-7 (joints 0, 1 and x, y of joint 2): the official
    # mode sees no motion at all, so any change there leaves its distance at 0; ours sees it.
    rng = np.random.default_rng(4)
    frames, joints = 300, 4
    natural = np.zeros((frames, joints * 3))
    natural[:, :8] = np.cumsum(rng.normal(scale=0.2, size=(frames, 8)), axis=0)
    generated = natural.copy()
    generated[:, :8] *= 5.0
    natural, generated = natural.reshape(frames, joints, 3), generated.reshape(frames, joints, 3)
    for mode, expect_zero in (("genea_official", True), ("joints", False)):
        chosen = m.MetricSettings(**{**settings.__dict__, "hellinger_mode": mode})
        p = m.normalise_histogram(m.condition_histogram([natural], chosen), "natural")
        q = m.normalise_histogram(m.condition_histogram([generated], chosen), "generated")
        distance = m.hellinger_distance(q, p)
        assert (distance == pytest.approx(0.0, abs=1e-9)) is expect_zero, mode


def test_official_grouping_straddles_joints_and_ignores_a_trailing_column(settings):
    # 4 joints = 12 columns; dropping 8 leaves columns 8-11: one group (8, 9, 10), column 11 ignored.
    positions = np.zeros((20, 4, 3))
    positions[:, 3, 2] = np.arange(20.0)  # column 11 moves
    speeds = m.official_group_speeds(positions, FPS, settings.official_drop_columns)
    assert speeds.shape == (19, 1) and np.all(speeds == 0)
    positions[:, 2, 2] = np.arange(20.0)  # column 8 (z of joint 2) moves, 1 cm a frame
    speeds = m.official_group_speeds(positions, FPS, settings.official_drop_columns)
    assert np.allclose(speeds, FPS)


def test_settings_reject_unknown_modes_and_uneven_bins(settings):
    with pytest.raises(ValueError, match="hellinger_mode"):
        m.MetricSettings(**{**settings.__dict__, "hellinger_mode": "mine"})
    with pytest.raises(ValueError, match="whole number of bins"):
        m.speed_bin_edges(0.3, 49.0)
