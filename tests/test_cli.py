"""One way to launch: every command a Hydra app of `key=value` settings; an earlier form, an unknown
key or a missing setting is one line (exit 2), a bug keeps its traceback (exit 1); a run folder of
its own for each command that makes one, and none for the others."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from hydra.errors import InstantiationException

from gesture import demo, generate, render
from gesture.cli import check_command_line, run_reporting_input_errors
from gesture.config import CONF_DIR, compose_config
from gesture.errors import DataNotFoundError, InputError
from tests.demo_training import REPO, environment

EARLIER_FORMS = [
    ("render", ["take.bvh", "--audio", "speech.wav"], "take.bvh: settings are key=value, paths too; use motion=take.bvh"),
    ("render", ["motion=take.bvh", "--audio", "speech.wav"], "--audio speech.wav: settings are key=value; use audio=speech.wav"),
    ("render", ["motion=take.bvh", "--frames=4"], "use frames=4"),
    ("render", ["motion=take.bvh", "--debug"], "--debug: settings are key=value; use debug=true"),
    ("synthetic", ["data/demo", "--minutes", "4"], "use output=data/demo"),
    ("synthetic", ["output=data/demo", "--recording-minutes", "2"], "use recording_minutes=2"),
    ("demo", ["--output", "out/demo", "trainer.max_epochs=5"], "--output out/demo: settings are key=value; use output=out/demo"),
    ("generate", ["checkpoint=last.ckpt", "speech.wav"], "speech.wav: settings are key=value, paths too; use KEY=speech.wav"),
]  # fmt: skip


@pytest.mark.parametrize(("config", "arguments", "problem"), EARLIER_FORMS)
def test_an_earlier_form_is_refused_naming_its_key_value_form(config, arguments, problem) -> None:
    with pytest.raises(InputError) as refused:
        check_command_line(config, arguments)
    assert problem in str(refused.value)


@pytest.mark.parametrize(
    ("config", "arguments"),
    [("render", ["motion='my take, 2.bvh'", "video=\"it's [1].mp4\"", "audio='ünïcode=1.wav'"]),
     ("train", ["+experiment=demo", "~callbacks.lr_monitor", "+trainer.limit_val_batches=1", "debug=true"]),
     ("train", ["-m", "+experiment=demo", "model.optimizer.lr=1e-3,2e-3"]),  # a sweep: Hydra composes it
     ("render", ["--cfg", "job"]), ("generate", ["-c", "job", "--package", "paths"])],
)  # fmt: skip
def test_settings_and_hydra_flags_pass(config, arguments) -> None:
    check_command_line(config, arguments)


@pytest.mark.parametrize(
    ("main", "arguments", "problem"),
    [(render.main, ["audio=speech.wav"], "error: pass motion=... (a required setting of conf/render.yaml)"),
     (render.main, ["motion=a.bvh", "speed=2"], "error: speed: not a setting of conf/render.yaml (nearest: "),
     (render.main, ["motion=a.bvh", "+frames=2"], "error: Could not append to config. An item is already at 'frames'"),
     (generate.main, ["checkpoint=a.ckpt", "input=a.wav", "smoothing=2"], "error: smoothing: not a setting of conf/generate.yaml (nearest: smoothing_sigma"),
     (demo.main, ["trainer.max_epoch=5"], "error: trainer.max_epoch: not a setting of conf/demo.yaml (nearest: trainer.max_epochs"),
     (render.main, ["take.bvh"], "error: take.bvh: settings are key=value, paths too; use motion=take.bvh")],
)  # fmt: skip
def test_a_refused_command_line_is_one_line_before_anything_runs(
    main, arguments, problem, tmp_path, monkeypatch, run_main, capsys
) -> None:
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as exit_info:
        run_main(main, *arguments)
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert exit_info.value.code == 2 and line.startswith(problem)
    assert not any(tmp_path.iterdir())
    with pytest.raises(InputError):
        run_main(main, *arguments, "debug=true")


def test_demo_settings_of_other_keys_go_to_the_training(tmp_path, monkeypatch, run_main) -> None:
    """The whole command runs in the folder it is run in, and Hydra writes nothing there."""
    seen: list = []
    monkeypatch.setattr(demo, "run_demo", lambda output, overrides: seen.append((output, overrides)))
    monkeypatch.chdir(tmp_path)
    settings = ["trainer.max_epochs=5", "+trainer.limit_val_batches=1", "debug=true"]
    run_main(demo.main, "output=out/demo", *settings)
    assert seen == [(Path("out/demo"), settings)]
    assert not any(tmp_path.iterdir())


@pytest.mark.parametrize(
    "settings", [["trainer.max_epochs=0"], ["output='{tmp}/a, b=1'", "trainer.max_epochs=0"]]
)  # the second: the folder arrives as written, a comma and '=' in it
def test_demo_settings_that_cannot_train_are_one_line(
    settings, tmp_path, monkeypatch, run_main, capsys
) -> None:
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as exit_info:
        run_main(demo.main, f"output={tmp_path}", *(s.format(tmp=tmp_path) for s in settings))
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert exit_info.value.code == 2 and line.startswith("error: trainer.max_epochs=0: the demo generates")
    assert not (tmp_path / "train").exists() and not (tmp_path / "a, b=1").exists()


def test_only_input_errors_are_one_line(capsys) -> None:
    """Bad input (the project's own errors, the file system's at a boundary, also from inside
    Hydra's instantiation) is one line and exit 2; a ValueError of a bug propagates."""

    def raising(error: Exception):
        def job() -> None:
            raise error

        return job

    for error in (
        InputError("bad.bvh: truncated"),
        DataNotFoundError("data: missing"),
        FileNotFoundError("x"),
    ):
        with pytest.raises(SystemExit) as exit_info:
            run_reporting_input_errors(raising(error), debug=False)
        assert exit_info.value.code == 2 and capsys.readouterr().err.startswith(f"error: {error}")
    wrapped = InstantiationException("Error in call to target")
    wrapped.__cause__ = InputError("model.cuda_graph_cache must be >= 0")
    with pytest.raises(SystemExit):
        run_reporting_input_errors(raising(wrapped), debug=False)
    assert capsys.readouterr().err.startswith("error: model.cuda_graph_cache must be >= 0  (debug=true")
    for bug in (ValueError("an internal contract broke"), KeyError("x")):
        with pytest.raises(type(bug)):
            run_reporting_input_errors(raising(bug), debug=False)
    wrapped.__cause__ = ValueError("an internal contract broke")
    with pytest.raises(InstantiationException):
        run_reporting_input_errors(raising(wrapped), debug=False)
    assert capsys.readouterr().err == ""


def test_an_internal_value_error_of_generate_keeps_its_traceback(monkeypatch, tmp_path) -> None:
    def broken(*_: object, **__: object) -> None:
        raise ValueError("an internal contract broke")

    monkeypatch.setattr(generate, "load_generator", broken)
    cfg = compose_config("generate", ["checkpoint=a.ckpt", "input=a.wav", f"paths.output_dir={tmp_path}"])
    with pytest.raises(ValueError, match="an internal contract broke"):
        run_reporting_input_errors(lambda: generate.generate(cfg), debug=False)


BROKEN_GENERATE = """
import runpy
import sys
import gesture.generator

def broken(*_, **__):
    raise ValueError("an internal contract broke")

gesture.generator.load_generator = broken
sys.argv = ["gesture.generate", *sys.argv[1:]]
runpy.run_module("gesture.generate", run_name="__main__")
"""
"""`python -m gesture.generate`, its checkpoint reader replaced by one with a bug."""


def test_a_bug_is_a_traceback_and_bad_input_one_line_in_a_real_process(tmp_path) -> None:
    """`python -m gesture.generate`: with a ValueError of a bug inside, its traceback and exit 1;
    with a checkpoint that is not there, one line and exit 2."""
    settings = [f"checkpoint={tmp_path / 'missing.ckpt'}", f"input={tmp_path}", f"paths.log_dir={tmp_path}"]

    def run(*command: str) -> subprocess.CompletedProcess:
        return subprocess.run(
            [sys.executable, *command, *settings], cwd=REPO, capture_output=True, text=True,
            env=environment(), timeout=300,
        )  # fmt: skip

    bug = run("-c", BROKEN_GENERATE)
    assert bug.returncode == 1, bug.stderr[-3000:]
    assert "Traceback" in bug.stderr and "ValueError: an internal contract broke" in bug.stderr
    assert "error: " not in bug.stderr
    bad = run("-m", "gesture.generate")
    (line,) = [line for line in bad.stderr.splitlines() if line.startswith("error: ")]
    assert bad.returncode == 2 and "Traceback" not in bad.stderr
    assert line.startswith(f"error: {tmp_path / 'missing.ckpt'}: checkpoint file not found")


def test_fgd_training_has_a_run_folder_of_its_own(tmp_path: Path) -> None:
    def run_folder(config: str) -> str:
        with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
            cfg = compose(config, ["natural=nat", f"paths.log_dir={tmp_path}"], return_hydra_config=True)
        return cfg.hydra.run.dir

    assert Path(run_folder("fgd")).parent == tmp_path / "fgd"
    assert Path(run_folder("evaluate")).parent == tmp_path / "evaluate"
    evaluate, fgd = compose_config("evaluate", []), compose_config("fgd", [])
    assert fgd.fgd == evaluate.fgd and fgd.evaluation == evaluate.evaluation  # one home: evaluate.yaml


@pytest.mark.parametrize("config", ["render", "synthetic", "demo"])
def test_a_command_without_a_run_folder_runs_where_it_is_run_and_writes_nothing_there(config) -> None:
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        hydra = compose(config, [], return_hydra_config=True).hydra
    assert (hydra.run.dir, hydra.output_subdir, hydra.job.chdir) == (".", None, False)
    assert list(hydra.job_logging.handlers) == ["console"]  # no log file
