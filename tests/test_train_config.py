"""The Hydra configs: the paper's numbers in the group defaults (+experiment=genea22), a full-size
net, the joint lists the configs name, and the keys that moved."""

from __future__ import annotations

import logging
import re
import sys

import hydra
import pytest
from hydra.core.hydra_config import HydraConfig
from hydra.errors import InstantiationException
from omegaconf import OmegaConf

from gesture import train as train_command
from gesture.checkpoint import updated_run_config, warn_on_changed_settings
from gesture.cli import run_reporting_input_errors
from gesture.config import check_moved_keys, compose_config
from gesture.errors import InputError
from gesture.model.seq2seq import HybridSeq2Seq
from gesture.synthetic.dataset import ensure_demo_dataset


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
    assert cfg.model.encoder_window == 900  # 30 s at 30 fps


def test_the_paper_is_the_group_defaults(genea22):
    defaults = OmegaConf.to_container(compose_config("train", ["paths.output_dir=unused"]), resolve=True)
    paper = OmegaConf.to_container(genea22, resolve=True)
    assert paper.pop("experiment_name") == "genea22" and defaults.pop("experiment_name") == "default"
    assert paper == defaults


def test_encoder_window_follows_the_longest_sentence():
    cfg = compose_config(
        "train", ["data.segmentation.max_duration_s=10", "data.fps=25", "paths.output_dir=unused"]
    )
    assert cfg.model.encoder_window == 250


def test_a_window_too_short_for_the_overlap_names_the_sentence_length():
    cfg = compose_config(
        "train", ["+experiment=demo", "data.segmentation.max_duration_s=8", "paths.output_dir=unused"]
    )
    with pytest.raises(InstantiationException) as raised:
        hydra.utils.instantiate(cfg.model)
    assert "data.segmentation.max_duration_s" in str(raised.value.__cause__)


def test_evaluation_tiers_name_their_joint_lists():
    full, upper = (
        compose_config("evaluate", ["natural=N", "output=O", f"evaluation={tier}"]).evaluation.joints
        for tier in ("genea22_full_body", "genea22_upper_body")
    )
    assert len(full) == len(set(full)) == 58 and len(upper) == 54
    assert list(upper) == [joint for joint in full if "leg" not in joint]


@pytest.mark.parametrize(
    ("override", "new_key"),
    [
        ("model.free_run_sentences=3", "data.val_free_run_sentences"),
        ("+model.free_run_sentences=3", "data.val_free_run_sentences"),
        ("model.figure_joint=b_l_wrist", "callbacks.free_run_figure.joint"),
    ],
)
def test_a_moved_key_names_its_new_key(override, new_key):
    key = override.lstrip("+").partition("=")[0]
    with pytest.raises(InputError, match=rf"^{re.escape(key)} .*set {re.escape(new_key)}"):
        compose_config("train", ["+experiment=demo", override, "paths.output_dir=unused"])
    with pytest.raises(InputError):
        check_moved_keys([override])


def test_a_moved_key_in_a_config_file_names_its_new_key(tmp_path, monkeypatch, capsys):
    """An experiment file of the user's (on hydra.searchpath) that sets a moved key: one line, exit 2,
    through the command's own entry (`python -m gesture.train`, run in this process)."""
    (tmp_path / "experiment").mkdir()
    (tmp_path / "experiment" / "mine.yaml").write_text(
        "# @package _global_\ndefaults:\n  - demo\nmodel:\n  free_run_sentences: 3\n"
    )
    argv = ["+experiment=mine", f"hydra.searchpath=[file://{tmp_path}]",
            f"hydra.run.dir={tmp_path / 'run'}", f"paths.log_dir={tmp_path / 'logs'}"]  # fmt: skip
    monkeypatch.setattr(sys, "argv", ["gesture.train", *argv])
    handlers = logging.root.handlers[:]
    try:
        with pytest.raises(SystemExit) as exit_info:
            train_command.main()
    finally:
        logging.root.handlers[:] = handlers  # the run's own log file handler
        HydraConfig.instance().cfg = None
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert exit_info.value.code == 2
    assert line.startswith("error: model.free_run_sentences") and "data.val_free_run_sentences" in line
    assert not (tmp_path / "logs").exists()  # stopped before anything was built


