"""`python -m gesture.evaluate` and `evaluate_folders` end to end on small synthetic folders."""

from __future__ import annotations

import importlib
import json
import logging
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from hydra.utils import instantiate
from omegaconf import DictConfig

import gesture.config
from gesture.errors import InputError
from gesture.evaluate import generated_folders, run
from gesture.evaluation.compare import evaluate_folders
from gesture.evaluation.export import ExportLayout
from gesture.evaluation.fgd import load_fgd
from gesture.evaluation.metrics import MetricSettings, per_joint_jerk
from gesture.evaluation.report import write_report
from gesture.motion import Motion, Skeleton, joint_positions, parse_bvh, write_bvh
from gesture.synthetic.skeleton import demo_skeleton

ROOT = Path(__file__).resolve().parents[1]
FAST_FGD = ["fgd.epochs=3", "fgd.chunk_lengths=[30,60]"]


def compose_config(overrides: list[str]) -> DictConfig:
    """conf/evaluate.yaml composed with `overrides`."""
    return gesture.config.compose_config("evaluate", overrides)


@pytest.fixture(scope="module")
def joints() -> list[str]:
    return list(compose_config(["natural=unused"]).evaluation.joints)


@pytest.fixture(scope="module")
def metric_settings() -> MetricSettings:
    return instantiate(compose_config(["natural=unused"]).metrics)


def write_npy_folder(folder: Path, files: dict[str, np.ndarray]) -> Path:
    """Write NAME.npy files of `(frames, 3 x joints)` positions, as the official tools do."""
    folder.mkdir(parents=True, exist_ok=True)
    for name, positions in files.items():
        np.save(folder / f"{name}.npy", positions.reshape(positions.shape[0], -1))
    return folder


def smooth_positions(rng: np.random.Generator, frames: int, joints: int) -> np.ndarray:
    """`(frames, joints, 3)` cm: slow sinusoids around fixed joint places (speeds well under 49 cm/s)."""
    t = np.arange(frames)[:, None, None] / 30.0
    phase = rng.uniform(0, 2 * np.pi, size=(1, joints, 3))
    frequency = rng.uniform(0.2, 1.5, size=(1, joints, 3))
    base = rng.normal(scale=30.0, size=(1, joints, 3))
    return base + 2.0 * np.sin(2 * np.pi * frequency * t + phase)


def gesture_motion(skeleton: Skeleton, frames: int, rng: np.random.Generator, amplitude: float) -> Motion:
    """A motion on `skeleton`: position channels equal the offsets (as in GENEA files), the root
    fixed, every joint rotating by slow sinusoids of `amplitude` degrees; 30 fps."""
    values = np.zeros((frames, skeleton.num_channels))
    t = np.arange(frames)[:, None] / 30.0
    for joint in range(skeleton.num_joints):
        columns, axes = skeleton.position_columns(joint)
        values[:, columns] = skeleton.offsets[joint, axes]
        if joint > 0:
            rotation, _ = skeleton.rotation_columns(joint)
            frequency = rng.uniform(0.3, 1.2, size=(1, rotation.size))
            phase = rng.uniform(0, 2 * np.pi, size=(1, rotation.size))
            values[:, rotation] = amplitude * np.sin(2 * np.pi * frequency * t + phase)
    return Motion(skeleton=skeleton, frame_time=1 / 30, values=values)


def write_bvh_folder(
    folder: Path, skeleton: Skeleton, names: list[str], frames: int, seed: int, amplitude: float
) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    for name in names:
        write_bvh(gesture_motion(skeleton, frames, rng, amplitude), folder / f"{name}.bvh")
    return folder


