"""The LightningModule's loss and logged epoch losses: exact under mixed precision, and weighted by
frames; true-precision runs (`bf16-true`, `64-true`) and what they keep float32. The fits are
in-process `gesture.train.train` calls on the demo data with a tiny net."""

from __future__ import annotations

import math
from pathlib import Path

import hydra
import numpy as np
import pytest
import torch

from experiments.configs import demo_data_config
from gesture.checkpoint import STATISTICS
from gesture.config import compose_config
from gesture.data.batching import collate_sentences
from gesture.errors import InputError
from gesture.generator import generate_motion
from gesture.model.precision import check_eps_representable
from gesture.motion import read_bvh, write_bvh
from gesture.train import train
from gesture.training.module import GestureModule, masked_l1
from tests.demo_training import TINY_NET, load_module

POSE_DIM = 672


def linear_prediction_batch() -> tuple[torch.nn.Linear, torch.Tensor, torch.Tensor, torch.Tensor]:
    """A Linear(40 -> 672) net and a batch of 2 x 300 frames, 400 of them real: far more than the
    97 real frames at which 672 x frames passes float16's largest value."""
    torch.manual_seed(0)
    net = torch.nn.Linear(40, POSE_DIM)
    audio, target = torch.randn(2, 300, 40), torch.randn(2, 300, POSE_DIM)
    padding = torch.zeros(2, 300, dtype=torch.bool)
    padding[1, 100:] = True
    return net, audio, target, padding


def loss_and_gradient(dtype: torch.dtype | None, loss_scale: float) -> tuple[float, torch.Tensor]:
    """The loss of `linear_prediction_batch` and its gradient on the weight, with the prediction
    computed under CPU autocast to `dtype` (None: float32). The backward pass is scaled by
    `loss_scale` and the gradient unscaled, as 16-mixed's gradient scaler does."""
    net, audio, target, padding = linear_prediction_batch()
    with torch.autocast("cpu", dtype=dtype or torch.float32, enabled=dtype is not None):
        prediction = net(audio)
        loss = masked_l1(prediction, target, padding)
    assert prediction.dtype == (dtype or torch.float32)
    (loss * loss_scale).backward()
    return float(loss.detach()), net.weight.grad / loss_scale


@pytest.mark.parametrize(("dtype", "loss_scale"), [(torch.float16, 2.0**16), (torch.bfloat16, 1.0)])
def test_loss_and_gradient_under_autocast_equal_float32_within_rounding(
    dtype: torch.dtype, loss_scale: float
) -> None:
    """The loss within one rounding step of `dtype`; the gradient within a few (it also carries the
    rounding of the prediction, which flips the sign of the smallest errors)."""
    eps = torch.finfo(dtype).eps
    loss32, gradient32 = loss_and_gradient(None, 1.0)
    loss, gradient = loss_and_gradient(dtype, loss_scale)
    assert loss == pytest.approx(loss32, rel=eps)
    assert float((gradient - gradient32).norm() / gradient32.norm()) < 16 * eps


def test_loss_is_float32_for_half_inputs() -> None:
    """Half-precision predictions far from the target: the sum passes float16's range, the loss does not."""
    prediction = torch.full((4, 900, POSE_DIM), 30.0, dtype=torch.float16)
    loss = masked_l1(prediction, torch.zeros_like(prediction), torch.zeros(4, 900, dtype=torch.bool))
    assert loss.dtype == torch.float32 and float(loss) == 30.0


def test_loss_is_float64_for_float64_inputs() -> None:
    """A `64-true` run's loss keeps float64: 1 + 1e-12 is 1 in float32."""
    prediction = torch.full((1, 2, 3), 1.0 + 1e-12, dtype=torch.float64)
    loss = masked_l1(prediction, torch.zeros_like(prediction), torch.zeros(1, 2, dtype=torch.bool))
    assert loss.dtype == torch.float64 and float(loss) == 1.0 + 1e-12


def tiny_module() -> GestureModule:
    """The demo experiment's module with the tiny net, untrained."""
    cfg = compose_config("train", ["+experiment=demo", "paths.output_dir=unused", *TINY_NET])
    return hydra.utils.instantiate(cfg.model)


