"""One command-line style: `key=value` settings and `debug=true`, the earlier `--option VALUE` forms
translated to it, input errors as one line and bugs with their traceback, and a run folder of its
own for each Hydra command."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from hydra.errors import InstantiationException

from gesture import demo, generate, render
from gesture.cli import as_settings, run_command, run_reporting_input_errors
from gesture.config import CONF_DIR, compose_config
from gesture.errors import DataNotFoundError, InputError
from gesture.synthetic.__main__ import OPTION_FORM as SYNTHETIC_FORM
from tests.demo_training import REPO, environment


def test_earlier_forms_become_the_settings_of_the_new_one() -> None:
    earlier = ["take.bvh", "--audio", "speech.wav", "--frames=4", "--debug"]
    assert as_settings(earlier, render.OPTION_FORM) == [
        "motion=take.bvh", "audio=speech.wav", "frames=4", "debug=true"
    ]  # fmt: skip
    earlier = ["data/demo", "--minutes", "4", "--seed", "0", "--eval-recordings", "1"]
    cfg = compose_config("synthetic", as_settings(earlier, SYNTHETIC_FORM))
    assert (cfg.output, cfg.minutes, cfg.seed, cfg.eval_recordings) == ("data/demo", 4, 0, 1)
    new = ["output=data/demo", "minutes=4", "+trainer.limit_val_batches=1", "~callbacks.lr_monitor"]
    assert as_settings(new, SYNTHETIC_FORM) == new


@pytest.mark.parametrize("path", ["my take, 2.bvh", "it's [1].bvh", "c:\\takes\\", "ünïcode=1.bvh"])
def test_an_earlier_form_path_arrives_as_written(path: str) -> None:
    cfg = compose_config(
        "render", as_settings(["a.bvh", "--video", path, f"--sheet={path}"], render.OPTION_FORM)
    )
    assert cfg.video == path and cfg.sheet == path


@pytest.mark.parametrize(
    ("argv", "problem"),
    [(["a.bvh", "--speed", "2"], "unknown option --speed"), (["a.bvh", "--audio"], "--audio needs a value"),
     (["a.bvh", "b.bvh"], "unexpected argument 'b.bvh'")],
)  # fmt: skip
def test_an_argument_of_neither_form_is_named(argv: list[str], problem: str) -> None:
    with pytest.raises(InputError, match=problem):
        as_settings(argv, render.OPTION_FORM)


def test_a_missing_setting_or_unknown_key_is_one_message(capsys: pytest.CaptureFixture[str]) -> None:
    def never(*_: object) -> None:
        raise AssertionError("the job must not run")

    with pytest.raises(SystemExit) as exit_info:
        run_command("render", never, ["audio=speech.wav"], render.OPTION_FORM)
    assert exit_info.value.code == 2
    assert "error: pass motion=... (a required setting of conf/render.yaml)" in capsys.readouterr().err
    for unknown in ("speed=2", "+speed=2", "+video.speed=2"):
        with pytest.raises(SystemExit) as exit_info:
            run_command("render", never, ["motion=a.bvh", unknown], render.OPTION_FORM)
        (line,) = capsys.readouterr().err.strip().splitlines()
        assert exit_info.value.code == 2 and "not a setting of conf/render.yaml (nearest: " in line
    with pytest.raises(SystemExit) as exit_info:
        run_command("render", never, ["motion=a.bvh", "+frames=2"], render.OPTION_FORM)  # a Hydra error
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert exit_info.value.code == 1 and line.startswith("error: ") and "frames" in line
    with pytest.raises(InputError, match="motion="):
        run_command("render", never, ["debug=true"], render.OPTION_FORM)


def test_demo_settings_of_other_keys_go_to_the_training(capsys: pytest.CaptureFixture[str]) -> None:
    seen: list = []
    argv = ["--output", "out/demo", "trainer.max_epochs=5", "+trainer.limit_val_batches=1", "debug=true"]
    run_command("demo", lambda cfg, rest: seen.append((cfg.output, cfg.debug, rest)), argv,
                demo.OPTION_FORM, passes_on=True)  # fmt: skip
    assert seen == [("out/demo", True, ["trainer.max_epochs=5", "+trainer.limit_val_batches=1"])]
    with pytest.raises(SystemExit) as exit_info:
        demo.main(["--help"])
    assert exit_info.value.code == 0 and "make demo" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("settings", "code", "problem"),
    [(["trainer.max_epoch=5"], 1, "trainer.max_epoch"),  # a typo of the training: Hydra's error, one line
     (["trainer.max_epochs=0"], 2, "trainer.max_epochs=0"),
     (["output='{tmp}/a, b=1'", "trainer.max_epochs=0"], 2, "trainer.max_epochs=0")],  # the folder arrives quoted
)  # fmt: skip
def test_demo_settings_that_cannot_run_are_one_line(
    settings: list[str], code: int, problem: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as exit_info:
        demo.main([f"output={tmp_path}", *(s.format(tmp=tmp_path) for s in settings)])
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert exit_info.value.code == code and line.startswith("error: ") and problem in line
    assert not (tmp_path / "train").exists()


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
