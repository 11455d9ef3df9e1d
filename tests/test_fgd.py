"""FGD: the exact Fréchet distance of sample sets, the organisers' chunking and autoencoder, and models
that know what they were trained on."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import torch
from hydra.utils import instantiate
from scipy import linalg

from gesture.config import compose_config
from gesture.evaluation import fgd, frechet
from gesture.evaluation.positions import PositionSet


@pytest.fixture(scope="module")
def cfg():
    return compose_config("evaluate", ["natural=unused"])


@pytest.fixture(scope="module")
def settings(cfg) -> fgd.FGDSettings:
    """The FGD settings of the real conf/evaluate.yaml (the organisers' net and recipe)."""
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


def position_set(files: list[np.ndarray], convention: str = "fk") -> PositionSet:
    names = [f"f{k}" for k in range(len(files))]
    return PositionSet(
        folder=Path("natural"),
        convention=convention,
        files={n: Path(f"{n}.bvh") for n in names},
        positions=dict(zip(names, files, strict=True)),
    )


JOINTS = [f"j{k}" for k in range(6)]


@pytest.fixture(scope="module")
def natural() -> list[np.ndarray]:
    # 4 files of 300 frames: 72 chunks of 30 frames, so one batch of 64 per epoch (drop_last)
    return synthetic_motion(np.random.default_rng(0), files=4, frames=300, joints=6)


@pytest.fixture(scope="module")
def normalisation(natural, settings) -> frechet.Normalisation:
    return frechet.natural_normalisation(natural, settings.std_floor, "natural")


@pytest.fixture(scope="module")
def model(natural, settings, normalisation) -> fgd.FGDModel:
    return fgd.train_fgd(position_set(natural), settings, normalisation, JOINTS)


def samples_with_exact_moments(rng: np.random.Generator, n: int, dims: int, mean, variance) -> np.ndarray:
    """`(n, dims)` samples whose sample mean is `mean` and whose np.cov is exactly diag(variance)."""
    centred = rng.normal(size=(n, dims))
    centred -= centred.mean(axis=0)
    basis, _ = np.linalg.qr(centred)  # orthonormal columns, still centred
    return mean + basis * np.sqrt((n - 1) * variance)


def padded(samples: np.ndarray, dims: int) -> np.ndarray:
    """Samples with zero columns appended up to `dims` (a rank-deficient covariance)."""
    return np.concatenate([samples, np.zeros((samples.shape[0], dims - samples.shape[1]))], axis=1)


def pytorch_fid_formula(a: np.ndarray, b: np.ndarray, eps: float = 1e-6) -> float:
    """The organisers' dense formula: np.cov, scipy sqrtm, an eps offset when the product is singular."""
    mu_a, mu_b = a.mean(axis=0), b.mean(axis=0)
    cov_a, cov_b = np.cov(a, rowvar=False), np.cov(b, rowvar=False)
    root = linalg.sqrtm(cov_a @ cov_b)
    if not np.isfinite(root).all():
        offset = np.eye(cov_a.shape[0]) * eps
        root = linalg.sqrtm((cov_a + offset) @ (cov_b + offset))
    diff = mu_a - mu_b
    return float(diff @ diff + np.trace(cov_a) + np.trace(cov_b) - 2 * np.trace(root.real))


@pytest.mark.parametrize("n, dims, padded_dims", [(400, 5, 5), (40, 5, 300)])
def test_frechet_distance_of_two_gaussian_sample_sets_matches_the_closed_form(n, dims, padded_dims):
    # Sample sets with exactly known means and diagonal covariances: d^2 = |dm|^2 + sum (sa - sb)^2.
    # The second case has fewer samples than dimensions (the low-rank route of raw-space FGD).
    rng = np.random.default_rng(1)
    mean_a, mean_b = rng.normal(size=dims), rng.normal(size=dims)
    var_a, var_b = rng.uniform(0.1, 3, size=dims), rng.uniform(0.1, 3, size=dims)
    a = padded(samples_with_exact_moments(rng, n, dims, mean_a, var_a), padded_dims)
    b = padded(samples_with_exact_moments(rng, n + 7, dims, mean_b, var_b), padded_dims)
    expected = np.sum((mean_a - mean_b) ** 2) + np.sum((np.sqrt(var_a) - np.sqrt(var_b)) ** 2)
    assert frechet.frechet_distance_of_samples(a, b) == pytest.approx(expected, rel=1e-6)
    assert abs(frechet.frechet_distance_of_samples(a, a)) < 1e-6 * expected


def test_identical_sample_sets_give_a_non_negative_distance():
    # rounding took natural motion against itself to -8.8e-6 in a demo report; it is clamped to 0
    rng = np.random.default_rng(0)
    x = rng.normal(size=(20, 300)) * 10 + 100
    assert frechet.frechet_distance_of_samples(x, x.copy()) == 0.0


def test_only_negatives_within_rounding_of_the_scale_are_clamped():
    assert frechet.clamp_rounding(-1e-7, scale=1.0) == 0.0
    assert frechet.clamp_rounding(-1e-3, scale=1.0) == -1e-3  # not rounding: kept, logged
    assert frechet.clamp_rounding(-1e-3, scale=1e4) == 0.0
    assert frechet.clamp_rounding(2.5, scale=1.0) == 2.5


@pytest.mark.parametrize("n_a, n_b, dims", [(300, 200, 40), (60, 80, 400), (150, 90, 600)])
def test_frechet_distance_agrees_with_the_dense_pytorch_fid_formula(n_a, n_b, dims):
    rng = np.random.default_rng(2)
    mixing = rng.normal(size=(dims, dims)) / np.sqrt(dims)
    a = (rng.normal(size=(n_a, dims)) @ mixing).astype(np.float32)
    b = (1.3 * rng.normal(size=(n_b, dims)) @ mixing + 0.2).astype(np.float32)
    exact = frechet.frechet_distance_of_samples(a, b)
    assert exact == pytest.approx(pytorch_fid_formula(a.astype(np.float64), b.astype(np.float64)), rel=1e-4)


@pytest.mark.parametrize("extra, expected_starts", [(0, []), (1, [0]), (30, [0, 15])])
def test_chunks_start_as_the_organisers_do_at_len_n_n_plus_1_and_2n(extra, expected_starts):
    n = 30
    frames = n + extra
    positions = np.arange(frames * 6, dtype=float).reshape(frames, 2, 3)
    chunks = frechet.make_chunks([positions], n, 15, np.zeros(6), np.ones(6))
    assert chunks.shape == (len(expected_starts), n, 6) and chunks.dtype == np.float32
    for chunk, start in zip(chunks, expected_starts, strict=True):
        np.testing.assert_array_equal(chunk, positions[start : start + n].reshape(n, 6))
    assert list(frechet.chunk_starts(frames, n, 15)) == expected_starts


def test_chunks_are_normalised_by_the_given_statistics_and_stride_is_n_over_2(settings):
    positions = np.ones((40, 1, 3)) * np.array([1.0, 2.0, 3.0])
    chunks = frechet.make_chunks([positions], 30, 15, np.array([1.0, 0.0, 1.0]), np.array([1.0, 2.0, 4.0]))
    np.testing.assert_allclose(chunks[0, 0], [0.0, 1.0, 0.5])
    assert [settings.stride(n) for n in (30, 60, 90, 45)] == [15, 30, 45, 22]


def test_the_organisers_autoencoder_has_their_parameter_count(settings):
    # By hand for 174 columns and 90 frames (time axis 90 -> 88 -> 86 -> 42 -> 40, so 32 x 40 = 1280):
    # encoder  conv 174*128*3+128 = 66,944; BN 256; conv 128*64*3+64 = 24,640; BN 128;
    #          conv 64*64*4+64 = 16,448; BN 128; conv 64*32*3+32 = 6,176;
    #          linear 1280*256+256 = 327,936; BN 512; 256*128+128 = 32,896; BN 256; 128*32+32 = 4,128
    #          -> 480,448
    # decoder  linear 32*64+64 = 2,112; BN 128; 64*360+360 = 23,400; convT 4*32*3+32 = 416; BN 64;
    #          convT 32*32*3+32 = 3,104; BN 64; conv 3,104; conv 32*174*3+174 = 16,878 -> 49,270
    # total 529,718
    net = settings.build(174, 90)
    assert sum(p.numel() for p in net.parameters()) == 529_718
    assert settings.genea2022.code_frames(30) * 32 == 320 and settings.genea2022.code_frames(60) * 32 == 800
    slopes = [m.negative_slope for m in net.modules() if isinstance(m, torch.nn.LeakyReLU)]
    assert slopes.count(1.0) == 3 and slopes.count(0.2) == 5  # the MLPs' LeakyReLU(True) quirk
    latent, reconstruction = net.eval()(torch.zeros(2, 90, 174))
    assert latent.shape == (2, 32) and reconstruction.shape == (2, 90, 174)


def test_the_small_architecture_stays_an_option(settings, natural, normalisation):
    small = dataclasses.replace(settings, architecture="small", epochs=2, chunk_lengths=(30,))
    model = fgd.train_fgd(position_set(natural), small, normalisation, JOINTS)
    assert fgd.fgd_scores(model, natural, natural, "natural")[30] == pytest.approx(0.0, abs=1e-6)


def test_training_is_deterministic_for_a_seed_and_lowers_the_loss(natural, settings, normalisation):
    short = dataclasses.replace(settings, chunk_lengths=(30,), epochs=5)
    first = fgd.train_fgd(position_set(natural), short, normalisation, JOINTS).autoencoders[30].state_dict()
    second = fgd.train_fgd(position_set(natural), short, normalisation, JOINTS).autoencoders[30].state_dict()
    assert all(torch.equal(first[key], second[key]) for key in first)
    # one batch per epoch here, so a faster rate than the recipe's shows the descent in 50 steps
    quick = dataclasses.replace(settings, chunk_lengths=(30,), learning_rate=5e-3)
    trained = fgd.train_fgd(position_set(natural), quick, normalisation, JOINTS).autoencoders[30]
    chunks = torch.from_numpy(frechet.make_chunks(natural, 30, 15, normalisation.mean, normalisation.std))
    untrained = settings.build(chunks.shape[2], 30).eval()
    with torch.no_grad():
        before = fgd.reconstruction_loss(untrained(chunks)[1], chunks, 1.0).item()
        after = fgd.reconstruction_loss(trained(chunks)[1], chunks, 1.0).item()
    assert after < 0.85 * before


def test_reconstruction_loss_is_per_chunk_means_summed_over_the_batch():
    target = torch.zeros(3, 4, 2)
    reconstruction = torch.zeros(3, 4, 2)
    reconstruction[0] = 1.0  # chunk 0: mean L1 1, no difference error
    reconstruction[1, 0] = 2.0  # chunk 1: mean L1 2/4; frame differences off by 2 on 2 of 6
    expected = 1.0 + 0.5 + 2.0 * (2 * 2 / 6)
    assert fgd.reconstruction_loss(reconstruction, target, 2.0).item() == pytest.approx(expected)


def test_identical_sets_give_fgd_about_zero_and_it_grows_with_distortion(model, natural, settings):
    scores = fgd.fgd_scores(model, natural, natural, "natural")
    assert sorted(scores) == sorted(settings.chunk_lengths)
    assert all(abs(value) < 1e-5 for value in scores.values())
    rng = np.random.default_rng(4)
    small = fgd.fgd_scores(model, [p + rng.normal(scale=0.2, size=p.shape) for p in natural], natural, "s")
    large = fgd.fgd_scores(model, [p + rng.normal(scale=3.0, size=p.shape) for p in natural], natural, "l")
    assert all(0 < small[n] < large[n] for n in small)


def test_raw_fgd_of_natural_motion_is_about_zero_and_grows_with_noise(natural, normalisation, settings):
    rng = np.random.default_rng(5)
    noisy = [p + rng.normal(scale=1.0, size=p.shape) for p in natural]
    same = frechet.raw_fgd_scores(natural, natural, settings, normalisation, "natural")
    moved = frechet.raw_fgd_scores(noisy, natural, settings, normalisation, "noisy")
    assert all(abs(same[n]) < 1e-6 * moved[n] for n in same) and all(v > 1.0 for v in moved.values())


def test_published_statistics_are_chosen_by_joint_list(shared_data, cfg, natural):
    path = shared_data / "genea2022_skeleton" / "genea2022_eval_positions_mean_std.json"
    full = frechet.published_normalisation(path, list(cfg.evaluation.joints))
    assert full is not None and full.mean.shape == (174,) and "fullbody" in full.source
    assert full.mean[4] == pytest.approx(182.54484156276828)  # b_root y, each bone doubled
    official = frechet.fgd_normalisation(path, list(cfg.evaluation.joints), natural, 1e-2, "genea_official")
    assert "fullbody" in official.source
    true_fk = frechet.fgd_normalisation(path, list(cfg.evaluation.joints), natural, 1e-2, "fk")
    assert "positions=fk" in true_fk.source  # the published statistics are of doubled bones
    fallback = frechet.fgd_normalisation(path, JOINTS, natural, 1e-2, "genea_official")
    assert "natural motion's own" in fallback.source and fallback.mean.shape == (18,)
    assert full.tier == "fullbody" and fallback.tier is None
    null = frechet.fgd_normalisation(None, JOINTS, natural, 1e-2, "genea_official")
    assert "fgd_statistics=null" in null.source
    with pytest.raises(ValueError, match="fgd_statistics=.*absent.json: file not found"):
        frechet.fgd_normalisation(path.parent / "absent.json", JOINTS, natural, 1e-2, "genea_official")
    assert (
        "positions=fk"
        in frechet.fgd_normalisation(path.parent / "absent.json", JOINTS, natural, 1e-2, "fk").source
    )


def test_save_and_load_round_trip_with_weights_only(model, natural, tmp_path):
    path = tmp_path / "models" / "fgd.pt"
    fgd.save_fgd(model, path)
    assert [p.name for p in path.parent.iterdir()] == ["fgd.pt"]  # no temporary file left
    payload = torch.load(path, weights_only=True)
    assert payload["format_version"] == fgd.FORMAT_VERSION
    assert (payload["positions"], payload["joints"], payload["chunk_lengths"]) == ("fk", JOINTS, [30, 60, 90])
    loaded = fgd.load_fgd(path)
    assert loaded.settings == model.settings and loaded.positions == "fk" and loaded.joints == JOINTS
    np.testing.assert_array_equal(
        fgd.latent_codes(loaded, natural, 90, "natural"), fgd.latent_codes(model, natural, 90, "natural")
    )


def test_a_model_refuses_another_convention_or_joint_set_and_old_files(model, tmp_path):
    with pytest.raises(ValueError, match="trained on positions=fk, but gen is in positions=genea_official"):
        fgd.check_model_matches(model, "genea_official", JOINTS, "gen")
    with pytest.raises(ValueError, match="trained on 6 joints .* but gen has 5"):
        fgd.check_model_matches(model, "fk", JOINTS[:5], "gen")
    fgd.check_model_matches(model, "fk", JOINTS, "gen")
    old = tmp_path / "old.pt"
    torch.save({"format_version": 1, "settings": {}}, old)
    with pytest.raises(ValueError, match="older format .* retrain it: python -m gesture.evaluation.fgd"):
        fgd.load_fgd(old)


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
    with pytest.raises(ValueError, match="epochs"):
        dataclasses.replace(settings, epochs=0)
    with pytest.raises(ValueError, match="not finite"):
        frechet.frechet_distance_of_samples(np.full((3, 2), np.nan), np.zeros((3, 2)))


def test_the_convention_mismatch_message_gives_a_training_command_that_composes(model):
    """The advice is `python -m gesture.evaluation.fgd natural=... fgd_model=FILE <settings>`: its
    settings compose with the fgd command's config and name the folder's convention, for BVH
    (`positions=`) and .npy folders (`npy_positions=`) alike."""
    with pytest.raises(ValueError) as error:
        fgd.check_model_matches(model, "genea_official", JOINTS, "export/GroundTruth")
    message = str(error.value)
    command = message.split("python -m gesture.evaluation.fgd ", 1)[1].split()
    assert command[0] == "natural=export/GroundTruth" and command[1] == "fgd_model=FILE"
    cfg = compose_config("fgd", command)
    assert cfg.positions == "genea_official" and cfg.npy_positions == "genea_official"