@pytest.mark.parametrize("dtype", [torch.bfloat16, torch.float64])
def test_a_true_precision_conversion_leaves_the_epoch_losses_float32(dtype: torch.dtype) -> None:
    """As a true-precision run converts the module before a fit, a validation or a test starts:
    the net takes `dtype`, the epoch-loss sums are float32 again when the stage starts, and the
    module holds no normalisation statistics to convert (the DataModule holds them)."""
    for start in ("on_fit_start", "on_validation_start", "on_test_start"):
        module = tiny_module()
        module.to(dtype)
        module.to("cpu")  # as the strategy moves it: torchmetrics then reports float32 over converted sums
        getattr(module, start)()
        assert module.net.encoder.embedding.weight.dtype == dtype
        for metric in module.epoch_losses.values():
            assert metric.dtype == torch.float32
            assert metric.mean_value.dtype == metric.weight.dtype == torch.float32
        assert not set(STATISTICS) & set(module.state_dict())


def test_an_eps_under_the_weights_smallest_normal_value_is_refused_naming_the_precision() -> None:
    """In float16 (smallest normal 6.1e-5) Adam's default eps (1e-8) is 0 and 1e-7 is subnormal:
    both are refused; in bfloat16 (smallest normal 1.2e-38) 1e-8 passes, as 1e-4 does in float16."""
    for eps, rounded in ((1e-8, "0"), (1e-7, "1.19e-07")):
        half = torch.optim.Adam(torch.nn.Linear(2, 2).half().parameters(), eps=eps)
        with pytest.raises(
            InputError,
            match=rf"trainer.precision=16-true: the optimizer's eps={eps:g} is under the smallest normal "
            rf"torch.float16 value \(6.1e-05; it is {rounded} there\)",
        ):
            check_eps_representable(half, "16-true")
    check_eps_representable(torch.optim.Adam(torch.nn.Linear(2, 2).bfloat16().parameters()), "bf16-true")
    check_eps_representable(torch.optim.Adam(torch.nn.Linear(2, 2).half().parameters(), eps=1e-4), "16-true")


def test_configure_optimizers_works_without_a_trainer() -> None:
    """Without a Trainer the module builds its optimizer, and refuses an eps its float16 weights
    cannot hold without naming a setting it has not got."""
    module = tiny_module()
    assert isinstance(module.configure_optimizers(), torch.optim.Adam)
    with pytest.raises(InputError, match=r"^the optimizer's eps=1e-08 is under .*use float32 or bfloat16"):
        module.half().configure_optimizers()


@pytest.fixture(scope="module")
def feature_cache(tmp_path_factory) -> Path:
    """One feature cache for this module's fits (the demo data's features are computed once)."""
    return tmp_path_factory.mktemp("module_cache")


def fit(
    output_dir: Path, demo_dataset: Path, cache: Path, *overrides: str, plugins: tuple[dict, ...] = ()
) -> dict[str, float]:
    """`gesture.train.train` on the demo data with the tiny net, one epoch, into `output_dir`;
    `plugins` are added to the trainer's (Hydra `_target_` dicts)."""
    cfg = compose_config(
        "train",
        ["+experiment=demo", f"paths.output_dir={output_dir}", f"data.root={demo_dataset}",
         f"data.cache_dir={cache}", "data.builder=null", "logger=csv", "trainer.max_epochs=1",
         *TINY_NET, *overrides],
    )  # fmt: skip
    cfg.trainer.plugins.extend(plugins)
    return train(cfg)


@pytest.mark.slow
def test_a_float16_mixed_fit_trains_on_a_non_zero_loss(demo_dataset, feature_cache, tmp_path) -> None:
    """`16-mixed` as on a GPU: float16 autocast with a gradient scaler. (Given `precision=16-mixed`
    on CPU, Lightning runs bfloat16 instead, so the plugin is named here; oneDNN has no float16
    LSTM, so it is switched off and the LSTM runs in float32.)"""
    float16_autocast = {
        "_target_": "lightning.pytorch.plugins.precision.MixedPrecision", "precision": "16-mixed", "device": "cpu"
    }  # fmt: skip
    with torch.backends.mkldnn.flags(enabled=False, allow_tf32=None):
        metrics = fit(
            tmp_path, demo_dataset, feature_cache, "trainer.precision=null", plugins=(float16_autocast,)
        )
    for name in ("train/loss_epoch", "val/loss", "val/free_run_l1"):
        assert 0.1 < metrics[name] < 10.0, (name, metrics[name])