def test_npy_folders_end_to_end(tmp_path, capsys):
    rng = np.random.default_rng(0)
    natural = {f"tst_{k:03d}": smooth_positions(rng, 150 + 20 * k, 5) for k in range(3)}
    jittery = {name: p + rng.normal(scale=0.3, size=p.shape) for name, p in natural.items()}
    natural_dir = write_npy_folder(tmp_path / "natural", natural)
    generated_dir = write_npy_folder(tmp_path / "jittery", jittery)
    output = tmp_path / "report"
    cfg = compose_config(
        [f"natural={natural_dir}", f"generated={generated_dir}", f"output={output}", *FAST_FGD]
    )
    results = run(cfg)

    printed = capsys.readouterr().out
    assert "| natural |" in printed and "| jittery |" in printed
    for name in ("metrics.json", "metrics.csv", "metrics.md", "speed_histograms.png", "jerk_per_joint.png"):
        assert (output / name).stat().st_size > 0, name
    assert (output / "speed_histograms.png").read_bytes()[:4] == b"\x89PNG"
    assert (output / "metrics.md").read_text() in printed

    saved = json.loads((output / "metrics.json").read_text())
    assert list(saved["conditions"]) == ["natural", "jittery"]
    real, noisy = saved["conditions"]["natural"], saved["conditions"]["jittery"]
    assert real["global_cca"] == pytest.approx(1.0, abs=1e-6)
    assert real["hellinger"] == pytest.approx(0.0, abs=1e-6)
    assert all(abs(v) < 1e-4 for v in real["fgd"].values())
    assert noisy["jerk_mean"] > 5 * real["jerk_mean"]
    assert noisy["hellinger"] > 0.1
    assert all(noisy["fgd"][k] > real["fgd"][k] for k in real["fgd"])
    assert results["fgd_chunk_lengths"] == [30, 60]
    csv_lines = (output / "metrics.csv").read_text().splitlines()
    assert csv_lines[0].startswith("condition,files,jerk_mean")
    assert csv_lines[0].endswith("fgd_30,fgd_60,raw_fgd_30,raw_fgd_60,raw_fgd_90,beside_paper")
    assert all(abs(real["raw_fgd"][k]) < 1e-3 * noisy["raw_fgd"][k] for k in real["raw_fgd"])
    assert all(noisy["raw_fgd"][k] > 1e-3 for k in real["raw_fgd"])
    assert "natural motion's own" in saved["raw_fgd_normalisation"]  # 5 joints: not the published tiers
    assert len(csv_lines) == 3

    # The model trained on the natural folder was saved; a second run reuses it, FGD unchanged.
    model_file = output / "fgd_autoencoder.pt"
    assert (
        torch.load(model_file, weights_only=True)["positions"] == "genea_official"
    )  # .npy files: the organisers' convention by default
    again = run(
        compose_config(
            [
                f"natural={natural_dir}",
                f"generated={generated_dir}",
                f"output={tmp_path / 'again'}",
                f"fgd_model={model_file}",
            ]
        )
    )
    assert again["fgd_model"] == "given"
    assert again["conditions"]["jittery"]["fgd"] == pytest.approx(results["conditions"]["jittery"]["fgd"])


def run_without_torch(monkeypatch: pytest.MonkeyPatch):
    """`gesture.evaluate.run` imported afresh (every `gesture` module) while `import torch` fails."""
    for name in [name for name in sys.modules if name.split(".")[0] == "gesture"]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, "torch", None)
    return importlib.import_module("gesture.evaluate").run


def test_fgd_can_be_skipped_and_several_conditions_named(tmp_path, monkeypatch):
    rng = np.random.default_rng(1)
    natural = {"a": smooth_positions(rng, 120, 4), "b": smooth_positions(rng, 120, 4)}
    natural_dir = write_npy_folder(tmp_path / "nat", natural)
    mirrored = {name: p * np.array([-1.0, 1.0, 1.0]) for name, p in natural.items()}
    reversed_in_time = {name: p[::-1].copy() for name, p in natural.items()}
    first = write_npy_folder(tmp_path / "sys_one", mirrored)
    second = write_npy_folder(tmp_path / "sys_two", {"b": reversed_in_time["b"]})
    cfg = compose_config(
        [
            f"natural={natural_dir}",
            f"generated={{one: {first}, two: {second}}}",
            f"output={tmp_path / 'out'}",
            "fgd=null",
        ]
    )
    results = run_without_torch(monkeypatch)(cfg)  # no feature-space FGD: no torch
    assert list(results["conditions"]) == ["natural", "one", "two"]
    assert results["conditions"]["one"]["fgd"] is None and results["fgd_chunk_lengths"] == []
    # A mirrored copy keeps the speed distribution and is a linear map of the original.
    assert results["conditions"]["one"]["hellinger"] == pytest.approx(0.0, abs=1e-6)
    assert results["conditions"]["one"]["global_cca"] == pytest.approx(1.0, abs=1e-6)
    # Played backwards, a file has the same speeds and jerk; only file b is paired here.
    assert results["conditions"]["two"]["files"] == 1
    assert results["conditions"]["two"]["raw_fgd"]["90"] is None  # 120 frames: one 90-frame chunk, skipped
    assert results["conditions"]["two"]["jerk_mean"] == pytest.approx(
        per_joint_jerk(natural["b"], 30.0).mean()
    )
    assert "| two |" in (tmp_path / "out" / "metrics.md").read_text()


