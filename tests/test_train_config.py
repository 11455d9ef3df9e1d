"""The Hydra configs: the paper's numbers in +experiment=genea22, and a full-size net."""

from __future__ import annotations

import hydra
import pytest

from gesture.config import compose_config


@pytest.fixture(scope="module")
def genea22():
    return compose_config("train", ["+experiment=genea22", "paths.output_dir=unused"])


def test_genea22_carries_the_paper_numbers(genea22):
    cfg = genea22
    enc, dec = cfg.model.encoder, cfg.model.decoder
    assert (enc.audio_dim, enc.model_dim, enc.num_blocks, enc.num_heads) == (40, 128, 2, 8)
    assert (enc.key_dim, enc.value_dim, enc.feedforward_dim) == (64, 64, 1024)
    assert (dec.pose_dim, dec.pose_embedding_dim, dec.hidden_size, dec.num_layers) == (672, 200, 1024, 3)
    assert dec.conditioning == "concat"
    assert cfg.model.optimizer._target_ == "torch.optim.Adam" and cfg.model.optimizer.lr == 1e-3
    assert cfg.trainer.max_epochs == 500
    assert cfg.data.audio.n_mfcc == 20 and cfg.data.fps == 30
    assert cfg.data.segmentation.max_gap_s == 0.5 and cfg.data.segmentation.max_duration_s == 30.0
    assert (cfg.callbacks.curriculum.teacher_frames, cfg.callbacks.curriculum.rate) == (10, 0.01)
    assert cfg.model._target_ == "gesture.training.module.GestureModule"


def test_full_size_net_has_about_24m_parameters(genea22):
    module = hydra.utils.instantiate(genea22.model)
    count = sum(p.numel() for p in module.net.parameters())
    print(f"paper-size net: {count:,} parameters")
    assert 22e6 < count < 26e6
    assert module.net.encoder.audio_dim == 40 and module.net.decoder.pose_dim == 672


def test_loss_is_l1():
    import torch

    from gesture.training.module import masked_l1

    prediction, target = torch.zeros(1, 3, 2), torch.tensor([[[1.0, -1.0], [2.0, 2.0], [9.0, 9.0]]])
    padding = torch.tensor([[False, False, True]])
    assert masked_l1(prediction, target, padding).item() == pytest.approx(1.5)
