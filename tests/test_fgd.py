"""FGD: the Fréchet distance in closed form, and the autoencoder trained on synthetic motion."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import torch
from hydra import compose, initialize_config_dir
from hydra.utils import instantiate

from gesture.evaluation import fgd

CONF = Path(__file__).resolve().parents[1] / "conf"


@pytest.fixture(scope="module")
def settings() -> fgd.FGDSettings:
    """The FGD settings of the real conf/evaluate.yaml."""
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        cfg = compose(config_name="evaluate", overrides=["natural=unused"])
    return instantiate(cfg.fgd)


def synthetic_motion(rng: np.random.Generator, files: int, frames: int, joints: int) -> list[np.ndarray]:
    """Smooth joint trajectories: sums of sinusoids with random phases plus a little drift, cm."""
    t = np.arange(frames)[:, None, None] / 30.0
    result = []
    for _ in range(files):
        phase = rng.uniform(0, 2 * np.pi, size=(1, joints, 3))
        frequency = rng.uniform(0.3, 2.0, size=(1, joints, 3))
        drift = np.cumsum(rng.normal(scale=0.05, size=(frames, joints, 3)), axis=0)
        result.append(5.0 * np.sin(2 * np.pi * frequency * t + phase) + drift)
    return result


@pytest.fixture(scope="module")
def natural() -> list[np.ndarray]:
    return synthetic_motion(np.random.default_rng(0), files=4, frames=300, joints=6)


@pytest.fixture(scope="module")
def model(natural, settings) -> fgd.FGDModel:
    return fgd.train_fgd(natural, settings)


def test_frechet_distance_of_diagonal_gaussians_matches_the_closed_form():
    rng = np.random.default_rng(1)
    mean_a, mean_b = rng.normal(size=5), rng.normal(size=5)
    var_a, var_b = rng.uniform(0.1, 3, size=5), rng.uniform(0.1, 3, size=5)
    expected = np.sum((mean_a - mean_b) ** 2) + np.sum((np.sqrt(var_a) - np.sqrt(var_b)) ** 2)
    assert fgd.frechet_distance(mean_a, np.diag(var_a), mean_b, np.diag(var_b)) == pytest.approx(
        expected, rel=1e-10
    )


def test_frechet_distance_is_invariant_to_a_common_rotation():
    rng = np.random.default_rng(2)
    a, b = rng.normal(size=(200, 4)), 2 * rng.normal(size=(200, 4)) + 1
    rotation, _ = np.linalg.qr(rng.normal(size=(4, 4)))
    before = fgd.frechet_distance(*fgd.gaussian(a), *fgd.gaussian(b))
    after = fgd.frechet_distance(*fgd.gaussian(a @ rotation), *fgd.gaussian(b @ rotation))
    assert after == pytest.approx(before, rel=1e-9)


def test_frechet_distance_survives_singular_and_slightly_non_psd_covariances():
    rng = np.random.default_rng(3)
    codes = rng.normal(size=(3, 8))  # 3 samples in 8 dimensions: rank-2 covariance
    mean, cov = fgd.gaussian(codes)
    noisy = cov - 1e-9 * np.eye(8)  # tiny negative eigenvalues
    distance = fgd.frechet_distance(mean, cov, mean, noisy)
    assert np.isfinite(distance) and abs(distance) < 1e-6
    with pytest.raises(ValueError, match="not finite"):
        fgd.frechet_distance(mean, np.full((8, 8), np.nan), mean, cov)


def test_identical_sets_give_fgd_about_zero(model, natural, settings):
    scores = fgd.fgd_scores(model, natural, natural, "natural")
    assert sorted(scores) == sorted(settings.chunk_lengths)
    assert all(abs(value) < 1e-5 for value in scores.values())


def test_fgd_grows_with_the_distortion(model, natural):
    rng = np.random.default_rng(4)
    small = [p + rng.normal(scale=0.2, size=p.shape) for p in natural]
    large = [p + rng.normal(scale=3.0, size=p.shape) for p in natural]
    small_scores = fgd.fgd_scores(model, small, natural, "small")
    large_scores = fgd.fgd_scores(model, large, natural, "large")
    for length, value in small_scores.items():
        assert 0 < value < large_scores[length]


def test_training_lowers_the_reconstruction_loss(model, natural, settings):
    length = settings.chunk_lengths[0]
    chunks = torch.from_numpy(
        fgd.make_chunks(natural, length, settings.stride(length), model.mean, model.std)
    )
    untrained = fgd.ChunkAutoencoder(chunks.shape[2], length, settings.hidden_channels, settings.latent_dim)
    with torch.no_grad():
        before = fgd.reconstruction_loss(untrained(chunks)[1], chunks, settings.velocity_weight).item()
        after = fgd.reconstruction_loss(
            model.autoencoders[length](chunks)[1], chunks, settings.velocity_weight
        ).item()
    assert after < 0.7 * before


def test_chunks_cover_each_file_at_the_stride():
    files = [np.zeros((100, 2, 3)), np.zeros((20, 2, 3))]
    chunks = fgd.make_chunks(files, 30, 15, np.zeros(6, np.float32), np.ones(6, np.float32))
    # starts 0, 15, ..., 60 in the first file (70 + 30 > 100); the second file is too short
    assert chunks.shape == (5, 30, 6)


def test_save_and_load_round_trip_with_weights_only(model, natural, tmp_path):
    path = tmp_path / "models" / "fgd.pt"
    fgd.save_fgd(model, path)
    assert [p.name for p in path.parent.iterdir()] == ["fgd.pt"]  # no temporary file left
    assert torch.load(path, weights_only=True)["format_version"] == fgd.FORMAT_VERSION
    loaded = fgd.load_fgd(path)
    length = model.settings.chunk_lengths[-1]
    assert loaded.settings == model.settings
    np.testing.assert_array_equal(
        fgd.latent_codes(loaded, natural, length, "natural"),
        fgd.latent_codes(model, natural, length, "natural"),
    )


def test_bad_model_file_and_bad_inputs_name_the_problem(model, natural, settings, tmp_path):
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a model")
    with pytest.raises(ValueError, match="bad.pt"):
        fgd.load_fgd(bad)
    with pytest.raises(ValueError, match="gen_dir: 0 chunk"):
        fgd.fgd_scores(model, [p[:20] for p in natural], natural, "gen_dir")
    with pytest.raises(ValueError, match="gen_dir: 15 position columns"):
        fgd.fgd_scores(model, [p[:, :5] for p in natural], natural, "gen_dir")
    with pytest.raises(ValueError, match="chunk_lengths"):
        dataclasses.replace(settings, chunk_lengths=(2,))
    with pytest.raises(ValueError, match="train_steps"):
        dataclasses.replace(settings, train_steps=0)