def test_generated_accepts_a_folder_a_list_or_a_map(tmp_path):
    assert generated_folders(None) == {}
    one = compose_config(["natural=x", "generated=/data/sys_a"]).generated
    assert generated_folders(one) == {"sys_a": Path("/data/sys_a")}
    several = compose_config(["natural=x", "generated=[/data/sys_a,/other/sys_b]"]).generated
    assert generated_folders(several) == {"sys_a": Path("/data/sys_a"), "sys_b": Path("/other/sys_b")}
    named = compose_config(["natural=x", "generated={fsf: /a/out}"]).generated
    assert generated_folders(named) == {"fsf": Path("/a/out")}
    with pytest.raises(ValueError, match="share a name"):
        generated_folders(compose_config(["natural=x", "generated=[/a/out,/b/out]"]).generated)


def bad_input_case(tmp_path: Path, case: str) -> tuple[Path, Path, str]:
    """(natural folder, generated folder, text the error must contain) for one kind of bad input."""
    rng = np.random.default_rng(2)
    natural = write_npy_folder(tmp_path / "natural", {"a": smooth_positions(rng, 60, 4)})
    generated = tmp_path / "generated"
    if case == "joint count":
        write_npy_folder(generated, {"a": smooth_positions(rng, 60, 5)})
        return natural, generated, "a.npy: 5 joints"
    if case == "empty":
        generated.mkdir()
        return natural, generated, "generated: no .bvh or .npy"
    if case == "short":
        write_npy_folder(generated, {"a": smooth_positions(rng, 3, 4)})
        return natural, generated, "a.npy: 3 frames"
    if case == "nan":
        positions = smooth_positions(rng, 60, 4)
        positions[17, 2, 1] = np.nan
        write_npy_folder(generated, {"a": positions})
        return natural, generated, "a.npy: non-finite position .* frame 17"
    if case == "unpaired":
        write_npy_folder(generated, {"zz_other": smooth_positions(rng, 60, 4)})
        return natural, generated, "zz_other.npy: generated file has no natural file"
    if case == "bad shape":
        generated.mkdir()
        np.save(generated / "a.npy", np.zeros((60, 7)))
        return natural, generated, r"a.npy: shape \(60, 7\)"
    raise AssertionError(case)


@pytest.mark.parametrize("case", ["joint count", "empty", "short", "nan", "unpaired", "bad shape"])
def test_bad_input_is_a_value_error_naming_the_file(tmp_path, case, joints, metric_settings):
    natural, generated, message = bad_input_case(tmp_path, case)
    with pytest.raises(ValueError, match=message):
        evaluate_folders(natural, {"sys": generated}, joints=joints, positions="fk", metrics=metric_settings)


def test_missing_natural_folder_and_reserved_name(tmp_path, joints, metric_settings):
    with pytest.raises(ValueError, match="nowhere: not a folder"):
        evaluate_folders(tmp_path / "nowhere", {}, joints=joints, positions="fk", metrics=metric_settings)
    with pytest.raises(ValueError, match="reserved"):
        evaluate_folders(
            tmp_path, {"natural": tmp_path}, joints=joints, positions="fk", metrics=metric_settings
        )