@pytest.mark.slow
@pytest.mark.parametrize(
    ("precision", "dtype"),
    [("bf16-true", torch.bfloat16), ("64-true", torch.float64)],
    ids=["bf16-true", "64-true"],
)
def test_a_true_precision_fit_validates_free_running_and_its_checkpoint_generates(
    precision: str, dtype: torch.dtype, demo_dataset, feature_cache, tmp_path
) -> None:
    """Two epochs in `precision` through the free-running validation the module batches itself,
    and its TensorBoard figure (`FreeRunFigure`); the checkpoint holds `dtype` weights, the data's
    own float32 statistics, and generates a BVH."""
    metrics = fit(tmp_path, demo_dataset, feature_cache, f"trainer.precision={precision}",
                  "trainer.max_epochs=2", "logger=tensorboard")  # fmt: skip
    assert math.isfinite(metrics["val/free_run_l1"]) and metrics["val/free_run_l1"] > 0
    (events,) = (tmp_path / "tensorboard").glob("events.out.tfevents.*")
    assert b"val/free_run_joint_height" in events.read_bytes()
    path = tmp_path / "checkpoints" / "last.ckpt"
    checkpoint = torch.load(path, map_location="cpu", weights_only=True)
    assert checkpoint["state_dict"]["net.encoder.embedding.weight"].dtype == dtype
    data = compose_and_set_up_data(demo_dataset, feature_cache).normalisation
    for name in STATISTICS:
        assert checkpoint["gesture"][name].dtype == torch.float32
        assert torch.equal(checkpoint["gesture"][name], torch.from_numpy(getattr(data, name)))
    write_bvh(generate_motion(path, demo_dataset / "val" / "wav" / "val_demo_000.wav"), tmp_path / "out.bvh")
    motion = read_bvh(tmp_path / "out.bvh")
    assert len(motion.values) > 100 and np.isfinite(motion.values).all()


def test_a_float16_true_fit_is_refused_in_one_error_naming_the_setting(
    demo_dataset, feature_cache, tmp_path
) -> None:
    """`16-true` with Adam's default eps (0 in float16) would train on NaN weights from its first step."""
    with pytest.raises(InputError, match="trainer.precision=16-true"):
        fit(tmp_path, demo_dataset, feature_cache, "trainer.precision=16-true", "logger=none")


def per_frame_l1(module: GestureModule, dataset) -> float:
    """Teacher-forced L1 over every frame of `dataset`, each sentence run alone."""
    error, elements = 0.0, 0
    with torch.no_grad():
        for index in range(len(dataset)):
            batch = collate_sentences([dataset[index]])
            prediction = module.net(
                batch["audio"], batch["poses"], batch["padding_mask"], None, batch["start_pose"]
            )
            error += float((prediction - batch["poses"]).abs().sum())
            elements += batch["poses"].numel()
    return error / elements


@pytest.mark.slow
def test_epoch_losses_are_the_l1_over_all_frames_each_sentence_alone(
    demo_dataset, feature_cache, tmp_path
) -> None:
    """With a learning rate of 0 and no dropout the net is the same all epoch: its epoch losses are
    the L1 over all the split's frames, each sentence run alone (not a mean of per-batch means, in
    which short sentences weigh more). The encoder window is shorter than the sentences, so padded
    batches are longer than it and are encoded in several windows."""
    metrics = fit(tmp_path, demo_dataset, feature_cache, "model.optimizer.lr=0.0", "model.encoder.dropout=0.0",
                  "data.batch_size=3", "model.encoder_window=48", "model.encoder_overlap=12",
                  "data.training_samples=sentences")  # fmt: skip
    module = load_module(tmp_path / "checkpoints" / "last.ckpt").eval()
    assert module.run_config["model"]  # as Lightning restores
    datamodule = compose_and_set_up_data(demo_dataset, feature_cache, "data.training_samples=sentences")
    assert metrics["val/loss"] == pytest.approx(per_frame_l1(module, datamodule.datasets["val"]), rel=1e-6)
    assert metrics["train/loss_epoch"] == pytest.approx(
        per_frame_l1(module, datamodule.datasets["train"]), rel=1e-6
    )


def compose_and_set_up_data(demo_dataset: Path, cache: Path, *overrides: str):
    """The demo DataModule on the cached features (with `overrides`), set up for fitting."""
    datamodule = hydra.utils.instantiate(demo_data_config(demo_dataset, cache, *overrides))
    datamodule.setup("fit")
    return datamodule