def test_a_run_config_written_before_the_keys_moved_builds_the_model(genea22):
    """A run config of a checkpoint written before `model.free_run_sentences` and `model.figure_joint`
    moved and before `model.net` named the net's class."""
    old = OmegaConf.to_container(genea22, resolve=True)
    old["model"]["free_run_sentences"] = old["data"]["val_free_run_sentences"]
    old["model"]["figure_joint"] = "b_r_wrist"
    del old["model"]["net"]
    config = updated_run_config(old)
    assert not {"free_run_sentences", "figure_joint"} & set(config["model"]) and config["data"] == old["data"]
    assert "free_run_sentences" in old["model"] and "net" not in old["model"]  # the checkpoint's own dict
    assert isinstance(hydra.utils.instantiate(config["model"]).net, HybridSeq2Seq)


@pytest.mark.parametrize(
    ("overrides", "audio_dim", "pose_dim"),
    [
        ([], 40, 672),
        (["data.audio.n_mfcc=13", "data.pose_joints=[b_root,b_head]"], 26, 24),
        (["data.pose_joints=${gesture.joints:genea22_upper_body}"], 40, 12 * 54),
        (["data.audio.n_mfcc=13", "model.encoder.audio_dim=30"], 30, 672),
    ],
)
def test_the_nets_widths_follow_the_data_unless_set(overrides, audio_dim, pose_dim):
    cfg = compose_config("train", [*overrides, "paths.output_dir=unused"])
    assert (cfg.model.encoder.audio_dim, cfg.model.decoder.pose_dim) == (audio_dim, pose_dim)


def test_a_run_config_naming_the_builder_at_its_earlier_home_builds_and_resumes(caplog):
    current = OmegaConf.to_container(
        compose_config("train", ["+experiment=demo", "paths.output_dir=unused"]), resolve=True
    )
    old = {**current, "data": {**current["data"], "builder": {**current["data"]["builder"]}}}
    old["data"]["builder"]["_target_"] = "gesture.data.demo.ensure_demo_dataset"
    assert hydra.utils.get_method(old["data"]["builder"]["_target_"]) is ensure_demo_dataset
    assert updated_run_config(old) == current
    with caplog.at_level(logging.WARNING):
        warn_on_changed_settings({"gesture": {"config": old}}, current, "old.ckpt")
    assert "differ" not in caplog.text


def test_a_resume_does_not_name_how_a_config_is_instantiated(caplog):
    """A checkpoint written before conf/data said `_convert_: all` has the same settings."""
    current = OmegaConf.to_container(
        compose_config("train", ["+experiment=demo", "paths.output_dir=unused"]), resolve=True
    )
    assert current["data"]["_convert_"] == "all"
    old = {**current, "data": {k: v for k, v in current["data"].items() if k != "_convert_"}}
    with caplog.at_level(logging.WARNING):
        warn_on_changed_settings({"gesture": {"config": old}}, current, "old.ckpt")
    assert "differ" not in caplog.text
    changed = {**old, "data": {**old["data"], "batch_size": 3}}
    with caplog.at_level(logging.WARNING):
        warn_on_changed_settings({"gesture": {"config": changed}}, current, "old.ckpt")
    assert "data.batch_size=" in caplog.text and "_convert_" not in caplog.text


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


def test_a_scalar_attention_window_is_one_line_naming_the_setting(capsys):
    cfg = compose_config("train", ["model.encoder.attention_window=3", "paths.output_dir=unused"])
    with pytest.raises(SystemExit) as exited:
        run_reporting_input_errors(lambda: hydra.utils.instantiate(cfg.model), debug=False)
    error = capsys.readouterr().err
    assert exited.value.code == 2 and error.count("\n") == 1
    assert "model.encoder.attention_window" in error and "[past, future]" in error


def test_the_log_mel_floor_is_a_data_setting_that_can_be_turned_off():
    assert compose_config("train", ["paths.output_dir=unused"]).data.audio.top_db is not None
    assert (
        compose_config("train", ["data.audio.top_db=null", "paths.output_dir=unused"]).data.audio.top_db
        is None
    )