def test_bvh_folders_through_the_command_line(tmp_path):
    """The real entry points as a user runs them: train an FGD model, then evaluate BVH folders."""
    skeleton = demo_skeleton()
    names = ["val_000", "val_001"]
    natural = write_bvh_folder(tmp_path / "natural", skeleton, names, frames=100, seed=0, amplitude=6.0)
    generated = write_bvh_folder(tmp_path / "model", skeleton, names, frames=90, seed=1, amplitude=3.0)
    model_file = tmp_path / "fgd.pt"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    train = subprocess.run(
        [sys.executable, "-m", "gesture.evaluation.fgd", f"natural={natural}", f"fgd_model={model_file}",
         f"output={tmp_path / 'fgd_run'}", *FAST_FGD],
        cwd=ROOT, env=env, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert train.returncode == 0, train.stderr
    assert model_file.is_file()
    output = tmp_path / "report"
    evaluate = subprocess.run(
        [sys.executable, "-m", "gesture.evaluate", f"natural={natural}", f"generated={generated}",
         f"output={output}", f"fgd_model={model_file}"],
        cwd=ROOT, env=env, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert evaluate.returncode == 0, evaluate.stderr
    assert "| model |" in evaluate.stdout and "Global CCA" in evaluate.stdout
    results = json.loads((output / "metrics.json").read_text())
    assert len(results["joints"]) == 58 and results["joints"][0] == "body_world"
    assert results["conditions"]["model"]["jerk_mean"] < results["conditions"]["natural"]["jerk_mean"]
    assert (output / ".hydra" / "config.yaml").is_file()  # Hydra's own files sit in the output folder


def test_official_positions_double_every_bone_on_the_genea_hierarchy(
    tmp_path, shared_data, joints, metric_settings
):
    # With the root translation fixed at 0, the organisers' positions are exactly twice the true
    # ones (each bone doubled), so jerk and acceleration double while CCA and FGD-free rows hold.
    text = (shared_data / "genea2022_skeleton" / "genea2022_hierarchy_reconstructed.bvh.txt").read_text()
    skeleton = parse_bvh(text, source="genea2022_hierarchy_reconstructed.bvh.txt").skeleton
    natural = write_bvh_folder(
        tmp_path / "natural", skeleton, ["tst_000", "tst_001"], frames=80, seed=3, amplitude=2.0
    )
    fk = evaluate_folders(natural, {}, joints=joints, positions="fk", metrics=metric_settings)
    doubled = evaluate_folders(
        natural, {}, joints=joints, positions="genea_official", metrics=metric_settings, drop_last_frame=False
    )
    true_row, official_row = fk["conditions"]["natural"], doubled["conditions"]["natural"]
    assert official_row["jerk_mean"] == pytest.approx(2 * true_row["jerk_mean"], rel=1e-9)
    assert official_row["acceleration_mean"] == pytest.approx(2 * true_row["acceleration_mean"], rel=1e-9)
    assert official_row["global_cca"] == pytest.approx(1.0, abs=1e-6)


def test_bvh_at_another_frame_rate_is_resampled_and_one_without_the_joints_names_the_file(
    tmp_path, joints, metric_settings, caplog
):
    skeleton = demo_skeleton()
    motion = gesture_motion(skeleton, 40, np.random.default_rng(5), amplitude=3.0)
    fast = tmp_path / "fast"
    fast.mkdir()
    write_bvh(Motion(skeleton=skeleton, frame_time=1 / 120, values=motion.values), fast / "a.bvh")
    with caplog.at_level(logging.INFO, logger="gesture.evaluation.positions"):
        evaluate_folders(fast, {}, joints=joints, positions="fk", metrics=metric_settings)
    assert f"{fast / 'a.bvh'}: motion resampled from 120 to the metrics' 30 fps" in caplog.text
    usual = tmp_path / "usual"
    usual.mkdir()
    write_bvh(motion, usual / "b.bvh")
    with pytest.raises(ValueError, match=r"b\.bvh: evaluation joint\(s\) b_tail"):
        evaluate_folders(usual, {}, joints=[*joints, "b_tail"], positions="fk", metrics=metric_settings)


def test_official_positions_from_bvh_drop_the_last_frame_and_export_in_the_organisers_layout(
    tmp_path, joints, metric_settings
):
    skeleton = demo_skeleton()
    natural = write_bvh_folder(tmp_path / "natural", skeleton, ["a", "b"], frames=50, seed=6, amplitude=4.0)
    generated = write_bvh_folder(tmp_path / "model", skeleton, ["a", "b"], frames=50, seed=7, amplitude=3.0)
    export = tmp_path / "export"
    layout = ExportLayout(natural="GroundTruth", condition_prefix="Cond_")
    evaluate_folders(
        natural, {"sys": generated}, joints=joints, positions="genea_official", metrics=metric_settings,
        export_positions=export, export_layout=layout,
    )  # fmt: skip
    assert sorted(p.name for p in export.iterdir()) == ["Cond_sys", "GroundTruth", "positions.json"]
    motion = parse_bvh((natural / "a.bvh").read_text(), source="a.bvh")
    official = joint_positions(motion, convention="genea_official", joints=joints)
    written = np.load(export / "GroundTruth" / "a.npy")
    assert written.shape == (49, 3 * len(joints))  # PyMO's DownSampler keeps frames [0:-1]
    np.testing.assert_array_equal(written, official[:-1].reshape(49, -1))
    assert np.load(export / "Cond_sys" / "b.npy").shape == (49, 3 * len(joints))
    # the exported files evaluate as the BVH did
    from_bvh = evaluate_folders(natural, {"sys": generated}, joints=joints, positions="genea_official",
                                metrics=metric_settings)  # fmt: skip
    from_npy = evaluate_folders(export / "GroundTruth", {"sys": export / "Cond_sys"}, joints=joints,
                                positions="fk", metrics=metric_settings)  # fmt: skip
    for key in ("jerk_mean", "acceleration_mean", "hellinger", "global_cca"):
        assert from_npy["conditions"]["sys"][key] == pytest.approx(
            from_bvh["conditions"]["sys"][key], rel=1e-12
        )
    fk = evaluate_folders(natural, {}, joints=joints, positions="fk", metrics=metric_settings,
                          export_positions=tmp_path / "fk", export_layout=layout)  # fmt: skip
    assert fk["conditions"]["natural"]["files"] == 2
    assert np.load(tmp_path / "fk" / "GroundTruth" / "a.npy").shape[0] == 50  # fk keeps every frame


def test_an_fgd_model_trained_on_fk_refuses_official_positions(tmp_path, joints, metric_settings):
    skeleton = demo_skeleton()
    natural = write_bvh_folder(tmp_path / "natural", skeleton, ["a", "b"], frames=120, seed=8, amplitude=4.0)
    settings = instantiate(compose_config(["natural=unused", *FAST_FGD]).fgd)
    model_file = tmp_path / "fk.pt"
    evaluate_folders(natural, {}, joints=joints, positions="fk", metrics=metric_settings,
                     fgd_training=settings, fgd_save_path=model_file)  # fmt: skip
    model = load_fgd(model_file)
    assert model.positions == "fk" and model.joints == joints and model.settings.chunk_lengths == (30, 60)
    again = evaluate_folders(
        natural, {}, joints=joints, positions="fk", metrics=metric_settings, fgd_model=model
    )
    assert abs(again["conditions"]["natural"]["fgd"]["30"]) < 1e-6
    with pytest.raises(
        ValueError, match="trained on positions=fk, but .*natural is in positions=genea_official"
    ):
        evaluate_folders(natural, {}, joints=joints, positions="genea_official", metrics=metric_settings,
                         fgd_model=model)  # fmt: skip
    output = tmp_path / "report"
    result = subprocess.run(
        [sys.executable, "-m", "gesture.evaluate", f"natural={natural}", f"output={output}",
         f"fgd_model={model_file}", "positions=genea_official"],
        cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)}, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "positions=fk" in lines[0] and "positions=genea_official" in lines[0]


def raw_fgd_at_30():
    return instantiate(compose_config(["natural=unused", "raw_fgd.chunk_lengths=[30]"]).raw_fgd)


def test_exported_positions_evaluate_in_the_convention_they_were_computed_in(tmp_path, shared_data, joints,
                                                                            metric_settings):  # fmt: skip
    """fk positions exported as .npy keep fk's normalisation and raw FGD (the record beside them);
    .npy files without a record are the organisers' (published statistics), or npy_positions=fk."""
    statistics = shared_data / "genea2022_skeleton" / "genea2022_eval_positions_mean_std.json"
    skeleton = demo_skeleton()
    natural = write_bvh_folder(tmp_path / "natural", skeleton, ["a", "b"], frames=150, seed=1, amplitude=4.0)
    generated = write_bvh_folder(tmp_path / "gen", skeleton, ["a", "b"], frames=150, seed=2, amplitude=3.0)
    layout = ExportLayout(natural="GroundTruth", condition_prefix="Cond_")
    common = dict(joints=joints, metrics=metric_settings, raw_fgd=raw_fgd_at_30(), fgd_statistics=statistics)
    from_bvh = evaluate_folders(natural, {"sys": generated}, positions="fk", export_positions=tmp_path / "x",
                                export_layout=layout, **common)  # fmt: skip
    record = json.loads((tmp_path / "x" / "positions.json").read_text())
    assert record == {
        "positions": "fk",
        "folders": ["GroundTruth", "Cond_sys"],
        "last_frame_kept": {"GroundTruth": True, "Cond_sys": True},  # fk drops no frame
    }
    exported = (tmp_path / "x" / "GroundTruth", {"sys": tmp_path / "x" / "Cond_sys"})
    from_npy = evaluate_folders(*exported, positions="genea_official", **common)
    assert from_npy["positions"] == "fk"
    assert from_npy["raw_fgd_normalisation"] == from_bvh["raw_fgd_normalisation"]
    assert "positions=fk" in from_npy["raw_fgd_normalisation"]
    assert from_npy["conditions"]["sys"]["raw_fgd"]["30"] == pytest.approx(
        from_bvh["conditions"]["sys"]["raw_fgd"]["30"], rel=1e-6
    )
    # the same files without the record: the organisers' convention by default, or as told
    plain = tmp_path / "plain"
    for folder in ("GroundTruth", "Cond_sys"):
        (plain / folder).mkdir(parents=True)
        for path in (tmp_path / "x" / folder).iterdir():
            (plain / folder / path.name).write_bytes(path.read_bytes())
    official = evaluate_folders(plain / "GroundTruth", {"sys": plain / "Cond_sys"}, positions="fk", **common)
    assert official["positions"] == "genea_official" and "fullbody" in official["raw_fgd_normalisation"]
    told = evaluate_folders(plain / "GroundTruth", {"sys": plain / "Cond_sys"}, positions="fk",
                            npy_positions="fk", **common)  # fmt: skip
    assert told["raw_fgd_normalisation"] == from_bvh["raw_fgd_normalisation"]
    with pytest.raises(
        ValueError, match="npy_positions=pymo: the position convention is one of fk, genea_official"
    ):
        evaluate_folders(plain / "GroundTruth", {}, positions="fk", npy_positions="pymo", **common)
    with pytest.raises(
        InputError, match="positions=pymo: the position convention is one of fk, genea_official"
    ):
        evaluate_folders(natural, {}, positions="pymo", **common)
    with pytest.raises(
        ValueError, match="Cond_sys: positions in genea_official, but natural motion .* is in fk"
    ):
        evaluate_folders(natural, {"sys": plain / "Cond_sys"}, positions="fk", **common)


def test_published_statistics_do_not_depend_on_the_working_directory(tmp_path):
    """The default fgd_statistics is found beside the checkout, also when run from another folder."""
    script = (
        "from tests.test_evaluate_cli import compose_config as c; from pathlib import Path; "
        "print(Path(c(['natural=unused']).fgd_statistics).resolve())"
    )
    where = subprocess.run([sys.executable, "-c", script], cwd=tmp_path, capture_output=True, text=True,
                           env={**os.environ, "PYTHONPATH": str(ROOT)}, timeout=120)  # fmt: skip
    assert where.returncode == 0, where.stderr
    expected = (
        ROOT.parent / "shared" / "data" / "genea2022_skeleton" / "genea2022_eval_positions_mean_std.json"
    )
    assert Path(where.stdout.strip()) == expected.resolve()
    assert Path(compose_config(["natural=unused"]).fgd_statistics).resolve() == expected.resolve()


def test_official_positions_without_the_published_statistics_fail_or_say_so(
    tmp_path, joints, metric_settings
):
    skeleton = demo_skeleton()
    natural = write_bvh_folder(tmp_path / "natural", skeleton, ["a"], frames=100, seed=1, amplitude=4.0)
    common = dict(joints=joints, positions="genea_official", metrics=metric_settings, paper_joints=True,
                  raw_fgd=raw_fgd_at_30())  # fmt: skip
    with pytest.raises(ValueError, match=r"fgd_statistics=.*absent\.json: file not found"):
        evaluate_folders(natural, {}, fgd_statistics=tmp_path / "absent.json", **common)
    results = evaluate_folders(natural, {}, fgd_statistics=None, **common)
    text = write_report(results, tmp_path / "report")["markdown"].read_text()
    assert text.startswith("**Warning:** positions are in the organisers' convention, but FGD is normalised")
    assert "Raw FGD: no (normalised by natural motion's own mean/std (fgd_statistics=null))" in text
    saved = json.loads((tmp_path / "report" / "metrics.json").read_text())
    assert "not their published statistics" in saved["normalisation_warning"]


def test_the_report_says_which_numbers_sit_beside_the_papers(tmp_path, shared_data, joints):
    statistics = shared_data / "genea2022_skeleton" / "genea2022_eval_positions_mean_std.json"
    skeleton = demo_skeleton()
    natural = write_bvh_folder(tmp_path / "natural", skeleton, ["a"], frames=100, seed=1, amplitude=4.0)
    official = instantiate(
        compose_config(["natural=unused", "metrics.hellinger_mode=genea_official"]).metrics
    )
    results = evaluate_folders(natural, {}, joints=joints, positions="genea_official", metrics=official,
                               paper_joints=True, raw_fgd=raw_fgd_at_30(), fgd_statistics=statistics)  # fmt: skip
    paths = write_report(results, tmp_path / "report")
    text = paths["markdown"].read_text()
    assert "Beside the paper's (GENEA 2022 full-body) numbers:" in text and "**Warning" not in text
    for name in ("Average jerk", "Average acceleration", "Global CCA", "Hellinger distance", "Raw FGD"):
        assert f"- {name}: yes" in text
    assert "- FGD (feature space): method only" in text
    header, row = paths["csv"].read_text().splitlines()
    assert header.endswith(",beside_paper") and row.endswith(
        ",jerk;acceleration;global_cca;hellinger;raw_fgd"
    )
    assert json.loads(paths["json"].read_text())["beside_paper"]["raw_fgd"] == "yes"
    # fk positions, the joints' own Hellinger grouping, or the upper-body tier: nothing sits beside them
    fk = evaluate_folders(natural, {}, joints=joints, positions="fk", paper_joints=True,
                          metrics=instantiate(compose_config(["natural=unused"]).metrics))  # fmt: skip
    assert fk["beside_paper"]["jerk"] == "no (positions=fk, not genea_official)"
    assert "metrics.hellinger_mode=joints" in fk["beside_paper"]["hellinger"]
    upper = evaluate_folders(natural, {}, joints=joints, positions="genea_official", metrics=official,
                             paper_joints=False)  # fmt: skip
    assert upper["beside_paper"]["global_cca"] == "no (not the full-body joints)"
    assert compose_config(["natural=unused"]).evaluation.paper_tier is True
    assert compose_config(["natural=unused", "evaluation=genea22_upper_body"]).evaluation.paper_tier is False


def test_bvh_files_that_keep_their_last_frame_sit_beside_no_paper_number(tmp_path, shared_data, caplog):
    """official_drop_last_frame=false keeps each BVH file's last frame, unlike the organisers'
    pipeline: the report says so for the metrics it changes, also for the positions exported so
    (positions.json records it), but not for the organisers' `.npy` files, which are read as they
    are whatever the setting, nor for an export record written before it recorded this."""
    statistics = shared_data / "genea2022_skeleton" / "genea2022_eval_positions_mean_std.json"
    natural = write_bvh_folder(
        tmp_path / "natural", demo_skeleton(), ["a"], frames=100, seed=1, amplitude=4.0
    )

    def report(folder: Path, name: str, drop_last_frame: bool, *extra: str) -> tuple[dict, str, str]:
        output = tmp_path / name
        run(compose_config(
            [f"natural={folder}", f"output={output}", "positions=genea_official",
             "metrics.hellinger_mode=genea_official", f"official_drop_last_frame={drop_last_frame}",
             f"fgd_statistics={statistics}", "raw_fgd.chunk_lengths=[30]", "fgd=null", *extra]
        ))  # fmt: skip
        csv_last = (output / "metrics.csv").read_text().splitlines()[1].rsplit(",", 1)[1]
        return (
            json.loads((output / "metrics.json").read_text()),
            (output / "metrics.md").read_text(),
            csv_last,
        )

    kept, text, comparable = report(natural, "kept", False, f"export_positions={tmp_path / 'kept_npy'}")
    reason = "no (positions keep their BVH files' last frame, as with official_drop_last_frame=false)"
    assert kept["official_drop_last_frame"] is False
    for key in ("jerk", "acceleration", "global_cca", "hellinger", "raw_fgd"):
        assert kept["beside_paper"][key] == reason, key
    assert kept["beside_paper"]["fgd"].startswith("method only")
    assert f"- Average jerk: {reason}" in text and f"- Raw FGD: {reason}" in text
    assert comparable == ""
    dropped, _, comparable = report(natural, "dropped", True, f"export_positions={tmp_path / 'npy'}")
    assert set(dropped["beside_paper"].values()) == {"yes", kept["beside_paper"]["fgd"]}
    assert comparable == "jerk;acceleration;global_cca;hellinger;raw_fgd"
    assert dropped["official_drop_last_frame"] is True
    # the positions exported with the last frame judge as the BVH files did, whatever the setting now
    record_path = tmp_path / "kept_npy" / "positions.json"
    record = json.loads(record_path.read_text())
    assert record["last_frame_kept"] == {"GroundTruth": True}
    exported, _, comparable = report(tmp_path / "kept_npy" / "GroundTruth", "kept_npy", True)
    assert exported["beside_paper"] == kept["beside_paper"] and comparable == ""
    # a record from before it said so: unknown, so the verdict stays what it was, with a warning
    del record["last_frame_kept"]
    record_path.write_text(json.dumps(record))
    with caplog.at_level("WARNING", logger="gesture.evaluation.positions"):
        unknown, _, _ = report(tmp_path / "kept_npy" / "GroundTruth", "unknown", True)
    assert unknown["beside_paper"] == dropped["beside_paper"]
    assert "does not say whether these positions kept their BVH files' last frame" in caplog.text
    record_path.write_text(json.dumps({**record, "last_frame_kept": {"GroundTruth": "yes"}}))
    with pytest.raises(ValueError, match="last_frame_kept of GroundTruth is 'yes', not true, false or null"):
        report(tmp_path / "kept_npy" / "GroundTruth", "malformed", True)
    # the organisers' layout as .npy files: the setting changes nothing, so neither does the verdict
    from_npy, text, comparable = report(tmp_path / "npy" / "GroundTruth", "npy", False)
    assert from_npy["beside_paper"] == dropped["beside_paper"]
    assert "- Global CCA: yes" in text and comparable == "jerk;acceleration;global_cca;hellinger;raw_fgd"
    # the organisers' natural .npy files against generated BVH files that keep their last frame
    model = write_bvh_folder(tmp_path / "model", demo_skeleton(), ["a"], frames=100, seed=2, amplitude=3.0)
    mixed, _, comparable = report(tmp_path / "npy" / "GroundTruth", "mixed", False, f"generated={model}")
    assert mixed["beside_paper"]["hellinger"] == reason and comparable == ""


def test_zeggs_motion_with_the_genea_default_joints_names_the_joint_sets_that_fit(tmp_path, shared_data):
    """75-joint ZEGGS/BEAT motion evaluated without `evaluation=`: one error before any work that
    names the joint sets of conf/evaluation/ fitting its skeleton."""
    natural = tmp_path / "natural"
    natural.mkdir()
    (natural / "a.bvh").symlink_to(shared_data / "zeggs_unifiedgesture/067_Speech_2_x_1_0.bvh")
    cfg = compose_config([f"natural={natural}", f"output={tmp_path / 'report'}", "fgd=null"])
    with pytest.raises(
        InputError, match=r"a\.bvh: evaluation=genea22_full_body: .* not in this skeleton"
    ) as caught:
        run(cfg)
    assert (
        "joint sets that fit this skeleton: zeggs_full_body, zeggs_upper_body (pass evaluation=NAME)"
        in str(caught.value)
    )
